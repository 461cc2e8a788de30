"""Limit cycles: whether the loop with its describing functions sustains an oscillation with no command,
at what amplitude and frequency.

With no command the error is e = -X_p.  An oscillation of error amplitude E at omega sustains itself when
the loop linearized at the amplitudes it then produces (linear.balance: the gain band and taper at E, the
coil's current limit, the valve and the frictions at the amplitudes that follow from E) has the loop gain
L(omega, E) = -1 at the plant input: harmonic balance with no drive.  At each E of a grid the frequencies
where L crosses the negative real axis are found (the loop's -180 deg crossings); a cycle lies where |L|
there passes through 1 as E grows.  It is stable (an oscillation near it grows or decays towards it) when
|L| falls through 1 as E grows, unstable when it rises.  The search follows every crossing branch of the
grid; a describing function keeps only the first harmonic, so a cycle's waveform harmonics are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from engine_gimbal.sim.linear.balance import (
    BALANCE_TOL,
    Amplitudes,
    Gains,
    QuasiLinearLoop,
    amplitude_change,
    entry,
    put,
    relaxed_step,
    take,
)

OMEGA_GRID = (1.0, 500.0, 48)  # rad/s: lowest, highest, points (log spaced), capped below the Nyquist limit
ERROR_GRID = (1e-6, 3e-2, 40)  # m: smallest, largest error amplitude, points (log spaced)
INNER_ITERATIONS = 200


@dataclass(frozen=True)
class LimitCycle:
    """A predicted limit cycle: its frequency (rad/s), the first-harmonic amplitudes (error = rod, m; the
    others as linear.balance.Amplitudes, command 0) and whether it is stable (what a long run settles in)."""

    omega_rad_s: float
    error_m: float
    amplitudes: Amplitudes
    gains: Gains
    stable: bool

    def as_dict(self) -> dict:
        return {"omega_rad_s": self.omega_rad_s, "error_m": self.error_m, "stable": self.stable,
                **self.amplitudes.as_dict(), **self.gains.as_dict()}


def undriven(loop: QuasiLinearLoop, omega: float, error_m: float) -> tuple[complex, Gains, Amplitudes]:
    """The loop gain L at the plant input with an error sine of amplitude error_m (m) and no command at
    omega (rad/s), its plant-side describing functions balanced (current limit, valve, frictions) at the
    amplitudes that error produces, from the small signal.  Returns (L, gains, amplitudes)."""
    values, gains, amps = undriven_many(loop, omega, error_m)
    return complex(values[0]), entry(gains, 0), entry(amps, 0)


def undriven_many(loop: QuasiLinearLoop, omega, error_m, start: Gains | None = None
                  ) -> tuple[np.ndarray, Gains, Amplitudes]:
    """`undriven` at each of omega (rad/s, an array (k,)), error_m (m) a number or one per omega, from the
    gains `start` (one per omega; default: the small signal).  The frequencies iterate together, a
    converged one (amplitudes changing by less than BALANCE_TOL) keeping its gains.  Returns L (k,) and
    the gains and amplitudes, arrays (k,)."""
    omega = np.atleast_1d(np.asarray(omega, float))
    error = np.broadcast_to(np.asarray(error_m, float), omega.shape)
    amps, _ = _homogeneous(loop, omega, error, loop.small_signal_gains() if start is None else start)
    gains = loop.gains_at(amps)
    done = np.zeros(omega.shape, bool)
    for _ in range(INNER_ITERATIONS - 1):
        live = np.flatnonzero(~done)
        if live.size == 0:
            break
        old = take(amps, live)
        new, _ = _homogeneous(loop, omega[live], error[live], take(gains, live))
        converged = amplitude_change(old, new) < BALANCE_TOL
        stepped = relaxed_step(old, new, 0.5)
        amps = put(put(amps, live, stepped), live[converged], take(new, converged))
        gains = put(gains, live[~converged], loop.gains_at(take(stepped, ~converged)))
        done[live] = converged
    new, values = _homogeneous(loop, omega, error, gains)
    return values, gains, new


def _homogeneous(loop: QuasiLinearLoop, omega: np.ndarray, error_m: np.ndarray, gains: Gains
                 ) -> tuple[Amplitudes, np.ndarray]:
    """The amplitudes error phasors error_m (real, m) produce through the controller and the plant at
    `gains`, and the loop gain there, at each omega (rad/s): arrays (k,)."""
    g = loop.plant_response(omega, gains)
    c = loop.controller.linear_response(omega, error_amplitude_m=error_m)
    k, n_s = loop.current_per_metre, gains.current
    # the pressure feedback closes around the plant
    current = k * c.error * error_m / (1.0 + k * n_s * c.load_pressure * g["p_load"])
    phasors = {name: g[name] * n_s * current for name in g}
    phasors.update(x_c=np.zeros(omega.shape, complex), error=error_m + 0j, current=current)
    return loop.amplitudes_of(phasors), k * n_s * (c.error * g["x_p"] + c.load_pressure * g["p_load"])


def _crossings(omega: np.ndarray, values: np.ndarray) -> list[int]:
    """Grid intervals [k, k+1] where L crosses the negative real axis (Im L changes sign, Re L < 0)."""
    im, re = values.imag, values.real
    return [k for k in range(len(omega) - 1)
            if np.sign(im[k]) != np.sign(im[k + 1]) and re[k] + (re[k + 1] - re[k]) * im[k] / (im[k] - im[k + 1]) < 0]


def limit_cycles(loop: QuasiLinearLoop, omega_grid=None, error_grid=None) -> tuple[LimitCycle, ...]:
    """The limit cycles the loop sustains with no command (see the module docstring), stable and
    unstable, by error amplitude; none if |L| at every -180 deg crossing stays on one side of 1 over the
    error grid (ERROR_GRID, m) -- the loop then either decays at every amplitude or grows at every one."""
    nyquist = np.pi / loop.h
    lo, hi, n = OMEGA_GRID
    omega = np.geomspace(lo, min(hi, 0.9 * nyquist), n) if omega_grid is None else np.asarray(omega_grid, float)
    errors = np.geomspace(*ERROR_GRID[:2], ERROR_GRID[2]) if error_grid is None else np.asarray(error_grid, float)
    table = np.empty((len(errors), len(omega)), complex)
    gains = None  # each frequency's balance at one error amplitude starts from its own at the one below
    for i, e in enumerate(errors):
        table[i], gains, _ = undriven_many(loop, omega, float(e), gains)
    found = []
    for i in range(len(errors) - 1):
        for k in _crossings(omega, table[i]):
            for k2 in (k - 1, k, k + 1):  # the same branch one row up, within a grid cell
                if 0 <= k2 < len(omega) - 1 and k2 in _crossings(omega, table[i + 1]):
                    g0 = _magnitude_minus_one(loop, omega, k, errors[i])
                    g1 = _magnitude_minus_one(loop, omega, k2, errors[i + 1])
                    if g0 is not None and g1 is not None and np.sign(g0[0]) != np.sign(g1[0]):
                        found.append(_refine(loop, omega, (k, k2), (errors[i], errors[i + 1]), g0[0] > g1[0]))
                    break
    return tuple(sorted((c for c in found if c is not None), key=lambda c: c.error_m))


def _crossing_omega(loop: QuasiLinearLoop, omega: np.ndarray, k: int, error_m: float) -> float | None:
    """The frequency in [omega_k, omega_k+1] where Im L(omega, error_m) = 0 (log omega), or None."""
    def im(x):
        return undriven(loop, float(np.exp(x)), error_m)[0].imag

    a, b = np.log(omega[k]), np.log(omega[k + 1])
    fa, fb = im(a), im(b)
    if np.sign(fa) == np.sign(fb):
        return None
    return float(np.exp(brentq(im, a, b, xtol=1e-10)))


def _magnitude_minus_one(loop: QuasiLinearLoop, omega: np.ndarray, k: int, error_m: float):
    """(|L| - 1, omega) at the -180 deg crossing in grid interval k at error_m, or None."""
    w = _crossing_omega(loop, omega, k, error_m)
    if w is None:
        return None
    value = undriven(loop, w, error_m)[0]
    return (abs(value) - 1.0, w) if value.real < 0 else None


def _refine(loop: QuasiLinearLoop, omega: np.ndarray, cells: tuple[int, int], bracket: tuple[float, float],
            stable: bool) -> LimitCycle | None:
    """The cycle between two error amplitudes: |L| = 1 at the crossing (brentq in log E)."""
    def g(x):
        e = float(np.exp(x))
        for k in dict.fromkeys((cells[0], cells[1], cells[0] - 1, cells[1] + 1)):
            if 0 <= k < len(omega) - 1:
                r = _magnitude_minus_one(loop, omega, k, e)
                if r is not None:
                    return r[0]
        raise ValueError("lost the crossing")

    try:
        x = brentq(g, np.log(bracket[0]), np.log(bracket[1]), xtol=1e-6)
    except ValueError:
        return None
    e = float(np.exp(x))
    for k in dict.fromkeys((cells[0], cells[1], cells[0] - 1, cells[1] + 1)):
        if 0 <= k < len(omega) - 1:
            r = _magnitude_minus_one(loop, omega, k, e)
            if r is not None:
                _, gains, amps = undriven(loop, r[1], e)
                return LimitCycle(r[1], e, amps, gains, stable)
    return None
