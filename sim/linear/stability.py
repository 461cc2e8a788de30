"""Is the sampled rod loop stable?  The closed loop's discrete poles, from state-space models of the
plant and of the controller, both exact at the control period.

The plant is the linear model sampled as `linear.loop.SampledPlant` does (zero-order hold, the
computation delay as whole cycles plus a remainder, the modified z-transform) with the delayed demands
as states; the controller is the exported firmware controller (`control.export.controller_coefficients`:
the notch cascade, the PID's proportional gain, forward-Euler integral and filtered derivative, the
dynamic pressure feedback), small signal with its integral gates open, at a chosen proportional gain
(Eq. 21: f_K K_p inside the e_n band, K_p outside it).  The feedforward acts on the command only, so it
cannot move a pole.  The loop is stable when every pole lies strictly inside the unit circle.

The gain band switches between two linear loops; `sampled_loop_stability` checks both (a loop stable at
each of its gains, with its margins checked elsewhere, is the design rule here, not a proof for the
switching system).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import tf2ss

from engine_gimbal.control import ControllerSpec
from engine_gimbal.control.export import controller_coefficients
from engine_gimbal.sim.linear.loop import SampledPlant
from engine_gimbal.sim.linear.statespace import StateSpace

STABLE_RADIUS = 1.0 - 1e-9  # a pole at |z| >= this is on or outside the unit circle (an integrator left open)


@dataclass(frozen=True)
class Discrete:
    """x[k+1] = a x[k] + b u[k], y[k] = c x[k] + d u[k] (inputs and outputs as columns and rows)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray

    @classmethod
    def gain(cls, k: float) -> Discrete:
        return cls(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[float(k)]]))

    @classmethod
    def sos(cls, rows) -> Discrete:
        """A cascade of biquads [b0, b1, b2, a1, a2] (a0 = 1) in z^-1; the identity for none."""
        out = cls.gain(1.0)
        for b0, b1, b2, a1, a2 in rows:
            num, den = np.array([b0, b1, b2], float), np.array([1.0, a1, a2], float)
            while len(den) > 1 and den[-1] == 0.0 and num[-1] == 0.0:  # a first-order section
                num, den = num[:-1], den[:-1]
            a, b, c, d = tf2ss(num, den)
            out = out.then(cls(np.atleast_2d(a), np.atleast_2d(b).reshape(-1, 1), np.atleast_2d(c).reshape(1, -1),
                               np.atleast_2d(d)))
        return out

    def then(self, other: Discrete) -> Discrete:
        """This system followed by `other` (SISO series)."""
        n1, n2 = self.a.shape[0], other.a.shape[0]
        a = np.block([[self.a, np.zeros((n1, n2))], [other.b @ self.c, other.a]])
        b = np.vstack([self.b, other.b @ self.d])
        c = np.hstack([other.d @ self.c, other.c])
        return Discrete(a, b, c, other.d @ self.d)

    def plus(self, other: Discrete) -> Discrete:
        """This system and `other` on the same input, outputs added."""
        n1, n2 = self.a.shape[0], other.a.shape[0]
        a = np.block([[self.a, np.zeros((n1, n2))], [np.zeros((n2, n1)), other.a]])
        return Discrete(a, np.vstack([self.b, other.b]), np.hstack([self.c, other.c]), self.d + other.d)

    def response(self, omega, h: float) -> np.ndarray:
        """y/u at z = exp(j omega h), shape (outputs, inputs, len(omega))."""
        z = np.exp(1j * np.atleast_1d(np.asarray(omega, float)) * h)
        n = self.a.shape[0]
        out = np.empty((self.c.shape[0], self.b.shape[1], len(z)), complex)
        for k, zk in enumerate(z):
            out[:, :, k] = self.d + (self.c @ np.linalg.solve(zk * np.eye(n) - self.a, self.b) if n else 0.0)
        return out


def _integrator(k_i: float, h: float) -> Discrete:
    """K_in h z^-1 / (1 - z^-1): S[k+1] = S[k] + h e[k], output K_in S[k]."""
    return Discrete(np.eye(1), np.array([[h]]), np.array([[k_i]]), np.zeros((1, 1)))


def controller_model(spec: ControllerSpec, h: float, inner_band: bool) -> tuple[Discrete, Discrete | None]:
    """The controller's error path C_e (v per e, notch times PID) and its pressure path C_p (v per P_L,
    subtracted; None without a DPF), small signal, at f_K K_p (inner_band) or K_p."""
    coeff = controller_coefficients(spec, h)
    if spec.kind == "proportional":
        return Discrete.gain(coeff["proportional_factor"]), None
    pid = coeff["pid"]
    k_p = pid["f_k"] * pid["k_p"] if inner_band else pid["k_p"]
    path = Discrete.gain(k_p)
    if pid["k_i_per_s"] > 0.0:
        path = path.plus(_integrator(pid["k_i_per_s"], h))
    if pid["derivative_sos"]:
        path = path.plus(Discrete.sos(pid["derivative_sos"]))
    error = Discrete.sos(coeff["notch_sos"]).then(path)
    pressure = Discrete.sos(coeff["dpf_sos"]) if coeff["dpf_sos"] else None
    return error, pressure


def plant_model(ss: StateSpace, h: float, delay: float, outputs=("x_p", "p_load")) -> Discrete:
    """The sampled plant from the current demand u[k] to `outputs`, the delayed demands as states:
    x[k+1] = Phi x[k] + Gamma_0 u[k-m] + Gamma_1 u[k-m-1] (linear.loop.discrete_response)."""
    sampled = SampledPlant.of(ss.a, ss.b[:, 0], h, delay)
    m = sampled.whole
    n, lags = ss.a.shape[0], m + 1  # states u[k-1] .. u[k-m-1]
    rows = [ss.output_row(o) for o in outputs]
    if np.any(ss.d[rows, 0] != 0.0):
        raise ValueError(f"plant_model: expected no feedthrough to {', '.join(outputs)}, got {ss.d[rows, 0]}")
    a = np.zeros((n + lags, n + lags))
    b = np.zeros((n + lags, 1))
    a[:n, :n] = sampled.phi
    g0, g1 = sampled.gamma0, sampled.gamma1
    if m == 0:
        b[:n, 0] = g0
    else:
        a[:n, n + m - 1] = g0  # u[k-m]
    a[:n, n + m] = g1  # u[k-m-1]
    b[n, 0] = 1.0  # u[k-1] <- u[k]
    for j in range(1, lags):
        a[n + j, n + j - 1] = 1.0
    c = np.zeros((len(rows), n + lags))
    c[:, :n] = ss.c[rows]
    return Discrete(a, b, c, np.zeros((len(rows), 1)))


def closed_loop_poles(ss: StateSpace, spec: ControllerSpec, current_per_metre: float, h: float, delay: float,
                      inner_band: bool) -> np.ndarray:
    """The discrete poles (z) of the small-signal sampled loop u = k (C_e (-X_p) - C_p P_L)."""
    plant = plant_model(ss, h, delay)
    error, pressure = controller_model(spec, h, inner_band)
    k = current_per_metre
    # the controller as one system from [X_p, P_L] to u
    parts = [(error, -k, 0)] + ([(pressure, -k, 1)] if pressure is not None else [])
    n_c = sum(p.a.shape[0] for p, _, _ in parts)
    ak, bk = np.zeros((n_c, n_c)), np.zeros((n_c, 2))
    ck, dk = np.zeros((1, n_c)), np.zeros((1, 2))
    at = 0
    for sys_, sign, inp in parts:
        n = sys_.a.shape[0]
        ak[at:at + n, at:at + n] = sys_.a
        bk[at:at + n, inp] = sys_.b[:, 0]
        ck[0, at:at + n] = sign * sys_.c[0]
        dk[0, inp] += sign * sys_.d[0, 0]
        at += n
    a = np.block([[plant.a + plant.b @ dk @ plant.c, plant.b @ ck], [bk @ plant.c, ak]])
    return np.linalg.eigvals(a)


@dataclass(frozen=True)
class Stability:
    """The largest pole modulus of the sampled loop at each proportional gain of the band."""

    radius_inner: float  # at f_K K_p (|e| <= e_n)
    radius_outer: float  # at K_p

    @property
    def radius(self) -> float:
        return max(self.radius_inner, self.radius_outer)

    @property
    def stable(self) -> bool:
        return self.radius < STABLE_RADIUS


def sampled_loop_stability(ss: StateSpace, spec: ControllerSpec, current_per_metre: float, h: float,
                           delay: float) -> Stability:
    """The sampled loop's stability at both gains of Eq. 21's band (see the module docstring)."""
    radii = [float(np.max(np.abs(closed_loop_poles(ss, spec, current_per_metre, h, delay, inner))))
             for inner in (True, False)]
    return Stability(*radii)
