"""Four-way servo-valve: spool dynamics from coil current and metering-edge flows.

Metering edges follow the turbulent orifice law Q = K_v x sqrt(|dp|) sign(dp), regularised below
the transition pressure so that dQ/d(dp) stays finite at dp = 0:
    q(x, dp) = K_v x dp / (dp^2 + p_tr^2)^(1/4).
The spool is critically lapped; each edge also passes a laminar clearance flow G dp (the null
leakage), so at rest the chamber pressures settle at (P_s + P_T)/2 and are well defined.

An optional check valve in the supply line (`supply_check_valve`) lets oil into the valve's pressure
port only: when the supply collapses below a loaded chamber, the port is cut off and floats at the
pressure where no oil leaves it (`supply_port_pressure`), instead of the chamber emptying into the line.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from engine_gimbal.jitable import clip, jitable, where

from .params import HydraulicParams

PORT_ITERATIONS = 64  # bisection halvings of the floating port pressure: below 1e-12 of the bracket


@jitable
def orifice_flow(k_v: float, opening, dp, p_transition: float):
    """Regularised turbulent orifice flow, m^3/s, for an opening (dimensionless) and dp in Pa."""
    return k_v * opening * dp / np.sqrt(np.sqrt(dp * dp + p_transition * p_transition))


@jitable
def port_flow(spool, p_a, p_b, p_port, k_v, p_tr, g):
    """Flow out of the pressure port into the chambers, m^3/s: the open P-edge and both clearances."""
    p_open = where(spool >= 0.0, p_a, p_b)
    return orifice_flow(k_v, abs(spool), p_port - p_open, p_tr) + g * (2.0 * p_port - p_a - p_b)


@jitable
def floating_port_pressure(spool, p_a, p_b, p_supply, k_v, p_tr, g, iterations):
    """The closed check valve's port pressure, Pa: the root of `port_flow` between the supply and the
    higher chamber, by `iterations` halvings (for instances whose port flow at the supply is < 0)."""
    lo, hi = p_supply, np.maximum(p_a, p_b)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        below = port_flow(spool, p_a, p_b, mid, k_v, p_tr, g) < 0.0
        lo, hi = where(below, mid, lo), where(below, hi, mid)
    return 0.5 * (lo + hi)


def supply_port_pressure(spool, p_a, p_b, p_supply, params: HydraulicParams, iterations: int = PORT_ITERATIONS):
    """Pressure at the valve's pressure port behind a supply check valve, Pa.

    The supply's own pressure while oil flows from the line into the valve; when it would flow back
    (a chamber above a collapsing supply), the check valve closes and the port floats at the pressure p
    where the flow out of it into the chambers is zero -- increasing in p, so the root between the
    supply and the higher chamber is found by bisection (64 halvings: below 1e-12 of the bracket)."""
    k_v, p_tr, g = params.orifice_coefficient, params.transition_pressure, params.edge_leakage
    p_supply = np.broadcast_to(np.asarray(p_supply, dtype=float), np.shape(spool))
    closed = port_flow(spool, p_a, p_b, p_supply, k_v, p_tr, g) < 0.0
    if not np.any(closed):
        return p_supply
    out = p_supply.copy()
    out[closed] = floating_port_pressure(spool[closed], p_a[closed], p_b[closed], p_supply[closed].copy(), k_v, p_tr,
                                         g, iterations)
    return out


@jitable
def valve_flows(spool, p_a, p_b, p_port, k_v, p_tr, g, p_t):
    """(Q_A, Q_B), m^3/s: the metering edges and clearances at pressure-port pressure p_port."""
    forward = spool >= 0.0
    dp_a = where(forward, p_port - p_a, p_a - p_t)
    dp_b = where(forward, p_b - p_t, p_port - p_b)
    clearance = p_port + p_t
    q_a = orifice_flow(k_v, spool, dp_a, p_tr) + g * (clearance - 2.0 * p_a)
    q_b = -orifice_flow(k_v, spool, dp_b, p_tr) + g * (clearance - 2.0 * p_b)
    return q_a, q_b


def chamber_valve_flows(spool, p_a, p_b, p_supply, params: HydraulicParams):
    """Flows from the valve into chambers A and B, m^3/s (negative: out of the chamber).

    spool > 0 opens P->A and B->T, spool < 0 opens P->B and A->T (critically lapped), so each
    chamber sees one metering edge at a time: Q_A = K_v x f(dp_A), Q_B = -K_v x f(dp_B) with the drop
    across whichever edge is open, plus the clearance flows G (P_s - p) - G (p - P_T) of both edges.
    With a supply check valve P_s is the pressure port's (`supply_port_pressure`).
    """
    if params.supply_check_valve:
        p_supply = supply_port_pressure(np.atleast_1d(spool), np.atleast_1d(p_a), np.atleast_1d(p_b), p_supply, params)
    return valve_flows(spool, p_a, p_b, p_supply, params.orifice_coefficient, params.transition_pressure,
                       params.edge_leakage, params.return_pressure)


@jitable
def spool_command_of(current, rated_current):
    """Commanded spool opening in [-1, 1] from coil current (A) and the rated current (A)."""
    return clip(current / rated_current, -1.0, 1.0)


def spool_command(current, params: HydraulicParams):
    """Commanded spool opening in [-1, 1] from coil current (A); the torque motor saturates."""
    return spool_command_of(current, params.rated_current)


@jitable
def spool_first_order(spool, command, phi00, gamma0):
    """The first-order spool's exact update over a step for a held command, then the stops."""
    return clip(phi00 * spool + gamma0 * command, -1.0, 1.0)


@jitable
def spool_second_order(spool, spool_rate, command, p00, p01, p10, p11, g0, g1):
    """The second-order spool's exact update (spool, rate) over a step for a held command, then the
    stops (the rate zeroed on a stop)."""
    x = p00 * spool + p01 * spool_rate + g0 * command
    r = p10 * spool + p11 * spool_rate + g1 * command
    at_stop = abs(x) >= 1.0
    return clip(x, -1.0, 1.0), where(at_stop, 0.0, r)


class SpoolIntegrator:
    """Exact zero-order-hold update of the linear spool dynamics over a fixed step, then the stops.

    First order:  x' = w_v (u - x).          Second order:  x'' = w_n^2 (u - x) - 2 zeta w_n x'.
    The transition matrix is precomputed with expm, so the update is exact for a held command and
    unconditionally stable; the spool is then clipped to its stops (|x| <= 1) with its rate zeroed there.
    """

    def __init__(self, params: HydraulicParams, dt: float):
        w, z = params.spool_bandwidth, params.spool_damping
        if params.spool_order == 1:
            a = np.array([[-w, 0.0], [0.0, 0.0]])
            b = np.array([w, 0.0])
        else:
            a = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
            b = np.array([0.0, w * w])
        big = np.zeros((3, 3))
        big[:2, :2], big[:2, 2] = a * dt, b * dt
        phi = expm(big)
        self._phi, self._gamma = phi[:2, :2], phi[:2, 2]
        self._first_order = params.spool_order == 1
        self._phi00, self._gamma0 = float(phi[0, 0]), float(phi[0, 2])
        # (phi00, phi01, phi10, phi11, gamma0, gamma1): what the compiled kernel is given
        self.coefficients = tuple(float(c) for c in (*self._phi.ravel(), *self._gamma))

    def step(self, spool, spool_rate, command):
        if self._first_order:  # x' = w (u - x): the rate state stays zero
            return spool_first_order(spool, command, self._phi00, self._gamma0), spool_rate
        return spool_second_order(spool, spool_rate, command, *self.coefficients)
