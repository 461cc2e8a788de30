"""The tuned design checked by simulation: stepped-sine sweeps of the co-simulation (the compiled kernel,
robust.evaluate's simulated route) of the start and of the tuned configuration, on the nominal plant and
on every plant sample, each specification checked on them as `gimbal check` checks a sweep (envelope,
and its [margins] on the current-injection loop gain).

The tuned design is simulated from the overlay file as written (its path as the run's --config), so
what is verified is what a user loads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.executor import Executor
from engine_gimbal.sim.frequency.spec import Specification
from engine_gimbal.sim.robust.evaluate import SampleJob, StudyBase, spec_check

MARGIN_FIGURES = ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "modulus_margin", "disk_alpha")


@dataclass(frozen=True)
class Design:
    """A design to simulate: the run it is (model, configuration, preset, --set values)."""

    label: str
    model: str | None
    config: str | None
    preset: str | None
    sets: tuple[Setting, ...]


@dataclass(frozen=True)
class Simulated:
    """One design on one plant, simulated: per specification its score and pass, the margins read off the
    sweep, the followed response on the grid (complex; None if it failed) and the failure."""

    scores: tuple[float, ...]
    passed: tuple[bool, ...]
    margins: dict
    response: np.ndarray | None
    error: str | None = None


@dataclass(frozen=True)
class Verification:
    """Per design label, its Simulated per plant (the problem's samples in order)."""

    specs: tuple[Specification, ...]
    designs: dict  # label -> tuple[Simulated, ...]

    def pass_rate(self, label: str, spec_index: int) -> float:
        runs = self.designs[label]
        return float(np.mean([r.passed[spec_index] for r in runs])) if runs else math.nan


def simulate_designs(designs: list[Design], specs: tuple[Specification, ...], frequencies, amplitude_deg: float,
                     samples: tuple[tuple[Setting, ...], ...], executor: Executor, progress=None) -> Verification:
    """Every design on every plant sample, simulated (one job per design and chunk of samples)."""
    jobs, owners = [], []
    n = max(1, executor.workers)
    indexed = list(enumerate(samples))
    for d in designs:
        base = StudyBase(d.model, d.config, d.preset, d.sets, tuple(frequencies), amplitude_deg, specs[0])
        for k in range(n):
            chunk = tuple((i, s) for i, s in indexed[k::n])
            if chunk:
                jobs.append(SampleJob(base, "simulate", chunk))
                owners.append(d.label)
    results = executor.map(jobs, progress)
    grid = np.asarray(frequencies, float)
    out = {d.label: [None] * len(samples) for d in designs}
    for label, found in zip(owners, results):
        for index, e in found:
            out[label][index] = _simulated(e, specs, grid)
    return Verification(specs, {k: tuple(v) for k, v in out.items()})


def _simulated(e, specs, grid) -> Simulated:
    if e.error is not None or e.response is None:
        return Simulated(tuple(-math.inf for _ in specs), tuple(False for _ in specs), {}, None, e.error)
    checks = [spec_check(s, grid, e.response, e.figures, "simulated") for s in specs]
    figures = {k: (None if not math.isfinite(e.figures[k]) else float(e.figures[k])) for k in MARGIN_FIGURES}
    return Simulated(tuple(float(c.score) for c in checks), tuple(bool(c.passed) for c in checks), figures, e.response)
