"""Stability margins of a loop from its loop gain (`linear.loopgain.LoopResponse`), any source.

Per loop, broken one at a time with the others closed (l_i = 1/S_ii - 1, S = (I + L)^-1; for one
loop l = L):

* every phase crossing (the unwrapped phase of l at -180 + 360 k deg) with its gain margin
  GM = -20 log10 |l| dB (> 0: the gain may grow by GM; < 0: it may shrink by |GM|), and the lowest
  one (smallest |GM|: the nearest to instability either way);
* every gain crossing (|l| = 1) with its phase margin PM = 180 deg + the phase (wrapped to
  (-180, 180]), and the lowest;
* the delay margin min PM_k / omega_k over the gain crossings (s): the extra loop delay that closes
  the phase margin there (exact for whole control cycles, whose z^-m is e^{-j omega m h} on the unit
  circle; a fraction of a cycle differs by the zero-order hold's aliasing, negligible well below
  Nyquist);
* the modulus margin 1/max|S_ii| (the smallest distance of l to -1) and where it is;
* the disk margin, the balanced (skew sigma = 0) definition of Seiler, Packard and Gahinet ("An
  introduction to disk margins", IEEE Control Systems 2020; MATLAB's `diskmargin`): alpha =
  1/max|S_ii - 1/2| = 2/max|S_ii - T_ii|, the simultaneous gain and phase variation
  f = (1 + delta alpha/2)/(1 - delta alpha/2), |delta| <= 1, that the loop tolerates: gains from
  (2 - alpha)/(2 + alpha) to (2 + alpha)/(2 - alpha) together with phases up to +-2 atan(alpha/2);
* the loop gain at each given mode frequency (the composite rod-loop modes: how far below 0 dB the
  notches hold the structure).

For several loops the multiloop disk margin is bounded below by 1/max sigma_max(S - I/2) (exact for
one loop; mu would give it exactly).  Crossings are bracketed on the source's grid and solved
(zoomed on log-spaced grids, vectorized) on `LoopResponse.at`: exactly for a model, on the interpolant for data.
Everything is in SI inside (rad/s, s, rad); dB and deg are the record's edge units.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from engine_gimbal.sim.linear.loopgain import LoopResponse

OVERSAMPLE = 8  # the modulus and disk margins of data: its grid subdivided this many times, then refined


@dataclass(frozen=True)
class Crossing:
    """A crossing at omega_rad_s: the gain margin (dB) at a phase crossing, the phase margin (deg) at a
    gain crossing; with the loop's amplitude (dB) and phase (deg, unwrapped) there."""

    omega_rad_s: float
    margin: float
    amplitude_db: float
    phase_deg: float


@dataclass(frozen=True)
class ModeGain:
    """The loop gain at a mode of the plant: its frequency (rad/s) and damping, the loop's amplitude (dB)
    and phase (deg) there, and the margin to 0 dB (dB, > 0 below)."""

    omega_rad_s: float
    zeta: float
    amplitude_db: float
    phase_deg: float

    @property
    def margin_db(self) -> float:
        return -self.amplitude_db


@dataclass(frozen=True)
class LoopMargins:
    """The margins of one loop broken with the others closed (see the module docstring)."""

    loop: str
    phase_crossings: tuple[Crossing, ...]
    gain_crossings: tuple[Crossing, ...]
    modulus_margin: float  # 1/max|S_ii|
    modulus_omega_rad_s: float
    disk_alpha: float  # balanced disk margin alpha (sigma = 0)
    disk_omega_rad_s: float
    mode_gains: tuple[ModeGain, ...] = ()

    @property
    def gain_margin(self) -> Crossing | None:
        """The phase crossing of the smallest |GM| (None: no phase crossing in the band)."""
        return min(self.phase_crossings, key=lambda c: abs(c.margin), default=None)

    @property
    def phase_margin(self) -> Crossing | None:
        """The gain crossing of the lowest PM (None: no gain crossing in the band)."""
        return min(self.gain_crossings, key=lambda c: c.margin, default=None)

    @property
    def delay_margin_s(self) -> float | None:
        """min PM_k / omega_k over the gain crossings, s (0 where a PM is not positive); None without one."""
        if not self.gain_crossings:
            return None
        return min(max(np.radians(c.margin), 0.0) / c.omega_rad_s for c in self.gain_crossings)

    @property
    def modulus_margin_db(self) -> float:
        return float(20 * np.log10(self.modulus_margin))

    @property
    def disk_gain_range_db(self) -> tuple[float, float]:
        """The gain variation the disk tolerates, dB (lower, upper); upper is inf for alpha >= 2."""
        a = self.disk_alpha
        lo = 20 * np.log10((2 - a) / (2 + a)) if a < 2 else -np.inf
        return float(lo), float(-lo)

    @property
    def disk_phase_deg(self) -> float:
        """The phase variation the disk tolerates (with the gain range), deg."""
        return float(np.degrees(2 * np.arctan(self.disk_alpha / 2)))

    def figures(self) -> dict:
        """The figures a specification's [margins] name (frequency.spec.MARGIN_KEYS): gain margin (dB, of
        the nearest phase crossing), phase margin (deg), delay margin (s), modulus margin, disk alpha;
        None where the band has no crossing."""
        gm, pm = self.gain_margin, self.phase_margin
        return {"gain_margin_db": None if gm is None else gm.margin,
                "phase_margin_deg": None if pm is None else pm.margin,
                "delay_margin_s": self.delay_margin_s, "modulus_margin": self.modulus_margin,
                "disk_alpha": self.disk_alpha}

    def as_dict(self) -> dict:
        gm, pm = self.gain_margin, self.phase_margin
        lo, hi = self.disk_gain_range_db
        return {"loop": self.loop,
                "gain_margin_db": None if gm is None else gm.margin,
                "gain_margin_omega_rad_s": None if gm is None else gm.omega_rad_s,
                "phase_margin_deg": None if pm is None else pm.margin,
                "phase_margin_omega_rad_s": None if pm is None else pm.omega_rad_s,
                "delay_margin_s": self.delay_margin_s,
                "modulus_margin": self.modulus_margin, "modulus_margin_db": self.modulus_margin_db,
                "modulus_omega_rad_s": self.modulus_omega_rad_s,
                "disk_margin": {"definition": "balanced (skew 0), Seiler-Packard-Gahinet 2020", "alpha": self.disk_alpha,
                                "gain_db": [lo, None if not np.isfinite(hi) else hi],
                                "phase_deg": self.disk_phase_deg, "omega_rad_s": self.disk_omega_rad_s},
                "phase_crossings": [asdict(c) for c in self.phase_crossings],
                "gain_crossings": [asdict(c) for c in self.gain_crossings],
                "mode_gains": [{**asdict(g), "margin_db": g.margin_db} for g in self.mode_gains]}


@dataclass(frozen=True)
class Margins:
    """The margins of every loop of a source over its band (rad/s), and the multiloop disk margin's
    lower bound (equal to the single loop's for one loop)."""

    source: str
    band_rad_s: tuple[float, float]
    loops: tuple[LoopMargins, ...]
    multiloop_disk_alpha: float

    def loop(self, name: str) -> LoopMargins:
        return next(m for m in self.loops if m.loop == name)

    def as_dict(self) -> dict:
        return {"source": self.source, "band_rad_s": list(self.band_rad_s),
                "multiloop_disk_alpha": self.multiloop_disk_alpha, "loops": [m.as_dict() for m in self.loops]}


def loop_at_a_time(gain: np.ndarray) -> np.ndarray:
    """(k, m, m) loop gain -> (k, m): loop i broken with the others closed, l_i = 1/S_ii - 1."""
    m = gain.shape[-1]
    if m == 1:
        return gain[:, :, 0]
    s = np.linalg.inv(np.eye(m)[None] + gain)
    return 1.0 / np.diagonal(s, axis1=1, axis2=2) - 1.0


ZOOM_POINTS, ZOOM_ROUNDS = 65, 3  # a bracket is searched on 65 points, 3 times: 64^3 = 2.6e5 times narrower


def _solve(f, w0: float, w1: float) -> float:
    """The root of f (vectorized over omega) between w0 and w1 (a sign change): the bracket zoomed on a
    log-spaced grid ZOOM_ROUNDS times, then linear interpolation in log omega."""
    f0 = f(np.array([w0]))[0]
    for _ in range(ZOOM_ROUNDS):
        xs = np.geomspace(w0, w1, ZOOM_POINTS)
        v = f(xs)
        v[0] = f0
        j = int(np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0])
        w0, w1, f0, f1 = xs[j], xs[j + 1], v[j], v[j + 1]
    if f1 == f0:
        return float(w0)
    return float(np.exp(np.log(w0) + (np.log(w1) - np.log(w0)) * f0 / (f0 - f1)))


def _maximize(f, w: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """The largest f (vectorized) over the grid w (whose values are given), zoomed in between the
    neighbours of the best point ZOOM_ROUNDS times: (omega, max)."""
    k = int(np.argmax(values))
    best_w, best = float(w[k]), float(values[k])
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, len(w) - 1)]
    for _ in range(ZOOM_ROUNDS):
        if hi <= lo:
            break
        xs = np.geomspace(lo, hi, ZOOM_POINTS)
        v = f(xs)
        j = int(np.argmax(v))
        if v[j] > best:
            best_w, best = float(xs[j]), float(v[j])
        lo, hi = xs[max(j - 1, 0)], xs[min(j + 1, len(xs) - 1)]
    return best_w, best


def _crossings(resp: LoopResponse, i: int) -> tuple[tuple[Crossing, ...], tuple[Crossing, ...]]:
    w = resp.omega_rad_s
    l_grid = loop_at_a_time(resp.gain)[:, i]
    phase_grid = np.unwrap(np.angle(l_grid))
    amp_grid = np.log(np.abs(l_grid))

    def l_at(x):  # vectorized over omega
        return loop_at_a_time(resp.at(np.asarray(x, float)))[:, i]

    def phase_near(x, ref):  # the unwrapped phase at x, on the branch nearest ref
        p = np.angle(l_at(x))
        return p + 2 * np.pi * np.round((ref - p) / (2 * np.pi))

    def ref_at(x, k):  # the grid's unwrapped phase, interpolated in log omega inside [w_k, w_k+1]
        return np.interp(np.log(x), np.log(w[k:k + 2]), phase_grid[k:k + 2])

    def crossing(x, k, margin):
        lv = l_at([x])[0]
        ph = float(phase_near(np.array([x]), ref_at(x, k))[0])
        return Crossing(x, margin(lv, ph), float(20 * np.log10(abs(lv))), float(np.degrees(ph)))

    gains = []
    for k in np.flatnonzero(np.sign(amp_grid[:-1]) != np.sign(amp_grid[1:])):
        x = _solve(lambda v: np.log(np.abs(l_at(v))), w[k], w[k + 1])
        gains.append(crossing(x, k, lambda lv, ph: float((np.degrees(ph) + 360.0) % 360.0 - 180.0)))
    phases = []
    branch = np.floor((phase_grid + np.pi) / (2 * np.pi))  # which -180 + 360 b band each point is in
    for k in np.flatnonzero(branch[:-1] != branch[1:]):
        lo, hi = sorted((int(branch[k]), int(branch[k + 1])))
        for b in range(lo + 1, hi + 1):  # every level -180 + 360 b passed between the two points
            level = -np.pi + 2 * np.pi * b
            x = _solve(lambda v, k=k, level=level: phase_near(v, ref_at(v, k)) - level, w[k], w[k + 1])
            phases.append(crossing(x, k, lambda lv, ph: float(-20 * np.log10(abs(lv)))))
    return tuple(phases), tuple(gains)


def margins(resp: LoopResponse, modes: tuple = ()) -> Margins:
    """The margins of `resp` over its band; `modes`: (omega rad/s, zeta) pairs at which to report the
    loop gain (modes outside the band are left out)."""
    w = resp.omega_rad_s
    if resp.evaluate is None:  # data: between its points on the interpolant
        fine = np.exp(np.interp(np.linspace(0, len(w) - 1, (len(w) - 1) * OVERSAMPLE + 1), np.arange(len(w)),
                                np.log(w)))
        g_fine = resp.at(fine)
    else:  # a model is tabulated finely already (loopgain.MODEL_POINTS)
        fine, g_fine = w, resp.gain
    m = resp.n_loops
    s_fine = np.linalg.inv(np.eye(m)[None] + g_fine)
    loops = []
    for i, name in enumerate(resp.loops):
        phases, gains = _crossings(resp, i)

        def s_ii(x, i=i):
            return np.abs(np.linalg.inv(np.eye(m)[None] + resp.at(x))[:, i, i])

        def sd_ii(x, i=i):
            return np.abs(np.linalg.inv(np.eye(m)[None] + resp.at(x))[:, i, i] - 0.5)

        w_s, s_max = _maximize(s_ii, fine, np.abs(s_fine[:, i, i]))
        w_d, d_max = _maximize(sd_ii, fine, np.abs(s_fine[:, i, i] - 0.5))
        lo, hi = resp.band_rad_s
        mode_gains = []
        for omega, zeta in modes:
            if lo <= omega <= hi:
                lv = loop_at_a_time(resp.at(np.array([omega])))[0, i]
                ref = np.interp(np.log(omega), np.log(w), np.unwrap(np.angle(loop_at_a_time(resp.gain)[:, i])))
                ph = np.angle(lv) + 2 * np.pi * np.round((ref - np.angle(lv)) / (2 * np.pi))
                mode_gains.append(ModeGain(float(omega), float(zeta), float(20 * np.log10(abs(lv))),
                                           float(np.degrees(ph))))
        loops.append(LoopMargins(name, phases, gains, 1.0 / s_max, w_s, 1.0 / d_max, w_d, tuple(mode_gains)))
    sv = np.linalg.svd(s_fine - 0.5 * np.eye(m)[None], compute_uv=False)[:, 0]
    multi = 1.0 / float(np.max(sv)) if m > 1 else loops[0].disk_alpha
    return Margins(resp.source, resp.band_rad_s, tuple(loops), multi)


def worst(all_margins: list[Margins], loop: str) -> dict:
    """The worst case over several margins records of one loop: per figure the lowest value and the
    index of the record it came from (None where no record has that figure)."""
    figures = {
        "gain_margin_db": lambda m: None if m.gain_margin is None else abs(m.gain_margin.margin),
        "phase_margin_deg": lambda m: None if m.phase_margin is None else m.phase_margin.margin,
        "delay_margin_s": lambda m: m.delay_margin_s,
        "modulus_margin": lambda m: m.modulus_margin,
        "disk_alpha": lambda m: m.disk_alpha,
        "mode_margin_db": lambda m: min((g.margin_db for g in m.mode_gains), default=None),
    }
    out = {}
    for name, get in figures.items():
        vals = [(get(r.loop(loop)), k) for k, r in enumerate(all_margins)]
        vals = [(v, k) for v, k in vals if v is not None]
        out[name] = min(vals) if vals else None
    return out
