"""The search space of a tuning run: which controller parameters are free, their bounds and start, and
the structure added to the start preset.

A free parameter is a registered dotted name of the preset (`control.presets.<preset>.pid.k_p`,
`...notch.0.omega_n_rad_s`; sim.params) or a group of them:

    notch        omega_n_rad_s, zeta_n, omega_d_rad_s, zeta_d of every notch section
    pid          k_p, f_k, k_i_per_s, k_d_s
    feedforward  k_f_s (velocity feedforward)
    dpf          k_dpf_m_per_pa, tau_s

Bounds default to the parameter's plausible range (the registry's, with its source) and may be narrowed
by `--bound NAME=LO:HI`, never widened: a bound outside the plausible range is refused.  A range that
spans more than a decade and stays positive is searched in log scale, otherwise linearly.  The search
sees each parameter as u in [0, 1].

Structure added by name starts neutral, so the start design is the start preset's: `--add-notch` a
section with equal zeros and poles (omega_n = omega_d, zeta_n = zeta_d: the identity), `--add-dpf` a
pressure feedback of zero gain.  Its parameters are then free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from engine_gimbal.sim import params
from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.errors import InputError

GROUPS = {
    "notch": ("omega_n_rad_s", "zeta_n", "omega_d_rad_s", "zeta_d"),
    "pid": ("k_p", "f_k", "k_i_per_s", "k_d_s"),
    "feedforward": ("k_f_s",),
    "dpf": ("k_dpf_m_per_pa", "tau_s"),
}
ADDED_NOTCH = {"zeta_n": 0.4, "zeta_d": 0.4}  # a neutral section (zeros = poles); its frequency is the option's
ADDED_NOTCH_RAD_S = 100.0  # --add-notch's default frequency: the middle of the 50-200 rad/s structural band
ADDED_DPF = {"k_dpf_m_per_pa": 0.0, "tau_s": 0.01}  # no feedback; a 100 rad/s corner, below the resonances
ORIGIN = "tune"  # the layer name of a candidate's values (config.Setting.origin)
LOG_DECADES = 1.0  # a positive range wider than this many decades is searched in log scale


@dataclass(frozen=True)
class Free:
    """One free parameter: registered name, SI unit, bounds, start (SI), whether searched in log scale,
    and where its bounds came from."""

    name: str
    unit: str
    lower: float
    upper: float
    start: float
    log: bool
    bounds_from: str

    def value(self, u: float) -> float:
        """The value (SI) at u in [0, 1]."""
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return float(math.exp(math.log(self.lower) + u * (math.log(self.upper) - math.log(self.lower))))
        return float(self.lower + u * (self.upper - self.lower))

    def unit_of(self, value: float) -> float:
        """u in [0, 1] of a value (clipped to the bounds)."""
        v = min(max(float(value), self.lower), self.upper)
        if self.log:
            return (math.log(v) - math.log(self.lower)) / (math.log(self.upper) - math.log(self.lower))
        return (v - self.lower) / (self.upper - self.lower)


@dataclass(frozen=True)
class Space:
    """The free parameters (in order) and the added structure's settings (applied first)."""

    preset: str
    free: tuple[Free, ...]
    added: tuple[Setting, ...] = ()

    @property
    def start_unit(self) -> np.ndarray:
        return np.array([f.unit_of(f.start) for f in self.free])

    def values(self, u) -> np.ndarray:
        return np.array([f.value(x) for f, x in zip(self.free, u)])

    def settings(self, u) -> tuple[Setting, ...]:
        """The settings of the candidate at u (the added structure, then every free value)."""
        return self.added + tuple(Setting(f.name, v, ORIGIN) for f, v in zip(self.free, self.values(u)))

    def settings_of(self, values) -> tuple[Setting, ...]:
        """The settings of the candidate with these values (SI)."""
        return self.added + tuple(Setting(f.name, float(v), ORIGIN) for f, v in zip(self.free, values))


def parse_bound(text: str) -> tuple[str, float, float]:
    """'NAME=LO:HI' -> (name, lo, hi); InputError on anything else."""
    name, sep, rest = text.partition("=")
    if not sep or not name.strip():
        raise InputError(f"--bound: expected NAME=LO:HI (SI numbers), got {text!r}")
    lo, hi = params.parse_range(rest.strip(), f"--bound {name.strip()}")
    return name.strip(), lo, hi


def _preset_table(control: dict, preset: str) -> dict:
    table = control.get("presets", {}).get(preset)
    if table is None:
        raise InputError(f"--preset: expected one of {', '.join(control.get('presets', {}))}, got {preset!r}")
    if "pid" not in table:
        raise InputError(f"--preset {preset}: expected a combined preset (with a [pid] table) to tune, got a "
                         f"plain proportional one")
    return table


def _expand(item: str, table: dict, prefix: str, notches: int) -> list[str]:
    """One --free item -> registered names: a group or a dotted name (with or without the preset prefix)."""
    if item in GROUPS:
        if item == "notch":
            if notches == 0:
                raise InputError("--free notch: the preset has no notch section; expected --add-notch with it")
            return [f"{prefix}.notch.{i}.{k}" for i in range(notches) for k in GROUPS["notch"]]
        if item == "feedforward":
            ff = table.get("feedforward")
            if ff is None or ff.get("kind") != "velocity":
                raise InputError(f"--free feedforward: expected a preset with a velocity feedforward, got "
                                 f"{'none' if ff is None else ff.get('kind')!r}")
        if item == "dpf" and "dpf" not in table:
            raise InputError("--free dpf: the preset has no dynamic pressure feedback; expected --add-dpf with it")
        return [f"{prefix}.{item}.{k}" for k in GROUPS[item]]
    full = item.startswith("control.") or params.find(item) is not None  # a whole registered name
    name = item if full else f"{prefix}.{item}"
    if not name.startswith(prefix + "."):
        raise InputError(f"--free {item}: expected a parameter of the tuned preset ({prefix}.*) or a group "
                         f"({', '.join(GROUPS)}), got another name")
    params.parameter(name)  # registered?
    return [name]


def _leaf(table: dict, path: list[str]):
    node = table
    for seg in path:
        node = node[int(seg)] if isinstance(node, list) else node[seg]
    return node


def _added(table: dict, preset: str, prefix: str, add_notch, add_dpf: bool) -> list[Setting]:
    """The settings of the added structure (neutral sections; see the module docstring)."""
    count = len(table.get("notch", []))
    added: list[Setting] = []
    for k, omega in enumerate(add_notch):
        omega = ADDED_NOTCH_RAD_S if omega is None else float(omega)
        for key, v in {"omega_n_rad_s": omega, "omega_d_rad_s": omega, **ADDED_NOTCH}.items():
            name = f"{prefix}.notch.{count + k}.{key}"
            added.append(Setting(name, params.checked(name, v, "--add-notch"), "--add-notch"))
    if add_dpf:
        if "dpf" in table:
            raise InputError(f"--add-dpf: the preset {preset!r} has a dynamic pressure feedback already")
        added += [Setting(f"{prefix}.dpf.{k}", v, "--add-dpf") for k, v in ADDED_DPF.items()]
    return added


def _narrowed(bounds, prefix: str, names: list[str]) -> dict:
    out = {}
    for text in bounds:
        name, lo, hi = parse_bound(text)
        name = name if name.startswith("control.") else f"{prefix}.{name}"
        if name not in names:
            raise InputError(f"--bound {name}: expected one of the free parameters, got one that is not free")
        out[name] = (lo, hi)
    return out


def _free(name: str, narrowed: dict, start: float) -> Free:
    p = params.parameter(name)
    if p.plausible is None:
        raise InputError(f"--free {name}: expected a parameter with a plausible range, got none registered")
    lo, hi = p.plausible
    source = f"plausible range ({p.source})" if p.source else "plausible range"
    if name in narrowed:
        nlo, nhi = narrowed[name]
        if nlo < lo or nhi > hi:
            raise InputError(f"--bound {name}: expected a range inside the plausible {lo:g} .. {hi:g} {p.unit}, "
                             f"got {nlo:g} .. {nhi:g}")
        lo, hi, source = nlo, nhi, "--bound"
    log = lo > 0.0 and math.log10(hi / lo) > LOG_DECADES
    return Free(name, p.unit, float(lo), float(hi), float(start), log, source)


def build_space(control: dict, preset: str, free: list[str], bounds: list[str] = (), add_notch=(),
                add_dpf: bool = False) -> Space:
    """The space (see the module docstring) from the resolved [control] table (sim.config.Config.control)
    of the start, the --free items, the --bound texts and the added structure (one start frequency,
    rad/s, or None for the default, per added notch)."""
    table = _preset_table(control, preset)
    prefix = f"control.presets.{preset}"
    added = _added(table, preset, prefix, add_notch, add_dpf)
    starts = {s.name: s.value for s in added}
    grown = {**table, "dpf": ADDED_DPF} if add_dpf else table
    names: list[str] = []
    for item in free:
        names += [n for n in _expand(item.strip(), grown, prefix, len(table.get("notch", [])) + len(add_notch))
                  if n not in names]
    if not names:
        raise InputError("--free: expected at least one parameter or group, got none")
    narrowed = _narrowed(bounds, prefix, names)
    out = []
    for name in names:
        if name in starts:
            start = starts[name]
        else:
            try:
                start = float(_leaf(control, name.split(".")[1:]))
            except (KeyError, IndexError, ValueError, TypeError):
                raise InputError(f"--free {name}: expected a value the start preset has, got none there") from None
        out.append(_free(name, narrowed, start))
    return Space(preset, tuple(out), tuple(added))
