"""The round trip that says how far a fit can be trusted: co-simulated data (stepped-sine sweeps of the
co-simulation, not the linearization) at known parameter values, measurement noise added, the fit run on
each noisy copy, and its errors over its own standard errors.

If the estimate is unbiased and its standard errors are right, the normalized errors
(estimate - truth) / sigma of many seeds have mean 0 and rms 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.fit.data import FitData
from engine_gimbal.sim.fit.estimate import FitResult, Noise, fit_model
from engine_gimbal.sim.fit.model import ModelFamily
from engine_gimbal.sim.frequency.sweep import SweepJob, resolve, run_sweep


def cosimulated(family: ModelFamily, truth) -> np.ndarray:
    """The family's channel at `truth` (SI, in the order of family.free) from a plain `gimbal sweep` of the
    data's grid (its own settling rule, no injection twin): complex, per frequency."""
    sets = family.sets + tuple(Setting(f.name, float(v), "truth") for f, v in zip(family.free, truth))
    job = SweepJob(family.model, family.config, family.preset, family.omega_rad_s, family.amplitude_deg,
                   direct=False, sets=sets)
    result = run_sweep(resolve(job), engine=family.engine, executor=family.executor, workers=family.workers)
    return result.responses[family.channel]


def noisy(response: np.ndarray, noise: Noise, seed: int) -> np.ndarray:
    """The response with normal noise of noise.amplitude_db on its amplitude (dB) and noise.phase_deg on its
    phase (deg), from numpy's default generator at `seed`."""
    rng = np.random.default_rng(seed)
    db = rng.normal(0.0, noise.amplitude_db, response.shape)
    deg = rng.normal(0.0, noise.phase_deg, response.shape)
    return response * 10.0 ** (db / 20.0) * np.exp(1j * np.radians(deg))


@dataclass(frozen=True)
class RoundTrip:
    """The fits of the seeds and their normalized errors (seeds x parameters)."""

    truth: np.ndarray
    seeds: tuple[int, ...]
    results: tuple[FitResult, ...]

    @property
    def normalized(self) -> np.ndarray:
        return np.array([(r.estimate - self.truth) / r.sigma for r in self.results])

    @property
    def mean(self) -> np.ndarray:
        return self.normalized.mean(axis=0)

    @property
    def rms(self) -> np.ndarray:
        return np.sqrt(np.mean(self.normalized**2, axis=0))

    @property
    def relative_sigma(self) -> np.ndarray:
        """sigma / |truth| per parameter, the mean over the seeds (inf where the truth is 0)."""
        with np.errstate(divide="ignore"):
            return np.mean([r.sigma / np.abs(self.truth) for r in self.results], axis=0)


def round_trip(family: ModelFamily, truth, noise: Noise, seeds, holdout: np.ndarray | None = None,
               given: Noise | None = None, report: Callable[[str], None] | None = None) -> RoundTrip:
    """Co-simulate the family at `truth` once, add `noise` for every seed, fit each copy (the noise level
    `given`, or estimated from the residuals when None); `holdout` marks held-out frequencies."""
    report = report or (lambda text: None)
    truth = np.asarray(truth, float)
    clean = cosimulated(family, truth)
    omega = np.array(family.omega_rad_s)
    held = np.zeros(omega.shape, bool) if holdout is None else np.asarray(holdout, bool)
    results = []
    for seed in seeds:
        data = FitData(omega, noisy(clean, noise, seed), family.channel, family.amplitude_deg, held,
                       f"co-simulated, seed {seed}")
        results.append(fit_model(family, data, given))
        report(f"seed {seed}: " + ", ".join(f"{f.name} {v:.5g} +- {s:.2g}" for f, v, s in
                                             zip(family.free, results[-1].estimate, results[-1].sigma)))
    return RoundTrip(truth, tuple(seeds), tuple(results))
