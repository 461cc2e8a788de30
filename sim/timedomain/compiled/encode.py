"""Instances as the kernel's rows: every number taken from the very objects the numpy loop uses.

The controller's coefficients come from `control.build_controller` (its SosFilters' rows, DC gains and
first-order flags, the PID's derived limits), the spool's from `hydraulics.SpoolIntegrator`, the
delay's split from `cosim.CoSimulation`'s rule, the start from the plant's static equilibrium and the
hydraulic holding state: the kernel never derives a coefficient of its own.
"""

from __future__ import annotations

import functools
import math
import threading

import numpy as np

from engine_gimbal.control import CombinedController, ProportionalController, build_controller
from engine_gimbal.hydraulics import HydraulicState, holding_state, rest_state
from engine_gimbal.hydraulics.valve import SpoolIntegrator
from engine_gimbal.sim.errors import wrap_parameter_errors
from engine_gimbal.sim.plant.setup import PlantRecipe, equilibrium
from engine_gimbal.sim.plant.statics import Equilibrium
from engine_gimbal.sim.timedomain.batch import Instance
from engine_gimbal.sim.timedomain.cosim import delay_split
from engine_gimbal.sim.timedomain.sources import Waveform
from engine_gimbal.sim.timedomain.supply import ConstantSupply, SupplyChange

from . import layout as L

_EQUILIBRIA: dict[PlantRecipe, Equilibrium] = {}
_LOCK = threading.Lock()


def rest_of(recipe: PlantRecipe) -> Equilibrium:
    """The static equilibrium of a recipe's single-engine plant (plant.setup.equilibrium), once per process."""
    with _LOCK:
        if recipe not in _EQUILIBRIA:
            _EQUILIBRIA[recipe] = equilibrium(recipe.build())
        return _EQUILIBRIA[recipe]


def initial_hydraulics(inst: Instance, rod_force: float) -> HydraulicState:
    """The hydraulic state a run starts from (cosim.CoSimulation.reset's rule): holding the rod's static
    force when the supply starts at half its nominal pressure or more, else at rest at that supply."""
    p_s0 = inst.supply_profile(0.0)
    if p_s0 >= 0.5 * inst.hydraulics.supply_pressure:
        return holding_state(inst.hydraulics, rod_force, p_s0)[0]
    return rest_state(inst.hydraulics, 1, p_s0)


def _waveform(row: np.ndarray, at: int, w: Waveform | None) -> None:
    if w is not None:
        row[at:at + 4] = (w.shape[0], w.amplitude[0], w.omega[0], w.arm[0])


@functools.lru_cache(maxsize=1024)
def _spool_coefficients(hyd, dt: float) -> tuple:
    """SpoolIntegrator(hyd, dt).coefficients, once per (parameters, step): expm is not free."""
    return SpoolIntegrator(hyd, dt).coefficients


def _spool(row: np.ndarray, at: int, hyd, dt: float) -> None:
    row[at:at + 6] = _spool_coefficients(hyd, dt)


def _cascade(sos: np.ndarray, row: np.ndarray, cascade: int, filt) -> int:
    """Write one SosFilter (or None) into the SOS table; returns its number of sections."""
    if filt is None:
        return 0
    for k, (coef, dc, first) in enumerate(zip(filt._coef, filt._dc, filt._first_order)):
        b0, b1, b2, _, a1, a2 = coef
        sos[cascade, k] = (b0, b1, b2, a1, a2, 1.0 if first else 0.0, dc)
    row[L.START + cascade] = 1.0 if filt.start == "steady" else 0.0
    return len(filt._coef)


def max_sections(instances, h: float) -> int:
    """The SOS table's depth: the most sections any cascade of the batch has (at least 1)."""
    depth = 1
    for spec in {i.controller for i in instances}:
        ctl = _controller(spec, h)
        if isinstance(ctl, CombinedController):
            blocks = (ctl.notch._filter, ctl.pid._derivative, None if ctl.feedforward is None else ctl.feedforward._filter,
                      None if ctl.dpf is None else ctl.dpf._filter)
            depth = max(depth, *(len(f._coef) for f in blocks if f is not None))
    return depth


@functools.lru_cache(maxsize=256)
def _controller(spec, h: float):
    """The preset's controller for one instance, built once per (preset, h): only its numbers are read."""
    with wrap_parameter_errors(f"control preset {spec.name!r}"):
        return build_controller(spec, 1, h)


def controller_rows(row: np.ndarray, sos: np.ndarray, nsos: np.ndarray, spec, h: float) -> None:
    """The preset's built controller into a P row and its SOS cascades."""
    ctl = _controller(spec, h)
    if isinstance(ctl, ProportionalController):
        row[L.CTL_KIND], row[L.GAIN] = L.PROPORTIONAL, ctl.gain_factor
        return
    assert isinstance(ctl, CombinedController)
    pid = ctl.pid
    p = pid.params
    row[L.CTL_KIND] = L.COMBINED
    row[L.PLACEMENT] = L.AFTER_SUM if ctl.placement == "after_sum" else L.ERROR
    row[L.K_P], row[L.KP_INNER], row[L.E_N], row[L.K_I] = p.k_p, pid._kp_inner, p.e_n_m, p.k_i_per_s
    for k, v in ((L.SUP_LIM, pid._supply_limit), (L.STR_LIM, pid._stroke_limit), (L.TAPER_END, pid._taper_end),
                 (L.TAPER_A, p.taper_a_m), (L.TAPER_B, p.taper_b_m)):
        row[k] = math.nan if v is None else v
    nsos[L.NOTCH] = _cascade(sos, row, L.NOTCH, ctl.notch._filter)
    nsos[L.DERIVATIVE] = _cascade(sos, row, L.DERIVATIVE, pid._derivative)
    nsos[L.FEEDFORWARD] = _cascade(sos, row, L.FEEDFORWARD, None if ctl.feedforward is None else ctl.feedforward._filter)
    nsos[L.DPF] = _cascade(sos, row, L.DPF, None if ctl.dpf is None else ctl.dpf._filter)


def instance_row(inst: Instance, h: float, dt: float, substeps: int, sos: np.ndarray, nsos: np.ndarray) -> np.ndarray:
    """The P row of one instance (and its SOS cascades written into `sos`, `nsos`)."""
    r = np.zeros(L.NP)
    hyd = inst.hydraulics
    r[L.AREA:L.SPOOL_ORDER + 1] = (
        hyd.piston_area, hyd.viscous_friction, hyd.coulomb_friction, hyd.breakaway_ratio, hyd.stribeck_velocity,
        hyd.coulomb_velocity, hyd.rated_current, hyd.orifice_coefficient, hyd.transition_pressure, hyd.edge_leakage,
        hyd.return_pressure, hyd.internal_leakage, hyd.external_leakage, hyd.bulk_modulus, hyd.dead_volume,
        hyd.half_stroke, hyd.cavitation_floor, hyd.supply_pressure, hyd.supply_check_valve, hyd.spool_order)
    _spool(r, L.SP, hyd, dt)
    lag, step, tau = delay_split(inst.delay_s, h, dt, substeps)
    r[L.LAG], r[L.SWITCH_STEP], r[L.SWITCH_TAU] = lag, step, tau
    if tau > 0.0:
        _spool(r, L.SPA, hyd, tau)
        _spool(r, L.SPB, hyd, dt - tau)
    r[L.CPM] = inst.current_per_metre
    controller_rows(r, sos, nsos, inst.controller, h)
    if inst.limits is not None:
        r[L.LIM_ON], r[L.LIM_STROKE], r[L.LIM_STEP] = 1.0, inst.limits.stroke_limit, inst.limits.rate_limit * h
    _waveform(r, L.CMD, inst.command)
    if inst.injection is not None:
        r[L.INJ_ON] = 1.0
        _waveform(r, L.INJ, inst.injection)
    supply = inst.supply_profile
    if isinstance(supply, ConstantSupply):
        r[L.SUP_KIND], r[L.SUP_START] = L.CONSTANT_SUPPLY, supply.pressure
    elif isinstance(supply, SupplyChange):
        r[L.SUP_KIND] = L.SUPPLY_CHANGE
        r[L.SUP_START], r[L.SUP_END], r[L.SUP_T0], r[L.SUP_DUR] = supply.start, supply.end, supply.t0, supply.duration
    else:
        raise ValueError(f"compiled engine: expected a ConstantSupply or SupplyChange, got {type(supply).__name__} "
                         f"(a Python supply callable runs on the reference engine)")
    load = inst.plant.load
    if load.bearing_torque > 0.0:
        r[L.BEAR_ON], r[L.BEAR_TORQUE], r[L.BEAR_RATIO] = 1.0, load.bearing_torque, load.bearing_breakaway_ratio
        r[L.BEAR_VS], r[L.BEAR_VC] = load.bearing_stribeck_velocity, load.bearing_coulomb_velocity
    plant = inst.plant.build()
    engine = plant.engines[0]
    r[L.ARM], r[L.PLANT_HALF_STROKE] = plant.arm, plant.half_stroke
    r[L.ROD_DAMPING] = plant.model.dof_damping[engine.rod_dof]
    r[L.GIMBAL_DAMPING] = plant.model.dof_damping[engine.gimbal_dof]
    r[L.GIMBAL_TORQUE], r[L.END_STOP_EXPECTED] = inst.gimbal_torque_nm, float(inst.end_stop_expected)
    start = initial_hydraulics(inst, rest_of(inst.plant).rod_force)
    r[L.INIT:L.INIT + 4] = (start.spool[0], start.spool_rate[0], start.p_a[0], start.p_b[0])
    return r
