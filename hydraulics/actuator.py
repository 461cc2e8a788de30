"""Chamber ODE of the double-acting cylinder and the rod force.

    dP_A/dt = beta / V_A(x) * (Q_A - A_p v - Q_AB - C_ext P_A)
    dP_B/dt = beta / V_B(x) * (Q_B + A_p v + Q_AB - C_ext P_B),   Q_AB = C_int (P_A - P_B)
    F_rod   = A_p (P_A - P_B) - B_v v - F_f(v)
    F_f(v)  = F_c [1 + (r_s - 1) exp(-(v / v_s)^2)] tanh(v / v_c)     (seal friction, Stribeck curve;
                                                                   r_s = F_s / F_c, the breakaway ratio)
Volumes grow and shrink with the rod position x (m from mid-stroke) around the dead volumes.
Pressures are held at or above the cavitation floor.
"""

from __future__ import annotations

import math

import numpy as np

from engine_gimbal.jitable import exp, jitable, tanh

from .params import HoldingStateError, HydraulicParams
from .state import HydraulicInputs, HydraulicState
from .valve import SpoolIntegrator, chamber_valve_flows, spool_command

FLOW_NAMES = ("valve_a", "valve_b", "displacement_a", "displacement_b", "leakage_a", "leakage_b")


@jitable
def displacement_and_leakage(p_a, p_b, rod_velocity, area, internal_leakage, external_leakage):
    """The rod's displacement flows and the leakages (m^3/s, positive into the chamber): displacement_a,
    displacement_b, leakage_a, leakage_b."""
    displacement = area * rod_velocity
    internal = internal_leakage * (p_a - p_b)
    return -displacement, displacement, -internal - external_leakage * p_a, internal - external_leakage * p_b


@jitable
def chamber_volumes_of(rod_position, area, dead_volume, half_stroke):
    """(V_A, V_B) in m^3 for the rod position from mid-stroke (m); A grows as the rod extends."""
    swept = area * half_stroke
    return dead_volume + swept + area * rod_position, dead_volume + swept - area * rod_position


@jitable
def pressure_rates_of(valve_a, valve_b, displacement_a, displacement_b, leakage_a, leakage_b, rod_position,
                      bulk_modulus, area, dead_volume, half_stroke):
    """(dP_A/dt, dP_B/dt) in Pa/s: beta / V times the net flow into each chamber."""
    v_a, v_b = chamber_volumes_of(rod_position, area, dead_volume, half_stroke)
    net_a = valve_a + displacement_a + leakage_a
    net_b = valve_b + displacement_b + leakage_b
    return bulk_modulus * net_a / v_a, bulk_modulus * net_b / v_b


@jitable
def euler_with_floor(pressure, dt, rate, floor):
    """An explicit-Euler pressure step held at or above the cavitation floor, Pa."""
    return np.maximum(pressure + dt * rate, floor)


def flow_terms(spool, p_a, p_b, rod_velocity, supply_pressure, params: HydraulicParams) -> dict:
    """Every volume flow of the chamber balance, m^3/s, as named arrays (positive into the chamber)."""
    q_a, q_b = chamber_valve_flows(spool, p_a, p_b, supply_pressure, params)
    rest = displacement_and_leakage(p_a, p_b, rod_velocity, params.piston_area, params.internal_leakage,
                                    params.external_leakage)
    return dict(zip(FLOW_NAMES, (q_a, q_b, *rest)))


def rates_from_flows(flows: dict, rod_position, params: HydraulicParams):
    """(dP_A/dt, dP_B/dt) in Pa/s from the flow terms: beta / V times the net flow into each chamber."""
    return pressure_rates_of(*(flows[k] for k in FLOW_NAMES), rod_position, params.bulk_modulus, params.piston_area,
                             params.dead_volume, params.half_stroke)


def chamber_flows(state: HydraulicState, inputs: HydraulicInputs, params: HydraulicParams) -> dict:
    """`flow_terms` of a state record and its inputs."""
    return flow_terms(state.spool, state.p_a, state.p_b, inputs.rod_velocity, inputs.supply_pressure, params)


def pressure_rates(state: HydraulicState, inputs: HydraulicInputs, params: HydraulicParams):
    """(dP_A/dt, dP_B/dt) in Pa/s, before the cavitation floor is applied."""
    return rates_from_flows(chamber_flows(state, inputs, params), inputs.rod_position, params)


def derivatives(state: HydraulicState, inputs: HydraulicInputs, params: HydraulicParams) -> HydraulicState:
    """Time derivative of the hydraulic state (continuous ODE, used for linearization and checks)."""
    u = spool_command(inputs.current, params)
    w, z = params.spool_bandwidth, params.spool_damping
    if params.spool_order == 1:
        d_spool, d_rate = w * (u - state.spool), np.zeros_like(state.spool)
    else:
        d_spool, d_rate = state.spool_rate, w * w * (u - state.spool) - 2.0 * z * w * state.spool_rate
    dp_a, dp_b = pressure_rates(state, inputs, params)
    floor = params.cavitation_floor
    dp_a = np.where((state.p_a <= floor) & (dp_a < 0), 0.0, dp_a)
    dp_b = np.where((state.p_b <= floor) & (dp_b < 0), 0.0, dp_b)
    return HydraulicState(d_spool, d_rate, dp_a, dp_b)


def rod_force(state: HydraulicState, rod_velocity, params: HydraulicParams):
    """Net force on the rod, N (positive extends): pressure force minus viscous and Coulomb friction."""
    return piston_force(state.p_a, state.p_b, rod_velocity, params)


@jitable
def stribeck_friction(velocity, coulomb, breakaway_ratio, stribeck_velocity, coulomb_velocity):
    """A Stribeck friction curve F(v) (opposing v) and its slope dF/dv, for any velocity unit.

    F(v) = F_c [1 + (r_s - 1) exp(-(v / v_s)^2)] tanh(v / v_c): r_s F_c at the break-loose, falling to
    the Coulomb F_c as |v| passes v_s; the sign of v regularized over v_c (below it a stuck contact
    creeps: it moves at about v_c F / F_s under a force F < F_s)."""
    x = velocity / stribeck_velocity
    level = coulomb * (1.0 + (breakaway_ratio - 1.0) * exp(-x * x))
    th = tanh(velocity / coulomb_velocity)
    d_level = -2.0 * x / stribeck_velocity * (level - coulomb)
    return level * th, level * (1.0 - th * th) / coulomb_velocity + d_level * th


def seal_friction(rod_velocity, params: HydraulicParams):
    """The seal's Stribeck friction F_f(v) (N, opposing v) and its slope dF_f/dv (N s/m), with
    F_s = r_s F_c (`stribeck_friction`).  F_c = 0 switches the seal friction off."""
    p = params
    return stribeck_friction(rod_velocity, p.coulomb_friction, p.breakaway_ratio, p.stribeck_velocity,
                             p.coulomb_velocity)


@jitable
def pressure_force(p_a, p_b, rod_velocity, area, viscous_friction):
    """A_p (P_A - P_B) - B_v v, N: the rod force before the seal friction."""
    return area * (p_a - p_b) - viscous_friction * rod_velocity


def piston_force(p_a, p_b, rod_velocity, params: HydraulicParams):
    """`rod_force` on bare arrays: A_p (P_A - P_B) - B_v v - F_f(v), N."""
    return (pressure_force(p_a, p_b, rod_velocity, params.piston_area, params.viscous_friction)
            - seal_friction(rod_velocity, params)[0])


def rest_pressure(params: HydraulicParams, supply_pressure: float | None = None) -> float:
    """Chamber pressure at rest (spool centred, rod still), Pa: the clearance flows balance the
    external leakage, G (P_s - p) - G (p - P_T) - C_ext p = 0; (P_s + P_T)/2 without external leakage."""
    p_s = params.supply_pressure if supply_pressure is None else supply_pressure
    g = params.edge_leakage
    if g == 0.0:
        return 0.5 * (p_s + params.return_pressure)
    return max(g * (p_s + params.return_pressure) / (2.0 * g + params.external_leakage), params.cavitation_floor)


def rest_state(params: HydraulicParams, n: int = 1, supply_pressure: float | None = None) -> HydraulicState:
    """Spool centred, both chambers at the rest pressure (about half supply)."""
    p_mid = np.full(n, rest_pressure(params, supply_pressure))
    return HydraulicState(np.zeros(n), np.zeros(n), p_mid, p_mid.copy())


class Stepper:
    """Advances the hydraulic state over a fixed physics step dt.

    Scheme: the spool is updated exactly for the held current (SpoolIntegrator); the pressures by
    explicit Euler with the rod position and velocity that MuJoCo has just produced for the end of
    the step.  With the rod force computed from the pressures at the start of the step, the pair
    (mechanics, pressures) is a symplectic-Euler split of the oil-column oscillator: it is stable
    while omega dt < 2 for the fastest rod mode (see sim.cosim for the figure at the default step),
    and the orifice and leakage terms only add damping.
    """

    def __init__(self, params: HydraulicParams, dt: float):
        self.params, self.dt = params, dt
        self._spool = SpoolIntegrator(params, dt)
        self._splits: dict[float, tuple[SpoolIntegrator, SpoolIntegrator]] = {}

    def step(self, state: HydraulicState, inputs: HydraulicInputs) -> HydraulicState:
        """One step of a state record with its inputs (the current held over the step)."""
        return HydraulicState(*self.advance(state.spool, state.spool_rate, state.p_a, state.p_b, inputs.current,
                                            inputs.rod_position, inputs.rod_velocity, inputs.supply_pressure))

    def advance(self, spool, spool_rate, p_a, p_b, current, rod_position, rod_velocity, supply_pressure,
                switch: tuple[float, np.ndarray] | None = None):
        """`step` on bare arrays (the co-simulation's inner loop): returns (spool, spool_rate, p_a, p_b).

        switch = (tau, current_after): the coil current changes from `current` to `current_after` at tau
        (s) into this step (a computation delay that is not a whole number of steps); the spool is then
        updated exactly over both parts, each with its held current."""
        p = self.params
        if switch is None:
            spool, spool_rate = self._spool.step(spool, spool_rate, spool_command(current, p))
        else:
            first, second = self._split(switch[0])
            spool, spool_rate = first.step(spool, spool_rate, spool_command(current, p))
            spool, spool_rate = second.step(spool, spool_rate, spool_command(switch[1], p))
        flows = flow_terms(spool, p_a, p_b, rod_velocity, supply_pressure, p)
        dp_a, dp_b = rates_from_flows(flows, rod_position, p)
        new_a = euler_with_floor(p_a, self.dt, dp_a, p.cavitation_floor)
        new_b = euler_with_floor(p_b, self.dt, dp_b, p.cavitation_floor)
        return spool, spool_rate, new_a, new_b

    def _split(self, tau: float) -> tuple[SpoolIntegrator, SpoolIntegrator]:
        """Exact spool updates over [0, tau) and [tau, dt) of a step (cached per tau)."""
        if tau not in self._splits:
            if not 0.0 < tau < self.dt:
                raise ValueError(f"spool switch: expected 0 < tau < dt = {self.dt} s, got {tau!r}")
            self._splits[tau] = (SpoolIntegrator(self.params, tau), SpoolIntegrator(self.params, self.dt - tau))
        return self._splits[tau]


def holding_state(params: HydraulicParams, load_force: float, supply_pressure: float | None = None):
    """Rest point holding a static rod force (N, positive extends): (HydraulicState, coil current A).

    Solves, at zero rod velocity, A_p (P_A - P_B) = F and zero net flow into each chamber (metering
    edge + clearance + leakage) for the spool opening x and the two pressures (Pa).  supply_pressure
    (Pa) defaults to the nominal one.

    Method, one bracketed root (no starting guess, it cannot fail to converge): the unknown is P_A,
    and P_B = P_A - F / A_p makes the force balance exact.  Once the sign of x is known each
    chamber's flow balance is linear in x, and that sign is the sign of the flow the valve must make
    up, which the other paths fix.  Into A the valve must deliver
        D_A = C_int (P_A - P_B) + C_ext P_A - G (P_s + P_T - 2 P_A),   x_A = D_A / (K_v f(e_A)),
        D_B = C_int (P_A - P_B) - C_ext P_B + G (P_s + P_T - 2 P_B),   x_B = D_B / (K_v f(e_B)),
    and must take D_B from B, through the edge the sign selects: e_A = P_s - P_A if D_A >= 0 (P->A
    open) else P_A - P_T, e_B = P_B - P_T if D_B >= 0 else P_s - P_B (f: valve.orifice_flow per unit
    K_v x, odd and strictly increasing).  On the bracket where both chambers lie in [P_T, P_s] the
    drops are >= 0.  There x_A is strictly increasing in P_A: D_A grows with slope 2 G + C_ext
    (non-negative; a D_A that is zero throughout is the case treated below), and where D_A >= 0 its
    edge drop P_s - P_A shrinks, where D_A < 0 the drop P_A - P_T grows while |D_A| shrinks.  Likewise x_B is
    strictly decreasing in P_B.  So r(P_A) = atan(x_A) - atan(x_B) (atan2, which gives +-pi/2 where
    a drop is zero, no division) is bounded, continuous and strictly increasing.  If G (P_s - P_T) >
    C_ext P_T (any real valve: 2000x at the defaults) the flow to make up at the ends of the bracket
    forces r < 0 at the low end and r > 0 at the high one, so brentq converges to the one root (its
    bisection safeguard bounds the steps); under the same condition no holding state lies outside
    the bracket (there a chamber gains, or loses, oil through every path).

    Raises HoldingStateError (one line) if |F| >= A_p (P_s - P_T), if there is no root (no edge
    leakage to define the pressures), or if the spool it needs is beyond its stops (|x| > 1).  With no
    leakage paths at all (G = C_ext = 0 and no cross-piston flow) the pressures are undetermined; the
    spool is then centred and they straddle (P_s + P_T) / 2.
    """
    from scipy.optimize import brentq

    p_s = params.supply_pressure if supply_pressure is None else float(supply_pressure)
    p_t = params.return_pressure
    area, load_force = params.piston_area, float(load_force)
    dp = load_force / area
    k_v, p_tr = params.orifice_coefficient, params.transition_pressure
    g, c_int, c_ext = params.edge_leakage, params.internal_leakage, params.external_leakage

    def fail(why: str) -> HoldingStateError:
        return HoldingStateError(f"holding state: expected a rod force the valve can hold at {p_s:.4g} Pa supply, "
                                 f"got {load_force:.6g} N ({why})")

    span = p_s - p_t
    if not (math.isfinite(dp) and math.isfinite(p_s) and abs(dp) < span):
        raise fail(f"|F| must be below A_p (P_s - P_T) = {area * max(span, 0.0):.6g} N")
    if g == 0.0 and c_ext == 0.0 and c_int * dp == 0.0:  # no flow to replace: x = 0, pressures free
        p_m = 0.5 * (p_s + p_t)
        return _hold(0.0, p_m + 0.5 * dp, p_m - 0.5 * dp), 0.0

    def edge(d):  # f(d) = d / (d^2 + p_tr^2)^(1/4), the regularised orifice law over K_v x (valve.orifice_flow)
        return d / math.sqrt(math.sqrt(d * d + p_tr * p_tr))

    def demand_a(p_a):  # D_A (m^3/s) and K_v f(e_A) of the edge that delivers it
        need = c_int * dp + c_ext * p_a - g * (p_s + p_t - 2.0 * p_a)
        return need, k_v * edge(p_s - p_a if need >= 0.0 else p_a - p_t)

    def demand_b(p_b):  # D_B (m^3/s, > 0: out of B) and K_v f(e_B)
        need = c_int * dp - c_ext * p_b + g * (p_s + p_t - 2.0 * p_b)
        return need, k_v * edge(p_b - p_t if need >= 0.0 else p_s - p_b)

    def residual(p_a):  # atan(x_A) - atan(x_B): strictly increasing in P_A on the bracket
        return math.atan2(*demand_a(p_a)) - math.atan2(*demand_b(p_a - dp))

    lo, hi = p_t + max(dp, 0.0), p_s + min(dp, 0.0)  # both chambers within [P_T, P_s]
    r_lo, r_hi = residual(lo), residual(hi)
    if r_lo > 0.0 or r_hi < 0.0:
        raise fail("no pressure between return and supply balances the chamber flows")
    p_a = brentq(residual, lo, hi, xtol=1e-9, rtol=4.0 * np.finfo(float).eps, maxiter=200)
    need, gain = demand_a(p_a)
    spool = need / gain if gain > 0.0 else math.copysign(math.inf, need)
    if not abs(spool) <= 1.0:
        raise fail(f"it needs the spool at {spool:.4g}, beyond its stops at +-1")
    return _hold(spool, p_a, p_a - dp), spool * params.rated_current


def _hold(spool: float, p_a: float, p_b: float) -> HydraulicState:
    """HydraulicState of one instance at rest (spool rate zero)."""
    return HydraulicState(np.array([spool]), np.zeros(1), np.array([p_a]), np.array([p_b]))
