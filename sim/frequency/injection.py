"""The loop gain measured the rig's way: a current-injection sweep (`open_loop_direct`) whose grid is
refined automatically around the crossings, so margins can be read off the measurement.

A first sweep on a coarse log grid (`COARSE_FREQUENCIES`, 2-600 rad/s: every crossing of the
shipped presets lies inside, and gaps of under 10 % of omega resolve a phase dip of one composite
mode) finds the brackets -- neighbouring frequencies between which the loop's amplitude crosses 0 dB
or its unwrapped phase crosses -180 + 360 k deg, and the neighbours of the largest |S| and |S - 1/2|
(the modulus and disk margins).  Each round then measures `REFINE_POINTS` new frequencies log spaced
inside every bracket and finds the brackets again on the merged grid; after `ROUNDS` rounds a
bracket is 1.095^(1/25) wide, 0.4 % of omega, where the interpolant's error is far below what the
margins are compared to.  The same sine-fit estimator as every sweep measures each point.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from engine_gimbal.sim.frequency.sweep import SweepJob, SweepResult, resolve, run_sweep
from engine_gimbal.sim.linear.loopgain import LoopResponse
from engine_gimbal.sim.plant.setup import Setup

COARSE_FREQUENCIES = tuple(float(w) for w in np.round(np.geomspace(2.0, 600.0, 64), 4))  # rad/s
REFINE_POINTS = 4  # new frequencies inside each bracket per round
ROUNDS = 2
CHANNEL = "open_loop_direct"


@dataclass(frozen=True)
class MeasuredLoop:
    """The measured loop gain on its merged grid, and the sweeps that made it (coarse first)."""

    loop: LoopResponse
    sweeps: tuple[SweepResult, ...]

    @property
    def frequencies_per_round(self) -> tuple[int, ...]:
        return tuple(len(s.omega_rad_s) for s in self.sweeps)


def brackets(omega: np.ndarray, gain: np.ndarray) -> list[tuple[float, float]]:
    """The grid intervals (rad/s) that hold a gain crossing, a phase crossing, or the largest |S| or
    |S - 1/2| (S = 1/(1 + L)), for one loop's complex gain over omega."""
    amp = np.log(np.abs(gain))
    phase = np.unwrap(np.angle(gain))
    branch = np.floor((phase + np.pi) / (2 * np.pi))
    ks = set(np.flatnonzero(np.sign(amp[:-1]) != np.sign(amp[1:])).tolist())
    ks |= set(np.flatnonzero(branch[:-1] != branch[1:]).tolist())
    s = 1.0 / (1.0 + gain)
    for peak in (int(np.argmax(np.abs(s))), int(np.argmax(np.abs(s - 0.5)))):
        ks |= {k for k in (peak - 1, peak) if 0 <= k < len(omega) - 1}
    return [(float(omega[k]), float(omega[k + 1])) for k in sorted(ks)]


def refinement(omega: np.ndarray, gain: np.ndarray, points: int = REFINE_POINTS) -> tuple[float, ...]:
    """The new frequencies of one round: `points` log spaced inside every bracket (rad/s, rounded to
    1e-6 rad/s), none already on the grid."""
    new = set()
    have = {round(float(w), 6) for w in omega}
    for lo, hi in brackets(omega, gain):
        for w in np.geomspace(lo, hi, points + 2)[1:-1]:
            x = round(float(w), 6)
            if x not in have:
                new.add(x)
    return tuple(sorted(new))


def measure_loop(job: SweepJob, setup: Setup | None = None, coarse=COARSE_FREQUENCIES, rounds: int = ROUNDS,
                 points: int = REFINE_POINTS, progress: Callable[[str], None] | None = None) -> MeasuredLoop:
    """Sweep `job` (its frequencies replaced by `coarse`, the injection twin on) and refine around the
    crossings for `rounds` rounds; the loop gain on the merged grid as a data source (interpolated
    between its points)."""
    job = replace(job, frequencies_rad_s=tuple(coarse), direct=True)
    sweeps = []
    omega, gain = np.zeros(0), np.zeros(0, complex)
    grid = tuple(coarse)
    for r in range(rounds + 1):
        if progress is not None:
            progress(f"injection sweep {'coarse' if r == 0 else f'refinement {r}'}: {len(grid)} frequencies")
        res = run_sweep(resolve(replace(job, frequencies_rad_s=grid), setup))
        sweeps.append(res)
        omega = np.concatenate([omega, res.omega_rad_s])
        gain = np.concatenate([gain, res.responses[CHANNEL]])
        order = np.argsort(omega)
        omega, gain = omega[order], gain[order]
        if r == rounds:
            break
        fine = np.isfinite(gain)
        grid = refinement(omega[fine], gain[fine], points)
        if not grid:
            break
    ok = np.isfinite(gain)
    source = f"simulated current injection, {job.amplitude_deg:g} deg"
    return MeasuredLoop(LoopResponse.single(omega[ok], gain[ok], source), tuple(sweeps))


def loop_from_response(r, source: str | None = None) -> LoopResponse:
    """A measured loop gain (a FrequencyResponse with phase: the sweep's open_loop_direct, or a rig's
    plain table of the same quantity) as a data source."""
    label = source or (r.label() if r.channel is not None else "measured loop gain")
    return LoopResponse.single(r.omega_rad_s, r.complex(), label)
