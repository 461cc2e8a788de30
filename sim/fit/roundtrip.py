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
from engine_gimbal.sim.fit.estimate import FitResult, Noise, deviations, difference_steps, fit_model, weighted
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


def _jacobian(responses: np.ndarray, steps_si: np.ndarray, reference: np.ndarray, noise: Noise) -> np.ndarray:
    """d(weighted deviations from `reference`)/d(parameter, SI) by forward differences of `responses` (the
    point first, then one per step)."""
    base = weighted(*deviations(responses[0], reference), noise)
    return np.column_stack([(weighted(*deviations(r, reference), noise) - base) / h
                            for r, h in zip(responses[1:], steps_si)])


def ideal_normalized(family: ModelFamily, truth, noise: Noise, seeds) -> np.ndarray:
    """What the seeds' noise draws alone give (seeds x parameters): the normalized errors of the exact
    linearized estimator, -(J'J)^-1 J' e / sigma, J the simulated response's Jacobian at the truth (steps of
    half a standard error, as the fit's) and e the draws of `noisy` over the noise level `noise`.  The fit's
    statistics differ from these by what the estimator itself adds (nonlinearity, the estimated noise
    level); these differ from mean 0 and rms 1 by the draws' own luck."""
    truth = np.asarray(truth, float)
    scale = np.array([f.scale for f in family.free])
    settle_s = family.context(family.start).settle_s
    clean = family.simulated([truth], settle_s)[0]
    linear = family.linearized([truth] + [truth + np.eye(len(truth))[k] * 0.01 * scale[k] for k in range(len(truth))])
    steps = difference_steps(_jacobian(linear, 0.01 * scale, clean, noise)) * scale
    points = [truth] + [truth + np.eye(len(truth))[k] * steps[k] for k in range(len(truth))]
    j = _jacobian(family.simulated(points, settle_s), steps, clean, noise)
    cov = np.linalg.inv(j.T @ j)
    sigma = np.sqrt(np.diag(cov))
    out = []
    for seed in seeds:
        e = weighted(*deviations(clean, noisy(clean, noise, seed)), noise)  # model minus data at the truth
        out.append(-cov @ j.T @ e / sigma)
    return np.array(out)
