"""The free parameters of a fit: registered names, their start values and their bounds.

`--free NAME[=LO:HI],...` names values of the parameter registry (sim.params), configuration and model
values alike.  Each is bounded by its plausible range, widened to take in the value the model and
configuration give it (a calibrated model value may sit outside the range it is plausibly in); explicit
bounds must lie inside that.  A name without a plausible range needs explicit bounds inside its sense
range.  Integer parameters (orders, switches) cannot be fitted.
"""

from __future__ import annotations

from dataclasses import dataclass

from engine_gimbal.sim import params
from engine_gimbal.sim.errors import InputError


@dataclass(frozen=True)
class FreeParameter:
    """One fitted value: registered name, SI unit, start value (the model's), bounds (inclusive), and the
    scale the estimator steps in (its typical size, SI)."""

    name: str
    unit: str
    start: float
    lower: float
    upper: float
    bounds_from: str  # "plausible range" or "--free"

    @property
    def scale(self) -> float:
        """The typical size of the value: |start|, at least a tenth of the bounds' span (SI)."""
        return max(abs(self.start), 0.1 * (self.upper - self.lower))

    def clipped(self, value: float) -> float:
        return min(max(value, self.lower), self.upper)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def parse_free(text: str, values: dict) -> tuple[FreeParameter, ...]:
    """The free parameters of `--free NAME[=LO:HI],...`; `values` are the resolved parameter values of the
    model and configuration the fit starts from (plant.setup.ParameterSet.values).  InputError (ConfigError
    for an unknown name) on anything else."""
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        raise InputError(f"--free: expected a comma-separated list of registered names (each optionally "
                         f"NAME=LO:HI), got {text!r}")
    out, seen = [], set()
    for item in items:
        name, sep, rest = item.partition("=")
        name = name.strip()
        p = params.parameter(name)  # ConfigError naming close matches
        if name in seen:
            raise InputError(f"--free: expected each name once, got {name} twice")
        seen.add(name)
        if p.integer:
            raise InputError(f"--free {name}: expected a continuous value, got an integer parameter (a count or a "
                             f"switch cannot be fitted)")
        if name not in values:
            raise InputError(f"--free {name}: expected a value this model and configuration have, got a name they "
                             f"do not set (`--show-config` lists them)")
        start = float(values[name])
        unit = "" if p.unit == "-" else f" {p.unit}"
        if p.plausible is not None:
            allowed = (min(p.plausible[0], start), max(p.plausible[1], start))
            what = "plausible range" + (" (widened to the model's value)" if allowed != tuple(p.plausible) else "")
        elif sep:
            allowed, what = tuple(p.sense), "sense range (it has no plausible range)"
        else:
            raise InputError(f"--free {name}: expected bounds NAME=LO:HI, as it has no plausible range (its sense "
                             f"range is {_fmt(p.sense[0])} .. {_fmt(p.sense[1])}{unit})")
        if sep:
            lo, hi = params.parse_range(rest.strip(), f"--free {name}")
            if lo < allowed[0] or hi > allowed[1]:
                raise InputError(f"--free {name}: expected bounds inside its {what} {_fmt(allowed[0])} .. "
                                 f"{_fmt(allowed[1])}{unit}, got {_fmt(lo)} .. {_fmt(hi)}{unit}")
            origin = "--free"
        else:
            lo, hi = allowed
            origin = "plausible range"
        if not lo < hi:
            raise InputError(f"--free {name}: its plausible range {_fmt(lo)} .. {_fmt(hi)}{unit} leaves nothing to "
                             f"fit; expected bounds LO < HI")
        if not lo <= start <= hi:
            raise InputError(f"--free {name}: expected bounds that hold the start value {_fmt(start)}{unit} (the "
                             f"model's), got {_fmt(lo)} .. {_fmt(hi)}{unit}")
        out.append(FreeParameter(name, p.unit, start, lo, hi, origin))
    return tuple(out)
