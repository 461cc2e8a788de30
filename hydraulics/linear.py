"""Linearization of the hydraulic actuator at an operating point.

The Jacobians are central differences of `derivatives` itself, so the linear model cannot drift
away from the ODE.  The smoothed Coulomb friction is left out of the linear rod force: its slope
F_c / v_c at v = 0 describes motions far smaller than v_c, not the test sines; at an amplitude its
describing function (`describing.seal_friction`) is the linear coefficient, which the caller adds.
The valve's part of the Jacobian is kept apart as load-flow coefficients (`HydraulicLinearization.valve`
and where they sit), so that the same linearization can be taken at an amplitude: `a_at` with the
valve's describing function (`describing.valve`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .actuator import derivatives, rest_state
from .describing import ValveGains
from .params import HydraulicParams
from .state import HydraulicInputs, HydraulicState
from .valve import chamber_valve_flows

INPUT_NAMES = ("current", "rod_position", "rod_velocity")


@dataclass(frozen=True)
class NullPointCoefficients:
    """Linear valve coefficients at the centred spool, load flow Q_L = (Q_A - Q_B)/2 vs P_L = P_A - P_B."""

    flow_gain: float  # K_q, m^3/s per unit spool opening
    flow_gain_per_current: float  # K_qi = K_q / i_rated, m^3/(s A)
    flow_pressure: float  # K_c = -dQ_L/dP_L, m^3/(s Pa)
    null_leakage: float  # supply-to-return flow at null, m^3/s
    oil_column_stiffness: float  # K_h = beta A_p^2 (1/V_A + 1/V_B) at mid-stroke, N/m


def null_point_coefficients(params: HydraulicParams, supply_pressure: float | None = None) -> NullPointCoefficients:
    """Null-point flow gain and flow-pressure coefficient of the valve, from the flow law itself."""
    p_s = params.supply_pressure if supply_pressure is None else supply_pressure
    rest = rest_state(params, 1, p_s)
    p_m = rest.p_a
    ps = np.array([p_s])
    eps_x, eps_p = 1e-6, 1e-3 * p_s

    def load_flow(x, p_a, p_b):
        q_a, q_b = chamber_valve_flows(np.array([x]), p_a, p_b, ps, params)
        return float((q_a - q_b)[0] / 2.0)

    k_q = (load_flow(eps_x, p_m, p_m) - load_flow(-eps_x, p_m, p_m)) / (2 * eps_x)
    k_c = -(load_flow(0.0, p_m + eps_p / 2, p_m - eps_p / 2) - load_flow(0.0, p_m - eps_p / 2, p_m + eps_p / 2)) / (2 * eps_p)
    g = params.edge_leakage
    leak = 2.0 * g * (p_s - params.return_pressure) / 2.0  # two clearance paths P->A->T and P->B->T
    return NullPointCoefficients(k_q, k_q / params.rated_current, k_c, leak, params.oil_column_stiffness(0.0))


@dataclass(frozen=True)
class HydraulicLinearization:
    """x' = A x + B u about the operating point; F = F_x x + F_u u (rod force, N).

    State names follow `state_names` (spool_rate only for a second-order spool); input names are
    INPUT_NAMES (current A, rod position m, rod velocity m/s).
    """

    state_names: tuple[str, ...]
    a: np.ndarray
    b: np.ndarray
    force_state: np.ndarray
    force_input: np.ndarray
    valve: ValveGains  # the load-flow coefficients the valve contributes to `a` here (symmetric means of its slopes)
    d_a_flow_gain: np.ndarray  # da/dK_q: the valve's flow gain into each chamber, beta/V per m^3/s
    d_a_flow_pressure: np.ndarray  # da/dK_c: each chamber's own pressure, -2 beta/V per m^3/(s Pa)

    def a_at(self, valve: ValveGains) -> np.ndarray:
        """`a` with the valve's load-flow coefficients replaced by `valve` (floats): the hydraulics
        linearized at an amplitude (hydraulics.describing.valve); `valve` = self.valve gives `a`."""
        return (self.a + (valve.flow_gain - self.valve.flow_gain) * self.d_a_flow_gain
                + (valve.flow_pressure - self.valve.flow_pressure) * self.d_a_flow_pressure)


def _central_diff(f, x0: dict, names, scale: dict) -> np.ndarray:
    """Jacobian of f (dict of named values -> 1-D array) at x0, one column per name in `names`:
    (f(x0 + h e_n) - f(x0 - h e_n)) / (2 h), the step h = scale[n] in the units of n."""
    cols = []
    for n in names:
        hi, lo = dict(x0), dict(x0)
        hi[n] += scale[n]
        lo[n] -= scale[n]
        cols.append((f(hi) - f(lo)) / (2 * scale[n]))
    return np.column_stack(cols)


def linearize(params: HydraulicParams, state: HydraulicState | None = None,
              inputs: HydraulicInputs | None = None) -> HydraulicLinearization:
    """Linearize the chamber ODE (default: the rest point at nominal supply, rod at mid-stroke)."""
    state = rest_state(params, 1) if state is None else state
    if inputs is None:
        inputs = HydraulicInputs(np.zeros(1), np.zeros(1), np.zeros(1), np.array([params.supply_pressure]))
    names = ("spool", "p_a", "p_b") if params.spool_order == 1 else HydraulicState.NAMES
    x0 = {n: float(np.asarray(getattr(state, n))[0]) for n in HydraulicState.NAMES}
    u0 = {n: float(np.asarray(getattr(inputs, n))[0]) for n in INPUT_NAMES}
    # The spool step spans the null (|spool| at a holding point is ~1e-5): the metering edges switch
    # there, and the two sides' slopes differ by ~1 % when P_A != P_B, so this gives their average,
    # which is what a small sine through null sees.
    scale = {"spool": 1e-3, "spool_rate": 1e-3, "p_a": 1e2, "p_b": 1e2,
             "current": 1e-6 * params.rated_current, "rod_position": 1e-7, "rod_velocity": 1e-6}

    def f(xd, ud):
        st = HydraulicState(*(np.array([xd[n]]) for n in HydraulicState.NAMES))
        inp = HydraulicInputs(np.array([ud["current"]]), np.array([ud["rod_position"]]),
                              np.array([ud["rod_velocity"]]), np.asarray(inputs.supply_pressure, float).reshape(1))
        d = derivatives(st, inp, params)
        return np.array([float(getattr(d, n)[0]) for n in names])

    a = _central_diff(lambda xd: f(xd, u0), x0, names, scale)
    b = _central_diff(lambda ud: f(x0, ud), u0, INPUT_NAMES, scale)
    force_state = np.array([params.piston_area if n == "p_a" else -params.piston_area if n == "p_b" else 0.0
                            for n in names])
    force_input = np.array([0.0, 0.0, -params.viscous_friction])
    # the valve's own slopes (the same steps), as load-flow coefficients, and where they sit in `a`
    supply = float(np.asarray(inputs.supply_pressure, float).reshape(1)[0])

    def flows(xd):
        q_a, q_b = chamber_valve_flows(np.array([xd["spool"]]), np.array([xd["p_a"]]), np.array([xd["p_b"]]),
                                       supply, params)
        return np.array([q_a[0], q_b[0]])

    dq = _central_diff(flows, x0, ("spool", "p_a", "p_b"), scale)  # rows Q_A, Q_B; columns spool, p_a, p_b
    null = ValveGains(0.5 * (dq[0, 0] - dq[1, 0]), -0.25 * (dq[0, 1] + dq[1, 2]))
    v_a, v_b = params.chamber_volumes(u0["rod_position"])
    k_a, k_b = params.bulk_modulus / v_a, params.bulk_modulus / v_b
    i_x, i_a, i_b = names.index("spool"), names.index("p_a"), names.index("p_b")
    d_gain, d_pressure = np.zeros_like(a), np.zeros_like(a)
    d_gain[i_a, i_x], d_gain[i_b, i_x] = k_a, -k_b
    d_pressure[i_a, i_a], d_pressure[i_b, i_b] = -2.0 * k_a, -2.0 * k_b
    return HydraulicLinearization(names, a, b, force_state, force_input, null, d_gain, d_pressure)
