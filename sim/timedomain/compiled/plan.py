"""How the compiled kernel spreads a batch over workers and lanes: a cost model, never a result.

One model step of a replicated model of L engines costs about a + b L (mj_step's per-call overhead a,
each engine b, the kernel's own work per engine included; measured on the 2-vCPU machine this was
written on, see scripts/bench_sweep.py).  A worker runs its instances longest first through L lanes:
a finished instance's lane takes the next, and once the queue is empty and at most half the lanes
still run, the survivors move to a model of just that many engines (the tail shrinks).  Its time is
then the sum over the stretches of constant model size of (cycles x substeps x (a + b size)); the
lane count that minimises it is chosen per worker, and instances go to workers so that the slowest
worker is as fast as possible.  None of this changes a number: an instance's result does not depend
on its lane, its lane-mates or its worker.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

MODEL_STEP_S = 1.2e-6  # a: per model step, s
ENGINE_STEP_S = 1.0e-6  # b: per engine per model step, s
MAX_LANES = 16  # more engines per model than this never paid on the machine measured


def shrinks_to(active: int, size: int) -> bool:
    """Whether `size` lanes with `active` still running and an empty queue move to a model of `active`."""
    return size > 1 and active <= size // 2


def schedule_time(cycles: list[int], lanes: int) -> float:
    """Estimated time (in units of one cycle of one model step) of cycles (longest first) through `lanes`
    lanes with slot reuse and tail shrink: sum of stretch cycles x (a + b size)."""
    size = min(lanes, len(cycles))
    ends = [c for c in cycles[:size]]
    heapq.heapify(ends)
    queue = list(cycles[size:])
    now, cost, k = 0.0, 0.0, 0
    while ends:
        t = heapq.heappop(ends)
        cost += (t - now) * (MODEL_STEP_S + ENGINE_STEP_S * size)
        now = t
        if k < len(queue):
            heapq.heappush(ends, now + queue[k])
            k += 1
        elif shrinks_to(len(ends), size) and ends:
            size = len(ends)
    return cost


def best_lanes(cycles: list[int]) -> tuple[int, float]:
    """The lane count with the least estimated time for these cycles (longest first), and that time."""
    cycles = sorted(cycles, reverse=True)
    options = [(schedule_time(cycles, n), n) for n in range(1, min(MAX_LANES, len(cycles)) + 1)]
    cost, n = min(options)
    return n, cost


@dataclass(frozen=True)
class WorkerPlan:
    """One worker's instances (batch indices, longest first) and its lane count."""

    indices: tuple[int, ...]
    lanes: int
    cost: float


def plan_workers(cycles: list[int], workers: int) -> list[WorkerPlan]:
    """Split instances of the given lengths (control cycles) over at most `workers` workers: each
    instance, longest first, to the worker that would then finish first (by the cost model; by length
    alone beyond 200 instances), then each worker's best lane count.  Empty workers are left out."""
    order = sorted(range(len(cycles)), key=lambda k: -cycles[k])
    workers = max(1, min(workers, len(cycles)))
    parts: list[list[int]] = [[] for _ in range(workers)]
    if len(cycles) > 200:
        load = [0] * workers
        for k in order:
            w = load.index(min(load))
            parts[w].append(k)
            load[w] += cycles[k]
    else:
        costs = [0.0] * workers
        for k in order:
            trial = [best_lanes([cycles[i] for i in part + [k]])[1] for part in parts]
            w = min(range(workers), key=lambda w: (trial[w], costs[w]))
            parts[w].append(k)
            costs[w] = trial[w]
    plans = []
    for part in parts:
        if part:
            lanes, cost = best_lanes([cycles[i] for i in part])
            plans.append(WorkerPlan(tuple(part), lanes, cost))
    return plans
