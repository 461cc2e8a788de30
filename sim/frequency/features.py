"""Features of a frequency response, read off the data: extrema, resonances, bandwidth, crossings.

Amplitude peaks and dips are interior local extrema with a prominence of at least PROMINENCE_DB,
refined by the parabola through the grid point and its neighbours.  Near each, the frequency where
the phase changes fastest per unit of log omega -- falls fastest for a peak, rises fastest for a dip.
For a second-order factor 1/(s^2/w^2 + 2 zeta s/w + 1) that slope is extremal at omega = w exactly (it
is symmetric in log(omega/w)), so it marks the resonance, while the amplitude peaks lower, at
w sqrt(1 - 2 zeta^2).  For closed-loop responses also the low-frequency gain (amplitude at the lowest
grid frequency), the -3 dB bandwidth (first frequency 3 dB below that gain, or below the known DC gain
when the grid does not reach the flat region: see `bandwidth`) and the first -90 deg phase crossing,
both interpolated linearly in log omega.  Frequencies in rad/s, amplitudes in dB,
phases in deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import FrequencyResponse

PROMINENCE_DB = 0.5  # peaks and dips shallower than this are wiggles, not features
PHASE_WINDOW_RATIO = 1.5  # the steepest phase change is sought within omega_peak / 1.5 ... omega_peak * 1.5
BANDWIDTH_DROP_DB = 3.0
PHASE_CROSSING_DEG = -90.0
FLAT_DB = 0.5  # the lowest grid point is in the flat low-frequency region if within this of the known DC gain


@dataclass(frozen=True)
class Extremum:
    """One amplitude peak or dip.  omega_rad_s / amplitude_db: the grid point; refined_*: the parabola
    through it and its neighbours; phase_omega_rad_s: where the phase falls fastest (peak) or rises
    fastest (dip) per unit log omega near it, None if it does neither there (rad/s)."""

    kind: str  # "peak" or "dip"
    omega_rad_s: float
    amplitude_db: float
    prominence_db: float
    refined_omega_rad_s: float
    refined_amplitude_db: float
    phase_omega_rad_s: float | None
    grid_step: float | None = None  # relative spacing of the grid there, sqrt(w[i+1] / w[i-1]) - 1


@dataclass(frozen=True)
class ResponseFeatures:
    """Features of one channel and source.  Frequencies in rad/s; None where not inside the grid."""

    channel: str | None
    source: str | None
    extrema: tuple[Extremum, ...]
    low_frequency_omega_rad_s: float
    low_frequency_gain_db: float
    bandwidth_rad_s: float | None  # first omega BANDWIDTH_DROP_DB below the reference (see bandwidth)
    phase_crossing_rad_s: float | None  # first omega where the phase falls through PHASE_CROSSING_DEG
    phase_crossing_below_grid: bool = False  # None above because the phase is past it at the first point
    bandwidth_below_grid: bool = False  # None above because the gain is already below the level at the first point
    bandwidth_reference_db: float | None = None  # the gain the drop is measured from
    low_frequency_flat: bool | None = None  # the lowest grid point within FLAT_DB of the known DC gain (None: unknown)
    highest_omega_rad_s: float | None = None  # the grid's top (a feature not inside the grid is below or above it)
    curve: str = ""  # the command amplitude (FrequencyResponse.curve), '' when unknown


@dataclass(frozen=True)
class Difference:
    """Largest |simulated - linear twin| of one channel over their common frequencies (phase modulo 360):
    the twin's source (linearized or small_signal) and the curve's command amplitude."""

    channel: str
    amplitude_db: float
    amplitude_omega_rad_s: float
    phase_deg: float | None
    phase_omega_rad_s: float | None
    source: str | None = "linearized"
    curve: str = ""


@dataclass(frozen=True)
class Extrema:
    """Interior local extrema of an amplitude curve: tuples of (omega_rad_s, amplitude_db)."""

    maxima: tuple[tuple[float, float], ...]
    minima: tuple[tuple[float, float], ...]


def wrap_deg(angle_deg):
    """Angle(s) in degrees reduced modulo 360 into (-180, 180]: phases are compared modulo 360."""
    return 180.0 - np.mod(180.0 - np.asarray(angle_deg, dtype=float), 360.0)


def _curvature(x, y) -> float:
    """Half the second derivative of the parabola through three points."""
    d0, d1 = (y[1] - y[0]) / (x[1] - x[0]), (y[2] - y[1]) / (x[2] - x[1])
    return (d1 - d0) / (x[2] - x[0])


def parabola_vertex(x, y) -> tuple[float, float]:
    """Vertex (x, y) of the parabola through three points (any spacing); the middle point if they are
    collinear."""
    (x0, x1, _), (y0, y1, _) = x, y
    curv = _curvature(x, y)
    if curv == 0.0:
        return float(x1), float(y1)
    d0 = (y1 - y0) / (x1 - x0)
    xv = 0.5 * (x0 + x1) - d0 / (2.0 * curv)
    return float(xv), float(y0 + d0 * (xv - x0) + curv * (xv - x0) * (xv - x1))


def amplitude_extrema(omega_rad_s, amplitude_db) -> Extrema:
    """Interior local maxima and minima of an amplitude curve, each refined by the parabola through
    the extreme grid point and its two neighbours (any spacing).  omega in rad/s, amplitude in dB."""
    w = np.asarray(omega_rad_s, dtype=float)
    a = np.asarray(amplitude_db, dtype=float)
    if w.ndim != 1 or a.shape != w.shape or w.size < 3:
        raise InputError(f"omega_rad_s and amplitude_db must be 1-D of one length >= 3, got shapes {w.shape} "
                         f"and {a.shape}")
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(a))):
        raise InputError("omega_rad_s and amplitude_db must be finite, got NaN or inf")
    if np.any(np.diff(w) <= 0.0):
        i = int(np.flatnonzero(np.diff(w) <= 0.0)[0])
        raise InputError(f"omega_rad_s must increase strictly, got {w[i + 1]:g} after {w[i]:g} (index {i + 1})")

    def refine(i):
        return parabola_vertex(w[i - 1:i + 2], a[i - 1:i + 2])

    inner = np.arange(1, w.size - 1)
    up = inner[(a[inner] > a[inner - 1]) & (a[inner] >= a[inner + 1])]
    down = inner[(a[inner] < a[inner - 1]) & (a[inner] <= a[inner + 1])]
    return Extrema(maxima=tuple(refine(i) for i in up), minima=tuple(refine(i) for i in down))


def _extremum_indices(a: np.ndarray) -> list[tuple[int, str, float]]:
    from scipy.signal import find_peaks

    out = []
    for sign, kind in ((1.0, "peak"), (-1.0, "dip")):
        idx, props = find_peaks(sign * a, prominence=PROMINENCE_DB)
        out += [(int(i), kind, float(p)) for i, p in zip(idx, props["prominences"])]
    return sorted(out)


def _refine(w: np.ndarray, a: np.ndarray, i: int, kind: str) -> tuple[float, float]:
    ext = amplitude_extrema(w[i - 1:i + 2], a[i - 1:i + 2])
    found = ext.maxima if kind == "peak" else ext.minima
    return found[0] if found else (float(w[i]), float(a[i]))


def _steepest_phase(w: np.ndarray, phase: np.ndarray, lo: int, hi: int, sign: float) -> float | None:
    """omega (rad/s) of the most negative (sign -1) or most positive (sign +1) slope d phase / d ln omega
    between grid points lo and hi; slopes are taken between neighbours at their geometric midpoint and
    the extreme one refined by a parabola in ln omega.  None if no slope there has that sign."""
    x = np.log(w[lo:hi + 1])
    if x.size < 2:
        return None
    slope = sign * np.diff(phase[lo:hi + 1]) / np.diff(x)
    mid = 0.5 * (x[1:] + x[:-1])
    j = int(np.argmax(slope))
    if slope[j] <= 0.0:
        return None
    xv = mid[j]
    if 0 < j < slope.size - 1:
        x3, y3 = mid[j - 1:j + 2], slope[j - 1:j + 2]
        if _curvature(x3, y3) < 0.0:
            xv = float(np.clip(parabola_vertex(x3, y3)[0], x3[0], x3[2]))
    return float(np.exp(xv))


def _first_crossing(w: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """First omega where y falls from above `level` to at or below it, linear in ln omega; None if it
    does not within the grid (or is already at or below it at the first point)."""
    if y[0] <= level:
        return None
    below = np.flatnonzero(y <= level)
    if not below.size:
        return None
    k = int(below[0])
    x0, x1 = math.log(w[k - 1]), math.log(w[k])
    return float(math.exp(x0 + (x1 - x0) * (y[k - 1] - level) / (y[k - 1] - y[k])))


@dataclass(frozen=True)
class Bandwidth:
    """The -3 dB point of a response: omega (rad/s, None if not inside the grid), whether it lies below
    the grid, the reference gain (dB) and whether the lowest grid point is flat (None: DC gain unknown)."""

    omega_rad_s: float | None
    below_grid: bool
    reference_db: float
    flat: bool | None


def bandwidth(omega_rad_s: np.ndarray, amplitude_db: np.ndarray, dc_gain_db: float | None = None) -> Bandwidth:
    """The first omega BANDWIDTH_DROP_DB below the reference gain, linear in ln omega.  The reference
    is the gain at the lowest grid point when that point lies in the flat low-frequency region: always
    when the DC gain is unknown (dc_gain_db None), else when it is within FLAT_DB of dc_gain_db.
    Otherwise the lowest point is not flat (the grid starts above the bandwidth, or on a resonant rise)
    and the reference is the known DC gain itself (0 dB for a closed loop X/X_c, which tracks at DC); if
    the gain is already at or below the level at the lowest point, the -3 dB point is below the grid (it
    is assumed the gain does not dip below the level under the grid and come back)."""
    a0 = float(amplitude_db[0])
    flat = None if dc_gain_db is None else abs(a0 - dc_gain_db) <= FLAT_DB
    reference = a0 if flat in (None, True) else float(dc_gain_db)
    level = reference - BANDWIDTH_DROP_DB
    below = flat is False and a0 <= level
    return Bandwidth(None if below else _first_crossing(omega_rad_s, amplitude_db, level), below, reference, flat)


def response_features(fr: FrequencyResponse, dc_gain_db: float | None = None) -> ResponseFeatures:
    """Peaks, dips, steepest phase change, low-frequency gain, -3 dB bandwidth and -90 deg crossing of
    one response (see the module docstring and `bandwidth`: dc_gain_db is the channel's known DC gain,
    0 dB for a closed loop); frequencies in rad/s, amplitudes in dB."""
    w, a = fr.omega_rad_s, fr.amplitude_db
    phase = None if fr.phase_deg is None else np.unwrap(fr.phase_deg, period=360.0)
    found = _extremum_indices(a) if w.size >= 3 else []
    extrema = []
    for n, (i, kind, prominence) in enumerate(found):
        phase_w = None
        if phase is not None:  # search between the neighbouring extrema, at most a factor 1.5 away
            lo = max(found[n - 1][0] if n else 0, int(np.searchsorted(w, w[i] / PHASE_WINDOW_RATIO)))
            hi = min(found[n + 1][0] if n + 1 < len(found) else w.size - 1,
                     int(np.searchsorted(w, w[i] * PHASE_WINDOW_RATIO, side="right")) - 1)
            phase_w = _steepest_phase(w, phase, lo, hi, -1.0 if kind == "peak" else 1.0)
        rw, ra = _refine(w, a, i, kind)
        step = float(np.sqrt(w[i + 1] / w[i - 1]) - 1.0)
        extrema.append(Extremum(kind, float(w[i]), float(a[i]), prominence, rw, ra, phase_w, step))
    bw = bandwidth(w, a, dc_gain_db)
    return ResponseFeatures(
        fr.channel, fr.source, tuple(extrema), float(w[0]), float(a[0]), bw.omega_rad_s,
        None if phase is None else _first_crossing(w, phase, PHASE_CROSSING_DEG),
        phase is not None and bool(phase[0] <= PHASE_CROSSING_DEG), bw.below_grid, bw.reference_db, bw.flat,
        float(w[-1]), fr.curve)


def largest_difference(simulated: FrequencyResponse, linearized: FrequencyResponse) -> Difference | None:
    """Largest |simulated - linearized| amplitude (dB) and phase (deg, modulo 360) at the frequencies
    both hold (relative match 1e-9); None if they share none."""
    ws, wl = simulated.omega_rad_s, linearized.omega_rad_s
    k = np.searchsorted(wl, ws).clip(0, wl.size - 1)
    k = np.where((k > 0) & (np.abs(wl[k - 1] - ws) < np.abs(wl[k] - ws)), k - 1, k)
    both = np.isclose(wl[k], ws, rtol=1e-9, atol=0.0)
    if not both.any():
        return None
    w, ks = ws[both], k[both]
    da = np.abs(simulated.amplitude_db[both] - linearized.amplitude_db[ks])
    ia = int(np.argmax(da))
    if simulated.phase_deg is None or linearized.phase_deg is None:
        return Difference(simulated.channel, float(da[ia]), float(w[ia]), None, None, linearized.source,
                          simulated.curve)
    dp = np.abs(wrap_deg(simulated.phase_deg[both] - linearized.phase_deg[ks]))
    ip = int(np.argmax(dp))
    return Difference(simulated.channel, float(da[ia]), float(w[ia]), float(dp[ip]), float(w[ip]),
                      linearized.source, simulated.curve)
