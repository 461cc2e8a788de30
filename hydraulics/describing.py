"""Describing functions of the actuator's amplitude-dependent elements: what each one does to the first
harmonic of a sine, as a function of the sine's amplitude.

* `saturation`, `current_saturation`: the torque motor's current limit (the spool command is clipped
  at the rated current) -- a gain <= 1;
* `friction`, `seal_friction`: a Stribeck friction law F(v) driven by a velocity sine -- the viscous
  coefficient that dissipates the same energy per cycle (force over velocity), real because the law is
  odd and memoryless;
* `valve`: the orifice law with a spool sine and a load-pressure sine at a phase to it (two inputs at one
  frequency) -- the load-flow coefficients K_q and K_c of Q_L = K_q x - K_c P_L that give the flow's first
  harmonic.

Amplitudes are of first harmonics (the peak of the fundamental), SI units.  The friction and valve laws
are the actuator's own functions (`actuator.stribeck_friction`, `valve.chamber_valve_flows`), integrated
over the cycle by Gauss-Legendre quadrature on the intervals where they are smooth; the saturation has
its closed form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .actuator import stribeck_friction
from .params import HydraulicParams
from .valve import chamber_valve_flows

_NODES = 48  # Gauss-Legendre nodes per smooth interval: the integrands are analytic there, so this is exact to ~1e-12
_GL_X, _GL_W = np.polynomial.legendre.leggauss(_NODES)
_SPLIT = 8.0  # the friction's quarter period splits where |v| reaches this many of its transition velocities
VALVE_REGULARIZATION = 1e-2  # weight of the valve's K_c prior where spool and load pressure are nearly in phase


def _gauss(lo, hi):
    """Nodes (..., n) and weights (..., n) of Gauss-Legendre quadrature on [lo, hi] (arrays broadcast)."""
    lo, hi = np.asarray(lo, float)[..., None], np.asarray(hi, float)[..., None]
    half = 0.5 * (hi - lo)
    return lo + half * (_GL_X + 1.0), half * _GL_W


def saturation(amplitude, limit: float):
    """Gain (<= 1, dimensionless) of a symmetric saturation y = clip(x, -limit, limit) driven by a sine of
    `amplitude` (same unit as `limit`): 1 below the limit, (2/pi) [asin(1/u) + sqrt(1 - 1/u^2) / u] with
    u = amplitude / limit above it."""
    u = np.maximum(np.asarray(amplitude, float) / limit, 1.0)
    return (2.0 / np.pi) * (np.arcsin(1.0 / u) + np.sqrt(1.0 - 1.0 / u**2) / u)


def current_saturation(amplitude_a, params: HydraulicParams):
    """Gain of the torque motor's current limit (the spool command saturates at the rated current) for a
    current sine of `amplitude_a` (A)."""
    return saturation(amplitude_a, params.rated_current)


def friction(velocity_amplitude, coulomb: float, breakaway_ratio: float, stribeck_velocity: float,
             coulomb_velocity: float):
    """Equivalent viscous coefficient (force per unit velocity) of the Stribeck law F(v) of
    `actuator.stribeck_friction` driven by v = V sin(omega t):

        c(V) = (1 / (pi V)) integral_0^2pi F(V sin theta) sin theta d theta,

    the coefficient whose force F_1 = c V is the law's first harmonic (it dissipates the same energy per
    cycle).  Units follow the law's: N s/m for a seal in m/s, N m s for a bearing in rad/s.  Limits: the
    Coulomb 4 F_c / (pi V) for V far above the transition velocities (4 r_s F_c / (pi V) while V is below
    the Stribeck velocity), the law's slope r_s F_c / v_c for V far below v_c.  V = 0 gives that slope."""
    v = np.atleast_1d(np.asarray(velocity_amplitude, float))
    if coulomb == 0.0:
        return np.zeros_like(v) if np.ndim(velocity_amplitude) else 0.0
    tiny = v <= 1e-12 * coulomb_velocity
    vv = np.where(tiny, 1.0, v)
    # the quarter period [0, pi/2] splits where V sin(theta) passes the transitions (tanh and Stribeck)
    split = np.arcsin(np.minimum(1.0, _SPLIT * max(coulomb_velocity, stribeck_velocity) / vv))
    total = np.zeros_like(vv)
    for lo, hi in ((np.zeros_like(vv), split), (split, np.full_like(vv, 0.5 * np.pi))):
        theta, w = _gauss(lo, hi)
        force, _ = stribeck_friction(vv[:, None] * np.sin(theta), coulomb, breakaway_ratio, stribeck_velocity,
                                     coulomb_velocity)
        total += np.sum(w * force * np.sin(theta), axis=-1)
    out = np.where(tiny, breakaway_ratio * coulomb / coulomb_velocity, 4.0 * total / (np.pi * vv))
    return out if np.ndim(velocity_amplitude) else float(out[0])


def seal_friction(velocity_amplitude_m_s, params: HydraulicParams):
    """`friction` of the rod seal (N s/m) for a rod-velocity sine of amplitude V (m/s)."""
    return friction(velocity_amplitude_m_s, params.coulomb_friction, params.breakaway_ratio, params.stribeck_velocity,
                    params.coulomb_velocity)


@dataclass(frozen=True)
class ValveGains:
    """Load-flow coefficients of the valve, Q_L = (Q_A - Q_B) / 2 = K_q x - K_c P_L: flow_gain K_q in
    m^3/s per unit spool opening, flow_pressure K_c in m^3/(s Pa) (each chamber then sees -2 K_c per Pa of
    its own pressure).  Floats or arrays of one shape."""

    flow_gain: np.ndarray | float
    flow_pressure: np.ndarray | float


def _load_flow(spool, p_l, p_a, p_b, supply, params: HydraulicParams):
    """Q_L (m^3/s) with the chambers at p_a + P_L / 2 and p_b - P_L / 2 (the mean pressures stay)."""
    q_a, q_b = chamber_valve_flows(spool, p_a + 0.5 * p_l, p_b - 0.5 * p_l, supply, params)
    return 0.5 * (q_a - q_b)


def valve(spool_amplitude, load_pressure_amplitude_pa, phase_rad, params: HydraulicParams, p_a: float, p_b: float,
          supply_pressure: float | None = None) -> ValveGains:
    """The valve linearized at two sines of one frequency: spool x = X sin(theta) and load pressure
    P_L = P sin(theta + phi) about the chamber pressures p_a, p_b (Pa; the rest point), supply P_s (Pa,
    default the nominal).

    The first harmonic Q_1 of the valve's load flow (`valve.chamber_valve_flows`: the orifice law at each
    metering edge and the clearance flows) is integrated over the cycle; the real K_q, K_c of
    Q_1 = K_q X - K_c P e^{j phi} follow from its two components.  Where spool and load pressure are
    nearly in phase (|sin phi| small) the two are not separable from one harmonic; a weight
    VALVE_REGULARIZATION then pulls K_c towards the cycle's mean slope -dQ_L/dP_L, so the result stays
    continuous (well-separated cases move by less than 1e-4).  X is capped at 1 (the spool's stops).
    Arrays broadcast; P = 0 or X = 0 give the mean slopes."""
    p_s = params.supply_pressure if supply_pressure is None else supply_pressure
    x_amp, p_amp, phi = np.broadcast_arrays(np.minimum(np.asarray(spool_amplitude, float), 1.0),
                                            np.asarray(load_pressure_amplitude_pa, float), np.asarray(phase_rad, float))
    shape = x_amp.shape
    x_amp, p_amp, phi = (np.atleast_1d(a).ravel() for a in (x_amp, p_amp, phi))
    xs = np.maximum(x_amp, 1e-9)  # a vanishing spool sine: the limit of its small-amplitude gain
    q1 = np.zeros(xs.shape, complex)
    slope = np.zeros(xs.shape)
    dp = 1e-4 * p_s
    for lo in (0.0, np.pi):  # the spool's sign is constant on each half period: the orifice law is smooth there
        theta, w = _gauss(np.full(xs.shape, lo), np.full(xs.shape, lo + np.pi))
        x = xs[:, None] * np.sin(theta)
        p_l = p_amp[:, None] * np.sin(theta + phi[:, None])
        q = _load_flow(x, p_l, p_a, p_b, p_s, params)
        q1 += np.sum(w * q * np.exp(-1j * theta), axis=-1) * (1j / np.pi)  # phasor of the sine: Q = Im(Q_1 e^{j theta})
        slope += -np.sum(w * (_load_flow(x, p_l + dp, p_a, p_b, p_s, params)
                              - _load_flow(x, p_l - dp, p_a, p_b, p_s, params)), axis=-1) / (2 * dp) / (2 * np.pi)
    # least squares on [Re, Im] of K_q X - K_c P e^{j phi} - Q_1 and eps P (K_c - slope)
    eps = VALVE_REGULARIZATION
    c, s = np.cos(phi), np.sin(phi)
    a11 = xs * xs
    a12 = -xs * p_amp * c
    a22 = p_amp**2 * (c * c + s * s + eps * eps)
    r1 = xs * q1.real
    r2 = -p_amp * c * q1.real - p_amp * s * q1.imag + eps * eps * p_amp**2 * slope
    det = a11 * a22 - a12 * a12
    solvable = det > 1e-30 * a11 * np.maximum(a22, 1e-300)
    k_c = np.where(solvable, (a11 * r2 - a12 * r1) / np.where(solvable, det, 1.0), slope)
    k_q = (q1.real + k_c * p_amp * c) / xs
    return ValveGains(k_q.reshape(shape) if shape else float(k_q[0]), k_c.reshape(shape) if shape else float(k_c[0]))
