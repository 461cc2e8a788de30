"""Operating points of the linearization, one or a list, and the small-signal loop at each.

An operating case is where the plant rests (`plant.statics.OperatingPoint`: an offset rod or a
gimbal angle, a held hinge moment, the supply pressure the valve actually sees) together with the
registered parameters it sets (the nominal supply `hydraulics.supply_pressure_pa`, to which the
controller's current scaling is matched, and the thrust `load.thrust_n`), resolved through the same
parameter registry and layers as every run.

A list of cases is a TOML file (angles in deg, pressures in Pa, thrust in kN at this edge only):

    [[point]]
    name = "fired, gimbal at 4 deg"     # required, unique
    gimbal_angle_deg = 4.0              # or rod_position_m (m from mid-stroke); default mid-stroke
    hinge_moment_nm = 0.0               # a held external moment about the gimbal axis, N m
    actual_supply_pa = 22.0e6           # the supply the valve sees (the controller keeps its nominal
                                        #   scaling); default: the nominal supply
    supply_pa = 24.0e6                  # the nominal supply (a parameter); default: the configuration's
    thrust_kn = 1200.0                  # default: the configuration's
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from engine_gimbal.sim import params
from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.linear.linearize import plant_state_space
from engine_gimbal.sim.linear.loopgain import LoopResponse, linear_loop
from engine_gimbal.sim.linear.statespace import StateSpace, plant_modes
from engine_gimbal.sim.plant.setup import Setup, load_setup
from engine_gimbal.sim.plant.statics import OperatingPoint

POINT_KEYS = ("name", "rod_position_m", "gimbal_angle_deg", "hinge_moment_nm", "actual_supply_pa", "supply_pa",
              "thrust_kn")
# key -> (registered parameter, SI per unit of the key)
POINT_PARAMETERS = {"supply_pa": ("hydraulics.supply_pressure_pa", 1.0), "thrust_kn": ("load.thrust_n", 1e3)}


@dataclass(frozen=True)
class OperatingCase:
    """A named operating point and the parameter values it sets (above the run's own)."""

    name: str
    point: OperatingPoint
    sets: tuple[Setting, ...] = ()

    def describe(self) -> str:
        extra = [f"{s.name} = {s.value:g}" for s in self.sets]
        return ", ".join([self.point.describe(), *extra])


def operating_point(rod_position_m: float | None = None, gimbal_angle_deg: float | None = None,
                    hinge_moment_nm: float | None = None, where: str = "operating point",
                    actual_supply_pa: float | None = None) -> OperatingPoint:
    """An OperatingPoint from edge units (deg); InputError for both positions or a non-finite value."""
    if rod_position_m is not None and gimbal_angle_deg is not None:
        raise InputError(f"{where}: expected a rod position or a gimbal angle, got both ({rod_position_m!r} m and "
                         f"{gimbal_angle_deg!r} deg)")
    for name, v in (("rod_position_m", rod_position_m), ("gimbal_angle_deg", gimbal_angle_deg),
                    ("hinge_moment_nm", hinge_moment_nm), ("actual_supply_pa", actual_supply_pa)):
        if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)):
            raise InputError(f"{where}: expected {name} a finite number, got {v!r}")
    if actual_supply_pa is not None:
        params.checked("hydraulics.supply_pressure_pa", float(actual_supply_pa), f"{where} actual supply")
    return OperatingPoint(None if rod_position_m is None else float(rod_position_m),
                          None if gimbal_angle_deg is None else math.radians(gimbal_angle_deg),
                          float(hinge_moment_nm or 0.0), None if actual_supply_pa is None else float(actual_supply_pa))


def read_operating_points(path: str | Path) -> tuple[OperatingCase, ...]:
    """The [[point]] tables of a TOML file (see the module docstring), in file order."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"operating points file not found: {path}")
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"operating points file {path}: expected TOML, got {exc}") from None
    extra = sorted(set(doc) - {"point"})
    tables = doc.get("point")
    if extra or not isinstance(tables, list) or not tables:
        raise InputError(f"operating points file {path}: expected one or more [[point]] tables and nothing else, got "
                         f"{', '.join(extra) if extra else 'no [[point]] table'}")
    cases, names = [], set()
    for k, t in enumerate(tables, start=1):
        where = f"{path} [[point]] {k}"
        unknown = sorted(set(t) - set(POINT_KEYS))
        if unknown:
            raise InputError(f"{where}: unknown key {unknown[0]!r}; expected keys {', '.join(POINT_KEYS)}")
        name = t.get("name")
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"{where}: expected a non-empty name, got {name!r}")
        if name in names:
            raise InputError(f"{where}: expected unique names, got {name!r} twice")
        names.add(name)
        point = operating_point(t.get("rod_position_m"), t.get("gimbal_angle_deg"), t.get("hinge_moment_nm"), where,
                                t.get("actual_supply_pa"))
        sets = []
        for key, (param, scale) in POINT_PARAMETERS.items():
            if key in t:
                v = t[key]
                if not (isinstance(v, (int, float)) and not isinstance(v, bool)):
                    raise InputError(f"{where}: expected {key} a number, got {v!r}")
                sets.append(Setting(param, params.checked(param, float(v) * scale, f"{where} {key}"),
                                    f"{path.name} {name}"))
        cases.append(OperatingCase(name, point, tuple(sets)))
    return tuple(cases)


@dataclass(frozen=True)
class LinearLoop:
    """The small-signal loop at one operating case: its setup, plant model, loop gain and the plant's
    composite modes (omega rad/s, zeta)."""

    case: OperatingCase
    setup: Setup
    plant: StateSpace
    loop: LoopResponse
    modes: tuple[tuple[float, float], ...]


def linear_loop_at(model, config, preset, sets: tuple[Setting, ...], case: OperatingCase) -> LinearLoop:
    """Resolve the setup (the run's values, then the case's) and linearize at the case's point."""
    setup = load_setup(model, config, preset, tuple(sets) + case.sets)
    try:
        ss = plant_state_space(setup.plant, setup.hydraulics, point=case.point)
    except ValueError as exc:  # ModelError (the rest point) and HoldingStateError (the valve cannot hold it)
        raise InputError(f"operating point {case.name!r} ({case.describe()}): {exc}") from None
    h = setup.config.simulation.control_period
    loop = linear_loop(ss, setup.preset, setup.current_per_metre, h, setup.config.control_delay,
                       source=f"linearized, {case.name}")
    modes = tuple((m.omega_rad_s, m.zeta) for m in plant_modes(ss).composite_poles)
    return LinearLoop(case, setup, ss, loop, modes)
