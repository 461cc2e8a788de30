"""Four-way servo-valve: spool dynamics from coil current and metering-edge flows.

Metering edges follow the turbulent orifice law Q = K_v x sqrt(|dp|) sign(dp), regularised below
the transition pressure so that dQ/d(dp) stays finite at dp = 0:
    q(x, dp) = K_v x dp / (dp^2 + p_tr^2)^(1/4).
The spool is critically lapped; each edge also passes a laminar clearance flow G dp (the null
leakage), so at rest the chamber pressures settle at (P_s + P_T)/2 and are well defined.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from hydraulics.params import HydraulicParams


def orifice_flow(k_v: float, opening, dp, p_transition: float):
    """Regularised turbulent orifice flow, m^3/s, for opening >= 0 (dimensionless) and dp in Pa."""
    return k_v * opening * dp / np.sqrt(np.sqrt(dp * dp + p_transition * p_transition))


def chamber_valve_flows(spool, p_a, p_b, p_supply, params: HydraulicParams):
    """Flows from the valve into chambers A and B, m^3/s (negative: out of the chamber)."""
    k_v, p_tr, g = params.orifice_coefficient, params.transition_pressure, params.edge_leakage
    p_t = params.return_pressure
    open_pa = np.maximum(spool, 0.0)  # P->A and B->T open for spool > 0
    open_pb = np.maximum(-spool, 0.0)  # P->B and A->T open for spool < 0
    q_a = (orifice_flow(k_v, open_pa, p_supply - p_a, p_tr) - orifice_flow(k_v, open_pb, p_a - p_t, p_tr)
           + g * (p_supply - p_a) - g * (p_a - p_t))
    q_b = (orifice_flow(k_v, open_pb, p_supply - p_b, p_tr) - orifice_flow(k_v, open_pa, p_b - p_t, p_tr)
           + g * (p_supply - p_b) - g * (p_b - p_t))
    return q_a, q_b


def spool_command(current, params: HydraulicParams):
    """Commanded spool opening in [-1, 1] from coil current (A); the torque motor saturates."""
    return np.clip(current / params.rated_current, -1.0, 1.0)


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

    def step(self, spool, spool_rate, command):
        (p00, p01), (p10, p11) = self._phi
        g0, g1 = self._gamma
        x = p00 * spool + p01 * spool_rate + g0 * command
        r = p10 * spool + p11 * spool_rate + g1 * command
        at_stop = np.abs(x) >= 1.0
        return np.clip(x, -1.0, 1.0), np.where(at_stop, 0.0, r)
