"""Frequency-response specifications: amplitude and phase bounds per frequency for a named channel,
optionally minimum stability margins, and the check of a response against them.

File format (TOML; frequencies rad/s, amplitudes dB, phases deg, delays s):

    [spec]
    name = "..."                      # required
    description = "..."               # optional: what it is, where its bounds come from
    channel = "x_l1"                  # required: the response the bounds apply to (a sweep channel)
    source = "simulated"              # optional (default simulated): which of a sweep's sources
    amplitude_tol_db = 3.0            # required with amplitude bounds: the scale an amplitude margin is
    phase_tol_deg = 10.0              #   measured in for the score; likewise phase (see below)

    [[point]]                         # one or more, at strictly increasing omega_rad_s
    omega_rad_s = 6.28
    amplitude_min_db = -1.0           # each bound optional; a point needs at least one
    amplitude_max_db = 1.0
    phase_min_deg = -15.0             # the most lag allowed
    phase_max_deg = 15.0
    rule = "..."                      # optional: why this bound

    [margins]                         # optional minima, read off the loop gain (open_loop_direct) of
    gain_margin_db = 6.0              #   the same source; any of gain_margin_db, phase_margin_deg,
    phase_margin_deg = 45.0           #   delay_margin_s, modulus_margin, disk_alpha

A bound holds from its point to the next point that has the same bound, interpolated linearly in log
omega between them (a bound given at one point only holds there).  The check looks at every spec
point (the response interpolated there, in log omega, never extrapolated: a point outside the
response's band fails) and at every frequency of the response between two points that carry a bound
(the envelope interpolated there).  At each, the margin to the envelope is the distance to the
nearer bound (dB, deg; negative outside), and the score is the smallest of margin / tolerance over
the points and both quantities: > 0 passes, and it is what a tuner maximizes.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import SOURCES, FrequencyResponse

BOUNDS = ("amplitude_min_db", "amplitude_max_db", "phase_min_deg", "phase_max_deg")
POINT_KEYS = ("omega_rad_s", *BOUNDS, "rule")
SPEC_KEYS = ("name", "description", "channel", "source", "amplitude_tol_db", "phase_tol_deg")
MARGIN_KEYS = ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "modulus_margin", "disk_alpha")


@dataclass(frozen=True)
class SpecPoint:
    omega_rad_s: float
    bounds: dict  # name in BOUNDS -> value (dB or deg); the ones given
    rule: str = ""


@dataclass(frozen=True)
class Specification:
    name: str
    channel: str
    source: str
    points: tuple[SpecPoint, ...]
    amplitude_tol_db: float | None
    phase_tol_deg: float | None
    margins: dict  # name in MARGIN_KEYS -> minimum
    description: str = ""
    origin: str = "specification"

    def bound_at(self, name: str, omega) -> np.ndarray:
        """The bound `name` at omega (rad/s): interpolated in log omega between the points that carry it,
        NaN where none applies (outside their span, or between points of which only one carries it)."""
        w = np.atleast_1d(np.asarray(omega, float))
        at = [(p.omega_rad_s, p.bounds[name]) for p in self.points if name in p.bounds]
        out = np.full(w.shape, np.nan)
        if not at:
            return out
        xs, ys = np.log([a for a, _ in at]), np.array([b for _, b in at])
        u = np.log(w)
        if len(at) == 1:
            out[np.isclose(w, at[0][0], rtol=1e-12, atol=0.0)] = ys[0]
            return out
        inside = (u >= xs[0] - 1e-12) & (u <= xs[-1] + 1e-12)
        out[inside] = np.interp(u[inside], xs, ys)
        return out

    @property
    def span_rad_s(self) -> tuple[float, float]:
        return self.points[0].omega_rad_s, self.points[-1].omega_rad_s


def _number(value, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise InputError(f"{where}: expected a number > 0, got {value!r}")
    return float(value)


def _toml(path: Path, what: str) -> dict:
    if not path.is_file():
        raise InputError(f"{what} file not found: {path}")
    try:
        return tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{what} {path}: expected TOML, got {exc}") from None


def _head(doc: dict, path: Path) -> dict:
    unknown = sorted(set(doc) - {"spec", "point", "margins"})
    if unknown:
        raise InputError(f"specification {path}: unknown table {unknown[0]!r}; expected [spec], [[point]], [margins]")
    head = doc.get("spec")
    if not isinstance(head, dict):
        raise InputError(f"specification {path}: expected a [spec] table, got none")
    bad = sorted(set(head) - set(SPEC_KEYS))
    if bad:
        raise InputError(f"specification {path} [spec]: unknown key {bad[0]!r}; expected {', '.join(SPEC_KEYS)}")
    for key in ("name", "channel"):
        if not isinstance(head.get(key), str) or not head[key].strip():
            raise InputError(f"specification {path} [spec]: expected {key} a non-empty string, got {head.get(key)!r}")
    if head.get("source", "simulated") not in SOURCES:
        raise InputError(f"specification {path} [spec]: expected source one of {', '.join(SOURCES)}, got "
                         f"{head.get('source')!r}")
    return head


def _point(t: dict, where: str, previous: SpecPoint | None) -> SpecPoint:
    bad = sorted(set(t) - set(POINT_KEYS))
    if bad:
        raise InputError(f"{where}: unknown key {bad[0]!r}; expected {', '.join(POINT_KEYS)}")
    if "omega_rad_s" not in t:
        raise InputError(f"{where}: expected omega_rad_s, got none")
    w = _number(t["omega_rad_s"], f"{where} omega_rad_s", positive=True)
    if previous is not None and w <= previous.omega_rad_s:
        raise InputError(f"{where}: expected omega_rad_s increasing strictly, got {w:g} after {previous.omega_rad_s:g}")
    bounds = {b: _number(t[b], f"{where} {b}") for b in BOUNDS if b in t}
    if not bounds:
        raise InputError(f"{where}: expected at least one of {', '.join(BOUNDS)}, got none")
    for lo, hi in (("amplitude_min_db", "amplitude_max_db"), ("phase_min_deg", "phase_max_deg")):
        if lo in bounds and hi in bounds and bounds[lo] >= bounds[hi]:
            raise InputError(f"{where}: expected {lo} < {hi}, got {bounds[lo]:g} and {bounds[hi]:g}")
    rule = t.get("rule", "")
    if not isinstance(rule, str):
        raise InputError(f"{where} rule: expected a string, got {rule!r}")
    return SpecPoint(w, bounds, rule)


def _points(doc: dict, path: Path) -> tuple[SpecPoint, ...]:
    tables = doc.get("point")
    if not isinstance(tables, list) or not tables:
        raise InputError(f"specification {path}: expected one or more [[point]] tables, got none")
    points: list[SpecPoint] = []
    for k, t in enumerate(tables, start=1):
        points.append(_point(t, f"specification {path} [[point]] {k}", points[-1] if points else None))
    return tuple(points)


def _tolerances(head: dict, points, path: Path) -> dict:
    tols = {}
    for key, kind in (("amplitude_tol_db", "amplitude"), ("phase_tol_deg", "phase")):
        if key in head:
            tols[key] = _number(head[key], f"specification {path} [spec] {key}", positive=True)
        elif any(b.startswith(kind) for p in points for b in p.bounds):
            raise InputError(f"specification {path} [spec]: expected {key} (the scale of a {kind} margin in the "
                             f"score), got none")
    return tols


def _minima(doc: dict, path: Path) -> dict:
    minima = doc.get("margins", {})
    if not isinstance(minima, dict):
        raise InputError(f"specification {path}: expected [margins] a table, got {type(minima).__name__}")
    bad = sorted(set(minima) - set(MARGIN_KEYS))
    if bad:
        raise InputError(f"specification {path} [margins]: unknown key {bad[0]!r}; expected {', '.join(MARGIN_KEYS)}")
    return {k: _number(v, f"specification {path} [margins] {k}") for k, v in minima.items()}


def _check_crossing(spec: Specification, path: Path) -> None:
    """InputError where an interpolated lower bound meets or passes the upper one.  Both are piecewise
    linear in log omega with corners at the spec's points, so checking at every point is exhaustive."""
    w = np.array([p.omega_rad_s for p in spec.points])
    for lo, hi, unit in (("amplitude_min_db", "amplitude_max_db", "dB"), ("phase_min_deg", "phase_max_deg", "deg")):
        low, high = spec.bound_at(lo, w), spec.bound_at(hi, w)
        bad = np.flatnonzero(np.isfinite(low) & np.isfinite(high) & (low >= high))
        if bad.size:
            k = int(bad[0])
            raise InputError(f"specification {path}: expected {lo} below {hi} wherever both apply, got "
                             f"{low[k]:g} >= {high[k]:g} {unit} at {w[k]:g} rad/s (interpolated between points)")


def read_spec(path: str | Path) -> Specification:
    """A specification file (see the module docstring); InputError with the file and key on anything else."""
    path = Path(path)
    doc = _toml(path, "specification")
    head = _head(doc, path)
    points = _points(doc, path)
    tols = _tolerances(head, points, path)
    description = head.get("description", "")
    spec = Specification(head["name"], head["channel"], head.get("source", "simulated"), points,
                         tols.get("amplitude_tol_db"), tols.get("phase_tol_deg"), _minima(doc, path),
                         description if isinstance(description, str) else "", str(path))
    _check_crossing(spec, path)
    return spec


@dataclass(frozen=True)
class PointCheck:
    """One checked frequency: where it came from ('spec' or 'response'), the response there and its
    margins to the envelope (None where no bound applies; None response: outside the measured band)."""

    omega_rad_s: float
    origin: str
    amplitude_db: float | None
    phase_deg: float | None
    bounds: dict  # name in BOUNDS -> value at this frequency (only those that apply)
    amplitude_margin_db: float | None
    phase_margin_deg: float | None

    @property
    def measured(self) -> bool:
        return self.amplitude_db is not None

    @property
    def passed(self) -> bool:
        if not self.measured:
            return False
        return all(m is None or m >= 0.0 for m in (self.amplitude_margin_db, self.phase_margin_deg))


@dataclass(frozen=True)
class MarginCheck:
    name: str
    minimum: float
    value: float | None  # None: no crossing in the measured band

    @property
    def passed(self) -> bool:
        """At least the minimum; with no phase crossing in the band the gain margin passes (it is
        unbounded there), any other figure that could not be read fails."""
        if self.value is None:
            return self.name == "gain_margin_db"
        return self.value >= self.minimum


@dataclass(frozen=True)
class SpecCheck:
    spec: Specification
    points: tuple[PointCheck, ...]
    margins: tuple[MarginCheck, ...] = ()

    @property
    def passed(self) -> bool:
        return all(p.passed for p in self.points) and all(m.passed for m in self.margins)

    @property
    def worst_amplitude_margin_db(self) -> float | None:
        vals = [p.amplitude_margin_db for p in self.points if p.amplitude_margin_db is not None]
        return min(vals, default=None)

    @property
    def worst_phase_margin_deg(self) -> float | None:
        vals = [p.phase_margin_deg for p in self.points if p.phase_margin_deg is not None]
        return min(vals, default=None)

    @property
    def score(self) -> float:
        """min over points and both quantities of margin / tolerance; -inf if a point was not measured."""
        if any(not p.measured for p in self.points):
            return -math.inf
        vals = [p.amplitude_margin_db / self.spec.amplitude_tol_db for p in self.points
                if p.amplitude_margin_db is not None]
        vals += [p.phase_margin_deg / self.spec.phase_tol_deg for p in self.points if p.phase_margin_deg is not None]
        return min(vals)


def _margin(value: float, lo: float | None, hi: float | None) -> float | None:
    out = [m for m in ((value - lo) if lo is not None else None, (hi - value) if hi is not None else None)
           if m is not None]
    return min(out) if out else None


def _interp(r: FrequencyResponse, values: np.ndarray, w: float) -> float | None:
    lo, hi = r.omega_rad_s[0], r.omega_rad_s[-1]
    if not (lo * (1 - 1e-12) <= w <= hi * (1 + 1e-12)):
        return None
    return float(np.interp(np.log(w), np.log(r.omega_rad_s), values))


def check_response(spec: Specification, r: FrequencyResponse) -> SpecCheck:
    """Check a response (it must have phase if the spec bounds phase) against the envelope: at the
    spec's points and at the response's frequencies between points that carry a bound."""
    if r.phase_deg is None and any(b.startswith("phase") for p in spec.points for b in p.bounds):
        raise InputError(f"{r.label()} has no phase; {spec.origin} bounds phase")
    lo, hi = spec.span_rad_s
    grid = [(p.omega_rad_s, "spec") for p in spec.points]
    grid += [(float(w), "response") for w in r.omega_rad_s if lo < w < hi
             and not any(np.isclose(w, p.omega_rad_s, rtol=1e-9, atol=0.0) for p in spec.points)]
    out = []
    for w, origin in sorted(grid):
        bounds = {b: float(v) for b in BOUNDS for v in spec.bound_at(b, w) if np.isfinite(v)}
        if not bounds:
            continue
        if origin == "spec":
            a = _interp(r, r.amplitude_db, w)
            ph = None if r.phase_deg is None else _interp(r, r.phase_deg, w)
        else:
            k = int(np.argmin(np.abs(r.omega_rad_s - w)))
            a, ph = float(r.amplitude_db[k]), None if r.phase_deg is None else float(r.phase_deg[k])
        am = None if a is None else _margin(a, bounds.get("amplitude_min_db"), bounds.get("amplitude_max_db"))
        pm = None if ph is None else _margin(ph, bounds.get("phase_min_deg"), bounds.get("phase_max_deg"))
        out.append(PointCheck(w, origin, a, ph, bounds, am, pm))
    return SpecCheck(spec, tuple(out))


def check_margins(spec: Specification, figures: dict) -> tuple[MarginCheck, ...]:
    """The spec's minimum margins against `figures` (name in MARGIN_KEYS -> value or None)."""
    return tuple(MarginCheck(k, v, figures.get(k)) for k, v in spec.margins.items())
