"""The search: a seeded differential evolution over the space's unit cube, then a compass-search polish,
every candidate assessed on the project's executor (one job per chunk of a generation or of a polish
step; a job never starts a pool of its own).

Differential evolution (scipy.optimize.differential_evolution: best1bin, a Latin-hypercube initial
population of exactly popsize x d members -- a Sobol one would round up to a power of 2 -- with the start
design as its first member, `updating="deferred"` so that a whole generation is assessed at
once) finds the basin; the compass search (Kolda, Lewis and Torczon, SIAM Review 45, 2003) then tries
u +- s e_i for every parameter at once, moves to the best improvement, halves s when none improves, and
stops at s < POLISH_MIN_STEP or at its budget.  The result is the best feasible candidate seen (or the
least infeasible one when none is feasible).  Everything is deterministic in the seed.

Over plant samples (a tolerance file) a candidate costs one balanced loop per plant, so the global
phase runs on the nominal plant alone (the nominal is one of the samples, and the worst case is never
above it): it finds the basin.  The ROBUST_STARTS best distinct candidates of that phase are then
assessed on every plant and the polish climbs the problem's own objective (the worst case or the
quantile) from the best of them.  The result is chosen among candidates assessed on every plant only.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import differential_evolution

from engine_gimbal.sim.executor import Executor
from engine_gimbal.sim.tune.objective import AssessJob, Assessment, Problem

POLISH_START_STEP = 0.05  # the compass search's first step, in the unit cube (5 % of each range)
POLISH_MIN_STEP = 1e-3
ROBUST_STARTS = 4  # over plant samples: the global phase's best candidates assessed on every plant
FULL = ("robust", "polish")  # the stages whose candidates were assessed on every plant (with samples)


@dataclass(frozen=True)
class SearchSettings:
    """The search's knobs: seed, DE population (multiplier of the dimension, scipy's `popsize`) and
    generations, DE's convergence tolerance, the polish's budget of evaluations (0: no polish)."""

    seed: int = 1
    popsize: int = 5
    generations: int = 30
    tol: float = 1e-3
    polish_evaluations: int = 300


@dataclass
class History:
    """Every candidate assessed (in order), with the stage that asked for it."""

    units: list = field(default_factory=list)
    assessments: list = field(default_factory=list)
    stages: list = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)

    def add(self, units, assessments, stage: str) -> None:
        self.units += [np.asarray(u, float) for u in units]
        self.assessments += list(assessments)
        self.stages += [stage] * len(assessments)

    def best(self, stages: tuple[str, ...] | None = None) -> int:
        """Index of the best candidate (of the given stages): the highest objective (feasible ones rank
        first by construction)."""
        keep = [k for k, s in enumerate(self.stages) if stages is None or s in stages]
        return keep[int(np.argmax([self.assessments[k].objective for k in keep]))]

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self.started


@dataclass(frozen=True)
class SearchResult:
    """The best candidate (its unit-cube point, assessment and index in the history) and the counts."""

    index: int
    unit: np.ndarray
    assessment: Assessment
    evaluations: int
    de_evaluations: int
    generations: int
    wall_time_s: float
    history: History


def _assess_many(problem: Problem, executor: Executor, units) -> list[Assessment]:
    """Assess candidates on the executor: as many jobs as workers, each every n-th candidate."""
    units = [tuple(float(x) for x in u) for u in units]
    n = max(1, min(executor.workers, len(units)))
    chunks = [tuple(units[k::n]) for k in range(n)]  # interleaved: a chunk's cost does not depend on its place
    results = executor.map([AssessJob(problem, c) for c in chunks])
    out: list = [None] * len(units)
    for k, res in enumerate(results):
        out[k::n] = res
    return out


def search(problem: Problem, executor: Executor, settings: SearchSettings = SearchSettings(),
           progress: Callable[[str], None] | None = None) -> SearchResult:
    """Run the search (see the module docstring); `progress` gets one line per generation and polish step."""
    say = progress or (lambda text: None)
    history = History()
    d = len(problem.space.free)
    generations = 0
    sampled = len(problem.samples) > 1
    nominal = dataclasses.replace(problem, samples=problem.samples[:1], quantile=None) if sampled else problem

    def workers(_func, population):
        rows = list(population)
        found = _assess_many(nominal, executor, rows)
        history.add(rows, found, "de")
        return [-a.objective for a in found]

    def callback(*_args, **_kwargs):
        nonlocal generations
        generations += 1
        best = history.assessments[history.best()]
        say(f"generation {generations}/{settings.generations}: best objective {best.objective:.4f} "
            f"({'feasible' if best.feasible else 'infeasible'}), {len(history.assessments)} evaluations, "
            f"{history.elapsed_s:.0f} s")

    with warnings.catch_warnings():  # scipy: "differential_evolution: the 'workers' keyword has overridden updating"
        warnings.simplefilter("ignore", UserWarning)
        differential_evolution(lambda u: 0.0, [(0.0, 1.0)] * d, strategy="best1bin", maxiter=settings.generations,
                               popsize=settings.popsize, tol=settings.tol, seed=settings.seed, init="latinhypercube",
                               x0=problem.space.start_unit, polish=False, updating="deferred", workers=workers,
                               callback=callback)
    de_evaluations = len(history.assessments)
    final = None
    if sampled:
        order = np.argsort([-a.objective for a in history.assessments])
        tops = []
        for k in order:
            if all(np.max(np.abs(history.units[k] - history.units[j])) > 1e-9 for j in tops):
                tops.append(int(k))
            if len(tops) == ROBUST_STARTS:
                break
        units = [history.units[k] for k in tops]
        history.add(units, _assess_many(problem, executor, units), "robust")
        final = FULL
        best = history.assessments[history.best(final)]
        say(f"over {len(problem.samples)} plants: the {len(units)} best nominal designs, best objective "
            f"{best.objective:.4f}")
    if settings.polish_evaluations > 0:
        _polish(problem, executor, history, settings.polish_evaluations, say, final)
    k = history.best(final)
    return SearchResult(k, history.units[k], history.assessments[k], len(history.assessments), de_evaluations,
                        generations, history.elapsed_s, history)


def _polish(problem: Problem, executor: Executor, history: History, budget: int, say, stages=None) -> None:
    """The compass search from the best candidate so far (of `stages`; see the module docstring)."""
    k = history.best(stages)
    u, best = history.units[k].copy(), history.assessments[k].objective
    step, spent, d = POLISH_START_STEP, 0, len(u)
    while step >= POLISH_MIN_STEP and spent + 2 * d <= budget:
        trials = []
        for i in range(d):
            for sign in (1.0, -1.0):
                t = u.copy()
                t[i] = min(max(t[i] + sign * step, 0.0), 1.0)
                if t[i] != u[i]:
                    trials.append(t)
        found = _assess_many(problem, executor, trials)
        history.add(trials, found, "polish")
        spent += len(trials)
        j = int(np.argmax([a.objective for a in found]))
        if found[j].objective > best:
            u, best = trials[j], found[j].objective
        else:
            step /= 2.0
        say(f"polish: objective {best:.4f}, step {step:.4g}, {len(history.assessments)} evaluations, "
            f"{history.elapsed_s:.0f} s")
