"""The tolerance file: how each varied parameter of a robustness study is spread, and why.

Format (TOML; values in the registry's SI units, `gimbal parameters` lists the names):

    [tolerances]
    name = "..."                        # required
    description = "..."                 # optional

    [[parameter]]                       # one per varied parameter, any registered name
    name = "hydraulics.bulk_modulus_pa"
    distribution = "lognormal"          # uniform | normal | lognormal | corners
    sigma_log = 0.25                    # lognormal: the standard deviation of ln(x); median = nominal
    corners = [6.0e8, 1.4e9]            # optional: the values --design corners takes (default below)
    reason = "entrained air ..."        # required: where the spread comes from

    uniform:   low, high (SI), or relative = r (nominal x (1 -+ r))
    normal:    sd (SI) or relative_sd = r (nominal x r); mean (default the nominal)
    lognormal: sigma_log; median (default the nominal)
    corners:   values = [...] (QMC designs pick one of them with equal probability)
    min, max:  optional truncation, inside the plausible range

Every distribution is truncated to the parameter's plausible range (`sim.params`) intersected with
[min, max]; a parameter without a registered plausible range (the model's structure) needs min and max.
A sample value is drawn by the truncated inverse CDF, x = F^-1(F(a) + u (F(b) - F(a))) for u in (0, 1),
so a low-discrepancy u stays low-discrepancy in x.  The nominal is the value the run resolves without
the study (defaults < model file < --config < --set).  Integer parameters (switches, orders) take
corners only.  For --design corners a parameter takes its `corners`, by default the truncated support's
ends (uniform) or the 2.3 % and 97.7 % quantiles (normal, lognormal: the mean or median -+ 2 sigma),
or its values (corners).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.special import ndtr, ndtri

from engine_gimbal.sim import params
from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.errors import ConfigError, InputError

DISTRIBUTIONS = ("uniform", "normal", "lognormal", "corners")
KEYS = {"uniform": ("low", "high", "relative"), "normal": ("mean", "sd", "relative_sd"),
        "lognormal": ("median", "sigma_log"), "corners": ("values",)}
COMMON = ("name", "distribution", "reason", "corners", "min", "max")
CORNER_SIGMA = 2.0  # a normal or lognormal parameter's default corners: its -+ 2 sigma quantiles
MIN_MASS = 1e-6  # a truncation that keeps less of the distribution than this is a mistake


@dataclass(frozen=True)
class Tolerance:
    """One varied parameter: its registered name and unit, the distribution (kind and its parameters in
    SI), the truncation [low, high] it is drawn within, its corners, the nominal and the reason."""

    name: str
    unit: str
    kind: str
    nominal: float
    low: float  # truncation (the plausible range with the file's min / max)
    high: float
    loc: float = 0.0  # uniform: its own low; normal: the mean; lognormal: ln(median)
    scale: float = 0.0  # uniform: its own high; normal: sd; lognormal: sigma_log
    values: tuple[float, ...] = ()  # corners distribution: the values
    corners: tuple[float, ...] = ()
    reason: str = ""
    integer: bool = False

    def _cdf(self, x):
        x = np.asarray(x, float)
        if self.kind == "uniform":
            return np.clip((x - self.loc) / (self.scale - self.loc), 0.0, 1.0)
        if self.kind == "normal":
            return ndtr((x - self.loc) / self.scale)
        return ndtr((np.log(np.maximum(x, 1e-300)) - self.loc) / self.scale)

    def _ppf(self, p):
        p = np.asarray(p, float)
        if self.kind == "uniform":
            return self.loc + p * (self.scale - self.loc)
        if self.kind == "normal":
            return self.loc + self.scale * ndtri(p)
        return np.exp(self.loc + self.scale * ndtri(p))

    def value(self, u):
        """The value (SI) at u in [0, 1) (array): the truncated inverse CDF, or one of the values."""
        u = np.asarray(u, float)
        if self.kind == "corners":
            k = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
            return np.asarray(self.values)[k]
        lo, hi = self._cdf(self.low), self._cdf(self.high)
        return np.clip(self._ppf(lo + u * (hi - lo)), self.low, self.high)

    def default_corners(self) -> tuple[float, ...]:
        if self.kind == "corners":
            return self.values
        if self.kind == "uniform":
            return float(max(self.loc, self.low)), float(min(self.scale, self.high))
        q = ndtr(np.array([-CORNER_SIGMA, CORNER_SIGMA]))
        lo, hi = self._cdf(self.low), self._cdf(self.high)
        inside = np.clip(q, lo, hi)  # the quantiles of the untruncated law, kept inside the truncation
        return tuple(float(v) for v in np.clip(self._ppf(inside), self.low, self.high))

    def setting(self, value: float, origin: str) -> Setting:
        v = int(round(value)) if self.integer else float(value)
        return Setting(self.name, params.checked(self.name, v, origin), origin)

    def as_dict(self) -> dict:
        return {"name": self.name, "unit": self.unit, "distribution": self.kind, "nominal": self.nominal,
                "truncation": [self.low, self.high], "loc": self.loc, "scale": self.scale,
                "values": list(self.values), "corners": list(self.corners), "reason": self.reason}


@dataclass(frozen=True)
class Tolerances:
    name: str
    description: str
    parameters: tuple[Tolerance, ...]
    origin: str  # "tolerances <path>"

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.parameters)

    def as_dict(self) -> dict:
        return {"name": self.name, "description": self.description, "origin": self.origin,
                "parameters": [t.as_dict() for t in self.parameters]}


def _number(value, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise InputError(f"{where}: expected a number > 0, got {value!r}")
    return float(value)


def _numbers(value, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not value:
        raise InputError(f"{where}: expected a non-empty list of numbers, got {value!r}")
    return tuple(_number(v, f"{where}[{k}]") for k, v in enumerate(value))


def read_tolerances(path: str | Path) -> dict:
    """The tolerance file's tables, checked for form only (see `resolve_tolerances` for the values)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"tolerance file not found: {path}")
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"tolerances {path}: expected TOML, got {exc}") from None
    unknown = sorted(set(doc) - {"tolerances", "parameter"})
    if unknown:
        raise InputError(f"tolerances {path}: unknown table {unknown[0]!r}; expected [tolerances], [[parameter]]")
    head = doc.get("tolerances")
    if not isinstance(head, dict) or not isinstance(head.get("name"), str) or not head["name"].strip():
        raise InputError(f"tolerances {path}: expected a [tolerances] table with a name, got {head!r}")
    bad = sorted(set(head) - {"name", "description"})
    if bad:
        raise InputError(f"tolerances {path} [tolerances]: unknown key {bad[0]!r}; expected name, description")
    tables = doc.get("parameter")
    if not isinstance(tables, list) or not tables:
        raise InputError(f"tolerances {path}: expected one or more [[parameter]] tables, got none")
    return doc


def resolve_tolerances(path: str | Path, nominal: dict) -> Tolerances:
    """The tolerance file resolved against a run's nominal values (`nominal`: name -> SI value, every
    value the run has: ParameterSet.values)."""
    path = Path(path)
    doc = read_tolerances(path)
    origin = f"tolerances {path}"
    out, seen = [], set()
    for k, t in enumerate(doc["parameter"], start=1):
        where = f"{origin} [[parameter]] {k}"
        tol = _parameter(t, where, nominal)
        if tol.name in seen:
            raise InputError(f"{where}: expected each parameter once, got {tol.name} again")
        seen.add(tol.name)
        out.append(tol)
    head = doc["tolerances"]
    return Tolerances(head["name"], head.get("description", ""), tuple(out), origin)


def _parameter(t: dict, where: str, nominal: dict) -> Tolerance:
    if not isinstance(t, dict):
        raise InputError(f"{where}: expected a table, got {t!r}")
    name = t.get("name")
    if not isinstance(name, str):
        raise InputError(f"{where}: expected name, a registered parameter, got {name!r}")
    try:
        p = params.parameter(name)
    except ConfigError as exc:
        raise InputError(f"{where}: {exc}") from None
    if name not in nominal:
        raise InputError(f"{where}: expected a parameter this run has, got {name!r} (`gimbal sweep --show-config` "
                         f"lists them)")
    kind = t.get("distribution")
    if kind not in DISTRIBUTIONS:
        raise InputError(f"{where} ({name}): expected distribution one of {', '.join(DISTRIBUTIONS)}, got {kind!r}")
    bad = sorted(set(t) - set(COMMON) - set(KEYS[kind]))
    if bad:
        raise InputError(f"{where} ({name}): unknown key {bad[0]!r} for a {kind} distribution; expected "
                         f"{', '.join(COMMON + KEYS[kind])}")
    reason = t.get("reason")
    if not isinstance(reason, str) or not reason.strip():
        raise InputError(f"{where} ({name}): expected a reason (where the spread comes from), got none")
    if p.integer and kind != "corners":
        raise InputError(f"{where} ({name}): an integer parameter takes distribution = \"corners\", got {kind!r}")
    x0 = float(nominal[name])
    low, high = _truncation(t, p, where)
    loc, scale, values = _law(t, kind, x0, where, name)
    corners = _numbers(t["corners"], f"{where} corners") if "corners" in t else ()
    _inside(values + corners, low, high, p, where)
    tol = Tolerance(name, p.unit, kind, x0, low, high, loc, scale, values, corners, reason.strip(), p.integer)
    if kind in ("normal", "lognormal", "uniform"):
        mass = float(tol._cdf(high) - tol._cdf(low))
        if not mass > MIN_MASS:
            raise InputError(f"{where} ({name}): the truncation {low:.6g} .. {high:.6g} {p.unit} keeps none of the "
                             f"distribution (mass {mass:.3g}); expected its spread to overlap the plausible range")
    return tol if corners else Tolerance(**{**tol.__dict__, "corners": tol.default_corners()})


def _inside(values, low: float, high: float, p: params.Parameter, where: str) -> None:
    for v in values:
        if not low <= v <= high:
            raise InputError(f"{where} ({p.name}): expected values within the truncation {low:.6g} .. {high:.6g} "
                             f"{p.unit}, got {v:.6g}")
        if p.integer and not float(v).is_integer():
            raise InputError(f"{where} ({p.name}): expected integer values, got {v!r}")


def _truncation(t: dict, p: params.Parameter, where: str) -> tuple[float, float]:
    low, high = p.plausible if p.plausible is not None else (None, None)
    for key in ("min", "max"):
        if key in t:
            v = float(params.checked(p.name, _number(t[key], f"{where} {key}"), where))
            if p.plausible is not None and not p.plausible[0] <= v <= p.plausible[1]:
                raise InputError(f"{where} ({p.name}): expected {key} inside the plausible range "
                                 f"{p.plausible[0]:.6g} .. {p.plausible[1]:.6g} {p.unit}, got {v:.6g}")
            low, high = (v, high) if key == "min" else (low, v)
    if low is None or high is None:
        raise InputError(f"{where} ({p.name}): the registry gives no plausible range for it; expected min and max "
                         f"(SI, {p.unit}) in the tolerance file")
    if not low < high:
        raise InputError(f"{where} ({p.name}): expected min < max, got {low:.6g} and {high:.6g}")
    return float(low), float(high)


def _law(t: dict, kind: str, x0: float, where: str, name: str) -> tuple[float, float, tuple[float, ...]]:
    """(loc, scale, values) of a distribution (see Tolerance)."""
    at = f"{where} ({name})"
    if kind == "corners":
        if "values" not in t:
            raise InputError(f"{at}: expected values = [...] for a corners distribution, got none")
        return 0.0, 0.0, _numbers(t["values"], f"{at} values")
    if kind == "uniform":
        if "relative" in t:
            if "low" in t or "high" in t:
                raise InputError(f"{at}: expected either relative or low and high, got both")
            r = _number(t["relative"], f"{at} relative", positive=True)
            lo, hi = sorted((x0 * (1 - r), x0 * (1 + r)))
        elif "low" in t and "high" in t:
            lo, hi = _number(t["low"], f"{at} low"), _number(t["high"], f"{at} high")
        else:
            raise InputError(f"{at}: expected low and high, or relative, for a uniform distribution")
        if not lo < hi:
            raise InputError(f"{at}: expected low < high, got {lo:.6g} and {hi:.6g}")
        return lo, hi, ()
    if kind == "normal":
        mean = _number(t.get("mean", x0), f"{at} mean")
        if ("sd" in t) == ("relative_sd" in t):
            raise InputError(f"{at}: expected one of sd or relative_sd for a normal distribution")
        sd = (_number(t["sd"], f"{at} sd", positive=True) if "sd" in t
              else abs(mean) * _number(t["relative_sd"], f"{at} relative_sd", positive=True))
        if not sd > 0:
            raise InputError(f"{at}: expected a spread > 0, got sd {sd!r} (relative_sd of a zero mean?)")
        return mean, sd, ()
    median = _number(t.get("median", x0), f"{at} median", positive=True)
    if "sigma_log" not in t:
        raise InputError(f"{at}: expected sigma_log for a lognormal distribution, got none")
    return math.log(median), _number(t["sigma_log"], f"{at} sigma_log", positive=True), ()
