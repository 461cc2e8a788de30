"""Frozen parameter record of the hydraulic actuator (servo-valve, cylinder, friction)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property

# SI unit of every HydraulicParams field, for tables and notes ("-" for a pure number)
UNITS = {
    "piston_area": "m^2", "half_stroke": "m", "dead_volume": "m^3", "bulk_modulus": "Pa", "supply_pressure": "Pa",
    "return_pressure": "Pa", "rated_flow": "m^3/s", "rated_pressure_drop": "Pa", "edge_leakage": "m^3/(s Pa)",
    "transition_pressure": "Pa", "rated_current": "A", "spool_bandwidth": "rad/s", "spool_order": "-",
    "spool_damping": "-", "internal_leakage": "m^3/(s Pa)", "external_leakage": "m^3/(s Pa)", "cavitation_floor": "Pa",
    "viscous_friction": "N s/m", "coulomb_friction": "N", "breakaway_ratio": "-", "stribeck_velocity": "m/s",
    "coulomb_velocity": "m/s", "supply_check_valve": "-",
}


class HydraulicParamsError(ValueError):
    """A hydraulic parameter is outside its physical range."""


class HoldingStateError(HydraulicParamsError):
    """No static rest point holds the requested rod force with these parameters and supply pressure."""


@dataclass(frozen=True)
class HydraulicParams:
    """Hydraulic actuator parameters, SI units.

    The valve is a critically lapped 4-way spool whose metering edges obey the turbulent orifice
    law; the null leakage is the laminar radial-clearance flow of each metering edge (a constant
    conductance), which defines the chamber pressures at rest without changing the flow gain.
    """

    piston_area: float  # A_p, m^2 (both chambers, symmetric cylinder)
    half_stroke: float  # piston travel from mid-stroke to an end stop, m
    dead_volume: float  # oil volume of one chamber with the piston at its end stop (lines, manifold), m^3
    bulk_modulus: float  # effective bulk modulus beta_e (oil, hoses, entrained air), Pa
    supply_pressure: float  # nominal supply pressure P_sn, Pa (absolute)
    return_pressure: float  # tank / return pressure P_T, Pa (absolute)
    rated_flow: float  # valve flow at full opening and rated pressure drop, m^3/s
    rated_pressure_drop: float  # total drop over both metering edges at rated flow, Pa
    edge_leakage: float  # laminar clearance conductance of one metering edge, m^3/(s Pa)
    transition_pressure: float  # laminar/turbulent regularisation of the orifice law, Pa
    rated_current: float  # coil current for full spool opening, A
    spool_bandwidth: float  # first-order spool corner (-45 deg), or natural frequency if second order, rad/s
    spool_order: int  # 1 or 2
    spool_damping: float  # damping ratio of the second-order spool (unused if first order)
    internal_leakage: float  # cross-piston leakage conductance A<->B, m^3/(s Pa)
    external_leakage: float  # leakage of each chamber to drain, m^3/(s Pa)
    cavitation_floor: float  # lowest chamber pressure, Pa (absolute)
    viscous_friction: float  # B_v, N s/m
    coulomb_friction: float  # F_c, the sliding (Coulomb) seal friction, N
    breakaway_ratio: float  # F_s / F_c >= 1: the friction to break loose from rest over the sliding one
    stribeck_velocity: float  # v_s, speed over which the friction falls from F_s to F_c, m/s
    coulomb_velocity: float  # v_c, the regularization of the sign of v (tanh(v / v_c)), m/s
    supply_check_valve: int = 0  # 1: a check valve in the supply line stops back-flow into it (valve.py)

    def __post_init__(self) -> None:
        strictly_positive = (
            "piston_area", "half_stroke", "dead_volume", "bulk_modulus", "supply_pressure",
            "rated_flow", "rated_pressure_drop", "transition_pressure", "rated_current",
            "spool_bandwidth", "coulomb_velocity", "stribeck_velocity",
        )
        non_negative = (
            "return_pressure", "edge_leakage", "internal_leakage", "external_leakage",
            "cavitation_floor", "viscous_friction", "coulomb_friction", "spool_damping",
        )
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise HydraulicParamsError(f"hydraulic parameter {f.name}: expected a finite number, got {value!r}")
        for name in strictly_positive:
            if getattr(self, name) <= 0:
                raise HydraulicParamsError(f"hydraulic parameter {name}: expected > 0, got {getattr(self, name)!r}")
        for name in non_negative:
            if getattr(self, name) < 0:
                raise HydraulicParamsError(f"hydraulic parameter {name}: expected >= 0, got {getattr(self, name)!r}")
        if self.supply_check_valve not in (0, 1):
            raise HydraulicParamsError(f"hydraulic parameter supply_check_valve: expected 0 (none) or 1, got "
                                       f"{self.supply_check_valve!r}")
        if self.spool_order not in (1, 2):
            raise HydraulicParamsError(f"hydraulic parameter spool_order: expected 1 or 2, got {self.spool_order!r}")
        if self.spool_order == 2 and self.spool_damping <= 0:
            raise HydraulicParamsError(f"hydraulic parameter spool_damping: expected > 0 for a second-order spool, got {self.spool_damping!r}")
        if not self.breakaway_ratio >= 1.0:
            raise HydraulicParamsError(f"seal friction: expected breakaway_ratio F_s / F_c >= 1, got {self.breakaway_ratio!r}")
        if not self.cavitation_floor < self.return_pressure < self.supply_pressure:
            raise HydraulicParamsError(
                "hydraulic pressures: expected cavitation_floor < return_pressure < supply_pressure, got "
                f"{self.cavitation_floor!r} < {self.return_pressure!r} < {self.supply_pressure!r}"
            )

    @cached_property
    def orifice_coefficient(self) -> float:
        """K_v of one metering edge, m^3/(s sqrt(Pa)): rated flow over two edges in series."""
        return self.rated_flow / math.sqrt(self.rated_pressure_drop / 2.0)

    def chamber_volumes(self, rod_position):
        """(V_A, V_B) in m^3 for the rod position from mid-stroke (m); A grows as the rod extends."""
        from .actuator import chamber_volumes_of  # the one formula (actuator imports this module)

        return chamber_volumes_of(rod_position, self.piston_area, self.dead_volume, self.half_stroke)

    def oil_column_stiffness(self, rod_position: float = 0.0) -> float:
        """K_h = beta A_p^2 (1/V_A + 1/V_B), N/m; 4 beta A_p^2 / V_t at mid-stroke."""
        v_a, v_b = self.chamber_volumes(rod_position)
        return self.bulk_modulus * self.piston_area**2 * (1.0 / v_a + 1.0 / v_b)
