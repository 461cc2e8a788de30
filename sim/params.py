"""The parameter registry: every value a user or a study may set, with its unit and its two ranges.

Each entry names a value by a dotted path -- the configuration's (`hydraulics.bulk_modulus_pa`), a
preset's (`control.presets.paper.pid.e_n_m`, notch sections by index: `...notch.0.omega_n_rad_s`) or
the model's (`model.joint.nozzle_mount.stiffness`, `model.custom.hydraulics_dead_volume_m3`) -- and
gives two ranges, both inclusive:

* the **sense range**: outside it the value is a mistake (a unit slip, a sign, NaN) and is refused,
  with the likely slip named;
* the **plausible range**, with its source: what a real engine and actuator of this class have.
  A value set outside it is allowed for a study and warned about; calibrations use it as prior.

A '*' segment matches any one segment (presets, notch sections, model elements); the most specific
entry wins.  This table is the only place a range is defined.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from engine_gimbal.sim.errors import ConfigError


@dataclass(frozen=True)
class Parameter:
    """One settable value: dotted name (or pattern), SI unit, meaning, ranges and the range's source."""

    name: str
    unit: str
    meaning: str
    sense: tuple[float, float]
    plausible: tuple[float, float] | None = None
    source: str = ""
    integer: bool = False

    @property
    def specificity(self) -> int:
        return sum(seg != "*" for seg in self.name.split("."))


_MERRITT = "Merritt, Hydraulic Control Systems (1967), ch. 2-5"
_T1 = "paper Table 1"


def _p(name, unit, meaning, sense, plausible=None, source="", integer=False) -> Parameter:
    return Parameter(name, unit, meaning, sense, plausible, source, integer)


REGISTRY: tuple[Parameter, ...] = (
    # ---- [simulation] ----
    _p("simulation.physics_step_s", "s", "physics step of the co-simulation", (1e-7, 1e-2), (2e-5, 2e-4),
       "the fastest rod mode (~1.8e3 rad/s) needs omega dt well below 2; below 2e-5 s nothing changes but the cost"),
    _p("simulation.control_period_s", "s", "digital control cycle", (1e-5, 0.1), (2.5e-4, 2e-3),
       "TVC servo controllers run at 0.5-4 kHz; " + _T1 + ": 1 ms"),
    # ---- [command] ----
    _p("command.stroke_limit_m", "m", "largest rod command |X_c|", (1e-4, 1.0), (0.05, 0.2),
       "8 deg at R = 0.845 m is 0.118 m (" + _T1 + ")"),
    _p("command.rate_limit_m_s", "m/s", "largest command rate |dX_c/dt|", (1e-4, 100.0), (0.3, 5.0),
       "above the no-load rod velocity (~0.7 m/s) and what sweeps ask for"),
    # ---- [hydraulics] ----
    _p("hydraulics.piston_area_m2", "m^2", "piston area A_p (both chambers)", (1e-5, 1.0), (2e-3, 1e-2),
       _T1 + ": 4398 mm^2; TVC actuators of 0.5-2 MN engines"),
    _p("hydraulics.bulk_modulus_pa", "Pa", "effective bulk modulus beta_e (oil, hoses, entrained air)", (1e7, 1e10),
       (4e8, 1.8e9), _MERRITT + ": 1.4-1.8 GPa for the oil, 0.5-1.4 GPa effective with hoses and air"),
    _p("hydraulics.supply_pressure_pa", "Pa", "nominal supply pressure P_s (absolute)", (1e5, 1e8), (1e7, 3.5e7),
       "aerospace hydraulics 21-28 MPa (3000-4000 psi); " + _T1 + ": 24 MPa"),
    _p("hydraulics.return_pressure_pa", "Pa", "return / reservoir pressure P_T (absolute)", (0.0, 1e7), (1e5, 1.5e6),
       "bootstrap and gas-pressurized reservoirs, 0.1-1.5 MPa"),
    _p("hydraulics.rated_flow_m3_s", "m^3/s", "valve flow at full opening and the rated drop", (1e-7, 0.1), (2e-4, 1e-2),
       "two-stage servo-valves of 10-600 L/min"),
    _p("hydraulics.rated_pressure_drop_pa", "Pa", "rated drop over both metering edges", (1e4, 1e8), (2e6, 1.4e7),
       "servo-valve ratings 3.5-7 MPa (500-1000 psi), 14 MPa for some aerospace valves"),
    _p("hydraulics.edge_leakage_m3_s_pa", "m^3/(s Pa)", "laminar clearance conductance of one metering edge",
       (0.0, 1e-9), (1e-14, 3e-12), "null leakage 0.01-5 L/min at 24 MPa"),
    _p("hydraulics.transition_pressure_pa", "Pa", "laminar/turbulent transition of the orifice law", (1.0, 1e7),
       (1e4, 1e6), "0.05-5 % of supply"),
    _p("hydraulics.rated_current_a", "A", "coil current for full spool opening", (1e-5, 10.0), (5e-3, 0.2),
       "servo-valve coils +/-10-200 mA"),
    _p("hydraulics.spool_bandwidth_rad_s", "rad/s", "spool corner (first order) or natural frequency", (1.0, 1e5),
       (100.0, 2500.0), _T1 + ": >= 180 rad/s; servo-valves 30-400 Hz"),
    _p("hydraulics.spool_order", "-", "spool dynamics order", (1, 2), (1, 2), "Eq. 1 first order; second order allowed",
       integer=True),
    _p("hydraulics.spool_damping", "-", "damping ratio of a second-order spool", (0.0, 10.0), (0.3, 1.2),
       "servo-valve data sheets"),
    _p("hydraulics.external_leakage_m3_s_pa", "m^3/(s Pa)", "leakage of each chamber to drain", (0.0, 1e-9),
       (0.0, 1e-12), "rod-seal weep: at most a few mL/min per chamber"),
    _p("hydraulics.cavitation_floor_pa", "Pa", "lowest chamber pressure (absolute)", (0.0, 1e6), (1e3, 1e5),
       "vapour and air-release pressures of hydraulic oils"),
    _p("hydraulics.coulomb_friction_n", "N", "Coulomb seal friction F_c", (0.0, 1e6), (0.0, 5e3),
       "high-pressure servo-actuator seals: 1-3 % of stall force (~1-3 kN here)"),
    _p("hydraulics.breakaway_ratio", "-", "seal break-loose over sliding friction, F_s / F_c", (1.0, 20.0), (1.0, 2.5),
       "static friction of servo-actuator seals: 1-2.5x the sliding friction"),
    _p("hydraulics.stribeck_velocity_m_s", "m/s", "Stribeck velocity v_s: friction falls from F_s to F_c over it",
       (1e-7, 1.0), (1e-4, 5e-2), "PTFE-bronze and elastomer seals: a few mm/s"),
    _p("hydraulics.coulomb_velocity_m_s", "m/s", "regularization of sign(v) in the seal friction, tanh(v / v_c)",
       (1e-7, 1.0), (1e-5, 1e-2), "creep speed of a stuck seal; implicit in the co-simulation, so any value is stable"),
    _p("hydraulics.supply_check_valve", "-", "check valve in the supply line: 0 none, 1 fitted", (0, 1), (0, 1),
       "TVC power units fit one to hold the engine when the supply fails", integer=True),
    # ---- [load] ----
    _p("load.thrust_n", "N", "follower thrust along the chamber axis (0: unfired)", (0.0, 1e8), (0.0, 1.5e6),
       "the paper's engine: 1200 kN; 0 on the unfired test stand"),
    _p("load.misalignment_rad", "rad", "thrust-line tilt from the chamber axis (pitch plane)", (-0.2, 0.2),
       (-8.7e-3, 8.7e-3), "engine specifications: 0.25 deg, measured engines within 0.5 deg"),
    _p("load.offset_m", "m", "thrust-line offset from the chamber axis (pitch plane, at the throat)", (-0.5, 0.5),
       (-0.01, 0.01), "engine specifications: a few mm"),
    _p("load.bearing_friction_coefficient", "-", "gimbal-bearing friction coefficient mu", (0.0, 1.0), (0.0, 0.15),
       "rolling bearings 0.002-0.005, PTFE-lined spherical plain bearings 0.03-0.15"),
    _p("load.bearing_radius_m", "m", "friction radius of the gimbal bearing", (0.0, 2.0), (0.01, 0.2),
       "gimbal cross pins and spherical bearings of 1-2 MN engines"),
    _p("load.bearing_breakaway_ratio", "-", "bearing break-loose over sliding friction", (1.0, 20.0), (1.0, 2.5),
       "static over kinetic friction of dry PTFE liners and greased bronze"),
    _p("load.bearing_stribeck_velocity_rad_s", "rad/s", "bearing Stribeck velocity", (1e-7, 10.0), (1e-4, 0.1),
       "breakaway falls to sliding within a degree per second"),
    _p("load.bearing_coulomb_velocity_rad_s", "rad/s", "regularization of sign(omega) in the bearing friction",
       (1e-8, 1.0), (1e-6, 1e-2), "creep rate of a stuck bearing; implicit in the co-simulation, so any value is stable"),
    # ---- the model's calibrated <custom> values ----
    _p("model.custom.arm_m", "m", "rotation arm R", (1e-3, 10.0), (0.5, 1.5), _T1 + ": 845 mm"),
    _p("model.custom.hydraulics_dead_volume_m3", "m^3", "oil volume of one chamber at its end stop (lines, manifold)",
       (1e-7, 0.1), (2e-5, 1e-3), "manifold-mounted servo-valves: 0.02-1 L per chamber"),
    _p("model.custom.hydraulics_internal_leakage_m3_s_pa", "m^3/(s Pa)", "cross-piston leakage / bypass conductance",
       (0.0, 1e-8), (0.0, 3e-11), "seal leakage plus an optional laminar damping orifice"),
    _p("model.custom.hydraulics_viscous_friction_n_s_m", "N s/m", "piston seal and guide viscous friction B_v",
       (0.0, 1e7), (1e2, 5e3), "servo-actuator seals: of order 1e3 N s/m"),
    _p("model.custom.structural_order", "-", "structural calibration order (4: Table 3, 6: Table 4)", (4, 6), (4, 6),
       "the paper's two models", integer=True),
    # ---- the model's structure (values of the MJCF's named elements) ----
    _p("model.body.*.mass", "kg", "body mass", (1e-4, 1e5)),
    _p("model.body.*.pitch_inertia", "kg m^2", "pitch inertia about the centre of mass (roll and yaw scale with it)",
       (1e-6, 1e5)),
    _p("model.body.*.com_x", "m", "centre of mass x in the body frame", (-10.0, 10.0)),
    _p("model.body.*.com_z", "m", "centre of mass z in the body frame", (-10.0, 10.0)),
    _p("model.joint.*.stiffness", "N m/rad", "joint spring stiffness (N/m for a slide joint)", (0.0, 1e12)),
    _p("model.joint.*.damping", "N m s/rad", "joint damping (N s/m for a slide joint)", (0.0, 1e10)),
    _p("model.joint.*.pos_x", "m", "joint position x in its body's frame", (-10.0, 10.0)),
    _p("model.joint.*.pos_z", "m", "joint position z in its body's frame", (-10.0, 10.0)),
    _p("model.joint.rod_slide.stiffness", "N/m", "rod slide spring (none in this model)", (0.0, 1e12)),
    _p("model.joint.rod_slide.damping", "N s/m", "rod slide damping (the piston friction lives in the hydraulics)",
       (0.0, 1e10)),
    _p("model.tendon.*.stiffness", "N/m", "tendon (link) stiffness", (0.0, 1e12)),
    _p("model.tendon.*.damping", "N s/m", "tendon (link) damping", (0.0, 1e10)),
    # ---- the digital controller ----
    _p("control.delay_s", "s", "computation delay: the cycle's sampling instant to its current at the coil",
       (0.0, 0.1), (0.0, 2e-3), "a DSP adds 0.5-1 cycle (here 1 ms); the paper neglects it (0)"),
    # ---- controller presets ----
    _p("control.presets.*.open_loop_gain_rad_s", "rad/s", "nominal open-loop gain K_o", (1e-3, 1e4), (5.0, 60.0),
       _T1 + ": about 20 rad/s; Sec. 4: 15 rad/s uncompensated"),
    _p("control.presets.*.proportional_factor", "-", "plain proportional factor", (-1e3, 1e3), (0.2, 5.0),
       "rod-loop gains of a few to 50 rad/s"),
    _p("control.presets.*.pid.k_p", "-", "K_p, Eq. 21", (-1e3, 1e3), (0.2, 5.0), "paper Table 5: 1.032"),
    _p("control.presets.*.pid.f_k", "-", "f_K, Eq. 21 enlargement near zero error", (1e-3, 1e3), (1.0, 3.0),
       "paper Table 5: 1.5"),
    _p("control.presets.*.pid.e_n_m", "m", "e_n, Eq. 21 band of the enlarged gain", (0.0, 0.1), (0.0, 2e-3),
       "the spool-null region, a fraction of a mm of rod"),
    _p("control.presets.*.pid.k_i_per_s", "1/s", "K_in, Eq. 22", (0.0, 1e4), (0.0, 20.0), "paper Table 5: 0.1"),
    _p("control.presets.*.pid.k_d_s", "s", "K_d", (0.0, 10.0), (0.0, 0.05), "paper Table 5: 0.006"),
    _p("control.presets.*.pid.tau_d_s", "s", "derivative filter time constant", (0.0, 10.0), (0.0, 0.02),
       "corner above the resonances, below Nyquist"),
    _p("control.presets.*.pid.p_supply_nominal_pa", "Pa", "P_sn of Eq. 23", (1e5, 1e8), (1e7, 3.5e7),
       "the system pressure"),
    _p("control.presets.*.pid.supply_fraction", "-", "threshold of Eq. 23", (1e-3, 10.0), (0.5, 1.0), "Eq. 23: 0.9"),
    _p("control.presets.*.pid.stroke_max_m", "m", "X_pmax of Eq. 24", (1e-4, 1.0), (0.05, 0.2), "the rod stroke"),
    _p("control.presets.*.pid.stroke_fraction", "-", "threshold of Eq. 24", (1e-3, 10.0), (0.5, 1.0), "Eq. 24: 0.95"),
    _p("control.presets.*.pid.taper_a_m", "m", "a of Eq. 25", (0.0, 0.1), (0.0, 5e-3), "errors of a few mm"),
    _p("control.presets.*.pid.taper_b_m", "m", "b of Eq. 25", (1e-9, 0.1), (1e-4, 1e-2), "errors of a few mm"),
    _p("control.presets.*.notch.*.omega_n_rad_s", "rad/s", "notch zeros' frequency (Eq. 20)", (1e-3, 1e5),
       (10.0, 1000.0), "the structural resonances, 50-200 rad/s here"),
    _p("control.presets.*.notch.*.zeta_n", "-", "notch zeros' damping ratio", (0.0, 10.0), (0.005, 1.0),
       "paper Table 5: 0.03-0.04"),
    _p("control.presets.*.notch.*.omega_d_rad_s", "rad/s", "notch poles' frequency (Eq. 20)", (1e-3, 1e5),
       (10.0, 1000.0), "near the notch frequency"),
    _p("control.presets.*.notch.*.zeta_d", "-", "notch poles' damping ratio", (1e-6, 10.0), (0.05, 2.0),
       "paper Table 5: 0.35-0.4"),
    _p("control.presets.*.feedforward.k_f_s", "s", "K_f, Eq. 27", (0.0, 10.0), (0.0, 0.1),
       "up to 1/K_o (perfect velocity feedforward); paper Table 5: 0.005"),
    _p("control.presets.*.feedforward.tau_s", "s", "feedforward differentiator filter", (0.0, 10.0), (0.0, 0.02),
       "corner above the band, below Nyquist"),
    _p("control.presets.*.feedforward.omega_v_rad_s", "rad/s", "valve corner of the Eq. 26 inverse model", (1e-3, 1e5),
       (100.0, 2500.0), _T1 + ": 180 rad/s"),
    _p("control.presets.*.feedforward.filter_omega_rad_s", "rad/s", "Eq. 26 roll-off filter", (1e-3, 1e5),
       (100.0, 3000.0), "above the band, below Nyquist"),
    _p("control.presets.*.dpf.k_dpf_m_per_pa", "m/Pa", "K_dpf, Fig. 13", (0.0, 1e-3), (0.0, 1e-8),
       "a fraction of a mm per MPa of load pressure"),
    _p("control.presets.*.dpf.tau_s", "s", "DPF high-pass time constant", (1e-6, 100.0), (1e-3, 0.2),
       "corner below the resonances"),
)

# unit -> (label, factor): the value arrived in `label` and factor turns it into the SI unit
_SLIPS = {
    "Pa": (("MPa", 1e6), ("bar", 1e5), ("kPa", 1e3), ("psi", 6894.757), ("GPa", 1e9)),
    "m^2": (("mm^2", 1e-6), ("cm^2", 1e-4)),
    "m^3": (("L", 1e-3), ("mL or cm^3", 1e-6)),
    "m^3/s": (("L/min", 1e-3 / 60.0), ("L/s", 1e-3)),
    "m^3/(s Pa)": (("L/(min Pa)", 1e-3 / 60.0), ("m^3/(s MPa)", 1e-6), ("m^3/(s bar)", 1e-5)),
    "m": (("mm", 1e-3), ("cm", 1e-2)),
    "m/s": (("mm/s", 1e-3),),
    "s": (("ms", 1e-3), ("us", 1e-6)),
    "A": (("mA", 1e-3),),
    "rad/s": (("Hz", 2 * math.pi), ("deg/s", math.pi / 180.0)),
    "N": (("kN", 1e3),),
    "kg": (("g", 1e-3), ("t", 1e3)),
}
_GENERIC = (("x1e3 too much", 1e-3), ("x1e3 too little", 1e3), ("x1e6 too much", 1e-6), ("x1e6 too little", 1e6))


def _matches(pattern: str, name: str) -> bool:
    p, n = pattern.split("."), name.split(".")
    return len(p) == len(n) and all(a == "*" or a == b for a, b in zip(p, n))


@functools.lru_cache(maxsize=4096)  # REGISTRY is a constant: a name's entry never changes (studies resolve many runs)
def find(name: str) -> Parameter | None:
    """The registry entry of a dotted name (the most specific pattern that matches), or None."""
    hits = [p for p in REGISTRY if _matches(p.name, name)]
    return max(hits, key=lambda p: p.specificity) if hits else None


def parameter(name: str) -> Parameter:
    """The registry entry of a dotted name; ConfigError naming close matches if there is none."""
    p = find(name)
    if p is None:
        import difflib

        near = difflib.get_close_matches(name, [q.name for q in REGISTRY], n=3, cutoff=0.5)
        raise ConfigError(f"parameter {name!r}: expected a registered name"
                          + (f" (did you mean {', '.join(near)}?)" if near else " (see `gimbal parameters`)"))
    return p


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _inside(value: float, bounds: tuple[float, float]) -> bool:
    return bounds[0] <= value <= bounds[1]


def _slip(p: Parameter, value: float) -> str:
    """' (it looks like <unit>: x<factor> gives <value>)' when a unit conversion lands in the plausible range."""
    if p.integer:  # a count or a switch has no unit to slip
        return ""
    target = p.plausible or p.sense
    for label, factor in _SLIPS.get(p.unit, ()) + _GENERIC:
        if value != 0 and _inside(value * factor, target):
            what = label if label.startswith("x1e") else f"{label} instead of {p.unit}"
            return f"; it looks like {what} (x{factor:.6g} gives {_fmt(value * factor)} {p.unit})"
    return ""


def checked(name: str, value, where: str = "") -> float | int:
    """`value` for parameter `name` if it is a finite number inside the sense range (and an integer where
    one is needed); otherwise ConfigError: the name, the value, the range and the likely unit slip."""
    p = parameter(name)
    at = f"{where}: " if where else ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{at}{name}: expected a number in {p.unit}, got {value!r}")
    if p.integer and not (isinstance(value, int) or float(value).is_integer()):
        raise ConfigError(f"{at}{name}: expected an integer, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{at}{name}: expected a finite number in {p.unit}, got {value!r}")
    if not _inside(value, p.sense):
        unit = "" if p.unit == "-" else f" {p.unit}"
        raise ConfigError(f"{at}{name} = {_fmt(value)}{unit} is outside its sense range "
                          f"{_fmt(p.sense[0])} .. {_fmt(p.sense[1])}{unit}{_slip(p, value)}")
    return int(value) if p.integer else float(value)


def implausible(name: str, value: float) -> str | None:
    """A warning when a value lies outside its plausible range (None inside it or without one)."""
    p = parameter(name)
    if p.plausible is None or _inside(value, p.plausible):
        return None
    return (f"{name} = {_fmt(value)} {p.unit} is outside its plausible range {_fmt(p.plausible[0])} .. "
            f"{_fmt(p.plausible[1])} {p.unit} ({p.source})")


def parse_range(text: str, where: str) -> tuple[float, float]:
    """'LO:HI' (SI numbers) -> (lo, hi) with finite lo < hi; ConfigError naming `where` on anything else."""
    lo, sep, hi = text.partition(":")
    try:
        if not sep:
            raise ValueError
        a, b = float(lo), float(hi)
    except ValueError:
        raise ConfigError(f"{where}: expected bounds LO:HI (two numbers in SI units), got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise ConfigError(f"{where}: expected finite bounds LO < HI, got {text!r}")
    return a, b
