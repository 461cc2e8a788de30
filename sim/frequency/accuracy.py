"""How far a linear twin lies from the simulated sweep: worst per-frequency errors, and the best single
fixed proportional gain as the yardstick a linear model without describing functions could reach.

An error is the linear curve against the simulated one at each frequency: |20 log10 |H_lin / H_sim||
in dB and |angle(H_lin / H_sim)| in deg (modulo 360); a curve's figure is its worst over the frequencies
asked for.  The fixed gain is the small-signal loop with one proportional gain for the whole curve
(linear.loop.fixed_gain_channels), chosen to minimize the worst dB error over the channels together (one
loop, one gain): a scan of GAIN_SCAN points, then a bounded refinement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from engine_gimbal.sim.linear.loop import fixed_gain_channels

GAIN_SCAN = (0.25, 4.0, 241)  # proportional gain: lowest and highest as multiples of K_p, points (log spaced)


@dataclass(frozen=True)
class WorstError:
    """A curve's worst errors against the simulation: dB and deg, each with the frequency (rad/s) and
    channel where it occurs."""

    db: float
    db_omega_rad_s: float
    db_channel: str
    deg: float
    deg_omega_rad_s: float
    deg_channel: str


def errors_db_deg(linear: np.ndarray, simulated: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frequency |dB| and |deg| errors of a linear response against the simulated one (complex)."""
    ratio = np.asarray(linear) / np.asarray(simulated)
    return np.abs(20.0 * np.log10(np.abs(ratio))), np.abs(np.degrees(np.angle(ratio)))


def worst_error(omega, linear: dict, simulated: dict, channels=("x_p", "x_l1")) -> WorstError:
    """The worst dB and deg errors over omega (rad/s) and the channels (name -> complex array each)."""
    omega = np.asarray(omega, float)
    db, deg = [], []
    for ch in channels:
        e_db, e_deg = errors_db_deg(linear[ch], simulated[ch])
        db += [(float(v), float(w), ch) for v, w in zip(e_db, omega)]
        deg += [(float(v), float(w), ch) for v, w in zip(e_deg, omega)]
    (d, dw, dc), (p, pw, pc) = max(db), max(deg)
    return WorstError(d, dw, dc, p, pw, pc)


@dataclass(frozen=True)
class FixedGain:
    """The best single fixed proportional gain (v/e) for a curve and its worst errors."""

    gain: float
    error: WorstError


def best_fixed_gain(ss, preset, current_per_metre: float, h: float, omega, simulated: dict, delay: float = 0.0,
                    channels=("x_p", "x_l1")) -> FixedGain:
    """The proportional gain minimizing the worst dB error of the small-signal loop against `simulated`
    (channel -> complex over omega rad/s) over the channels together, and its worst errors."""
    lo, hi, n = GAIN_SCAN
    k_p = preset.pid.k_p

    def worst_db(gains):
        lin = fixed_gain_channels(ss, preset, current_per_metre, h, omega, gains, delay)
        return np.max([errors_db_deg(lin[ch], simulated[ch][None, :])[0].max(axis=1) for ch in channels], axis=0)

    scan = np.geomspace(lo * k_p, hi * k_p, n)
    values = worst_db(scan)
    i = int(np.argmin(values))
    a, b = scan[max(i - 1, 0)], scan[min(i + 1, n - 1)]
    best = minimize_scalar(lambda g: float(worst_db([g])[0]), bounds=(a, b), method="bounded",
                           options={"xatol": 1e-6 * k_p})
    gain = float(best.x) if best.fun <= values[i] else float(scan[i])
    lin = fixed_gain_channels(ss, preset, current_per_metre, h, omega, [gain], delay)
    return FixedGain(gain, worst_error(omega, {ch: lin[ch][0] for ch in channels}, simulated, channels))
