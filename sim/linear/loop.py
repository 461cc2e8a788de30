"""The linearized sampled-data rod loop: the plant's linear model sampled with a zero-order hold at
the control cycle, closed by the controller's own small-signal response.

The co-simulation samples X_p, X_L1 and P_L at the start of each cycle and holds the current for
the cycle, so the discrete plant G(z) = C (zI - A_d)^-1 B_d with (A_d, B_d) the exact ZOH
discretization describes what the sampled signals do, with no approximation of the delay.  With
the controller v = C_e e + C_c X_c - C_p P_L and i = k_i v (k_i = K_o A_p / K_qi):

    i / X_c = k_i (C_e + C_c) / (1 + L),   L = k_i (C_e G_xp + C_p G_pl)   (the loop gain at the plant input)

Every function takes the plant's linear model (`linear.linearize.plant_state_space`), computed once
by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import matrix_balance
from scipy.signal import cont2discrete

from engine_gimbal.control import ControllerSpec, build_controller
from engine_gimbal.sim.linear.statespace import StateSpace, complex_modes

_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
           10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152  # Higham (2005): the 1-norm below which the [13/13] Pade approximant is exact to eps


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential of a small dense matrix, or of each of a stack of them (k, n, n): diagonal
    balancing (the states span metres to megapascals; a stack shares one similarity, balanced on its
    entrywise largest magnitudes), then Higham's scaling and squaring with the [13/13] Pade approximant
    (a stack shares the largest squaring count any of its matrices needs), in numpy's own linear algebra.
    (The same result as scipy.linalg.expm to rounding; written out because scipy's build is slow on
    small matrices when its BLAS threads compete for a busy machine.)"""
    a = np.asarray(a, float)
    envelope = np.abs(a).reshape(-1, *a.shape[-2:]).max(axis=0)  # the balancing reads magnitudes only
    _, (scale, _) = matrix_balance(envelope, permute=False, separate=True)
    similar = scale[:, None] / scale[None, :]  # powers of two: the balancing is exact
    balanced = a / similar
    norm = np.abs(balanced).sum(axis=-2).max()  # the largest 1-norm of the stack
    squarings = max(0, int(np.ceil(np.log2(norm / _THETA13)))) if norm > 0 else 0
    x = balanced / 2.0**squarings
    b, eye = _PADE13, np.eye(a.shape[-1])
    x2 = x @ x
    x4 = x2 @ x2
    x6 = x4 @ x2
    u = x @ (x6 @ (b[13] * x6 + b[11] * x4 + b[9] * x2) + b[7] * x6 + b[5] * x4 + b[3] * x2 + b[1] * eye)
    v = x6 @ (b[12] * x6 + b[10] * x4 + b[8] * x2) + b[6] * x6 + b[4] * x4 + b[2] * x2 + b[0] * eye
    r = np.linalg.solve(v - u, v + u)
    for _ in range(squarings):
        r = r @ r
    return r * similar


def _hold(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A tau}, integral_0^tau e^{A s} ds B): the exact update of x' = A x + B u over tau with u held;
    A (n, n) or a stack (k, n, n), B (n, m) shared."""
    n, m = b.shape
    block = np.zeros(a.shape[:-2] + (n + m, n + m))
    block[..., :n, :n], block[..., :n, n:] = a * tau, b * tau
    e = expm(block)
    return e[..., :n, :n], e[..., :n, n:]


def discrete_response(ss: StateSpace, h: float, omega, delay: float = 0.0) -> dict:
    """Responses of each output, sampled every h, to the current demanded every h, at z = exp(j omega h).

    The demand u_k of cycle k reaches the plant `delay` s after the sampling instant t_k (a computation
    delay d = m h + r, 0 <= r < h) and is held (zero-order hold), so over [t_k, t_k+1) the plant sees
    u_{k-m-1} for r, then u_{k-m} (the modified z-transform):

        x_{k+1} = Phi x_k + Gamma_1 u_{k-m-1} + Gamma_0 u_{k-m},
        Phi = e^{A h}, Gamma_0 = Gamma(h - r), Gamma_1 = e^{A (h - r)} Gamma(r),

    so G(z) = C (zI - Phi)^-1 (Gamma_0 z^-m + Gamma_1 z^-m-1) (plus the feedthrough D of the current at
    t_k).  delay 0 is the plain ZOH discretization; the response is continuous in the delay."""
    y = sampled_response(ss.a, ss.b[:, 0], ss.c, ss.d[:, 0], h, omega, delay)
    return {name: y[i] for i, name in enumerate(ss.output_names)}


def sampled_response(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, h: float, omega,
                     delay: float = 0.0) -> np.ndarray:
    """`discrete_response` on bare matrices (A, the input column b, C, the feedthrough column d): the
    complex responses, shape (outputs, len(omega))."""
    return SampledPlant.of(a, b, h, delay).response(c, d, omega)


@dataclass(frozen=True)
class SampledPlant:
    """The modified z-transform of `discrete_response`, discretized once: Phi, Gamma_0, Gamma_1 and the
    delay's whole cycles m and remainder r (s).  `response` evaluates any outputs at many frequencies at
    once (one stacked solve), so a caller that evaluates often (a margin's root search) pays the matrix
    exponentials only once.  A stack of plants (`of` on a stack of A; phi (k, n, n), the Gammas (k, n))
    is evaluated each at its own frequency (a harmonic balance's plants, one per frequency)."""

    phi: np.ndarray
    gamma0: np.ndarray
    gamma1: np.ndarray
    h: float
    whole: int
    rest: float

    @classmethod
    def of(cls, a: np.ndarray, b: np.ndarray, h: float, delay: float = 0.0) -> SampledPlant:
        whole = int(np.floor(delay / h + 1e-12))
        rest = max(delay - whole * h, 0.0)
        phi, gamma0 = _hold(a, b[:, None], h)
        gamma1 = np.zeros_like(gamma0)
        if rest > 0.0:
            after, gamma0 = _hold(a, b[:, None], h - rest)
            gamma1 = after @ _hold(a, b[:, None], rest)[1]
        return cls(phi, gamma0[..., 0], gamma1[..., 0], h, whole, rest)

    def modal(self, c: np.ndarray, d: np.ndarray):
        """An evaluator omega -> `response(c, d, omega)` through Phi's eigendecomposition (after diagonal
        balancing): C V diag(1/(z - lambda)) V^-1 (Gamma_0 + Gamma_1 / z) z^-m, O(n) per frequency instead of
        a solve, for callers that evaluate a fixed plant very often (a study's margins).  Agrees with
        `response` to about 1e-9 relative; None when the eigenvectors are too ill-conditioned for that.
        A single plant only."""
        balanced, (scale, _) = matrix_balance(self.phi, permute=False, separate=True)
        lam, v = np.linalg.eig(balanced)
        if np.linalg.cond(v) > 1e6:
            return None
        u0, u1 = np.linalg.solve(v, self.gamma0 / scale), np.linalg.solve(v, self.gamma1 / scale)
        cv = np.asarray(c) @ (v * scale[:, None])
        extra = self.whole + (1 if self.rest > 0.0 else 0)

        def evaluate(omega):
            z = np.exp(1j * np.atleast_1d(np.asarray(omega, float)) * self.h)
            x = (u0[:, None] + u1[:, None] / z[None]) / (z[None] - lam[:, None]) * z[None] ** -self.whole
            return cv @ x + np.outer(d, z ** -extra)

        return evaluate

    def response(self, c: np.ndarray, d: np.ndarray, omega) -> np.ndarray:
        """C x + d z^-(m [+1]) at z = exp(j omega h): shape (outputs, len(omega)); a stack of k plants
        at k frequencies, plant i at omega[i]."""
        omega = np.atleast_1d(np.asarray(omega, float))
        z = np.exp(1j * omega * self.h)
        n = self.phi.shape[-1]
        lhs = z[:, None, None] * np.eye(n)[None] - self.phi
        rhs = (self.gamma0 + self.gamma1 / z[:, None]) * (z ** -self.whole)[:, None]
        x = np.linalg.solve(lhs, rhs[..., None])[..., 0]
        return c @ x.T + np.outer(d, z ** -(self.whole + (1 if self.rest > 0.0 else 0)))


def linear_channels(ss: StateSpace, preset: ControllerSpec, current_per_metre: float, h: float, omega,
                    inner_band: bool = False, delay: float = 0.0, sampled: SampledPlant | None = None,
                    controller=None, plant_at=None) -> dict:
    """The sweep's channels from the linearized plant and controller (complex, over omega rad/s), with
    the computation delay (s) between the controller's sampling and the coil.  `sampled` (ss discretized
    at h with that delay), `controller` (the preset built at h) and `plant_at` (omega -> the sampled
    plant's outputs by name, such as SampledPlant.modal's): made once by a caller that evaluates often;
    by default made here."""
    omega = np.asarray(omega, float)
    if plant_at is None:
        sampled = SampledPlant.of(ss.a, ss.b[:, 0], h, delay) if sampled is None else sampled
        g = dict(zip(ss.output_names, sampled.response(ss.c, ss.d[:, 0], omega)))
    else:
        g = plant_at(omega)
    controller = build_controller(preset, n_instances=1, dt=h) if controller is None else controller
    c = controller.linear_response(omega, inner_band=inner_band)
    k = current_per_metre
    loop = k * (c.error * g["x_p"] + c.load_pressure * g["p_load"])
    i_per_xc = k * (c.error + c.command) / (1.0 + loop)
    x_p, x_l1 = g["x_p"] * i_per_xc, g["x_l1"] * i_per_xc
    return {"x_p": x_p, "x_l1": x_l1, "structural": g["x_l1"] / g["x_p"], "open_loop": x_p / (1.0 - x_p),
            "open_loop_direct": loop}


def fixed_gain_channels(ss: StateSpace, preset: ControllerSpec, current_per_metre: float, h: float, omega,
                        gains, delay: float = 0.0) -> dict:
    """x_p and x_l1 (complex, shape (len(gains), len(omega))) of the small-signal loop with the PID's
    proportional gain replaced by each of `gains` (dimensionless, v/e): the single fixed proportional
    gain a linear model could use for a whole curve.  The PID's response is affine in its proportional
    gain, so it follows exactly from the responses at K_p and f_K K_p.  ValueError for a preset without
    a gain band to read that from (no PID, or f_K = 1)."""
    pid = preset.pid
    if pid is None or pid.f_k == 1.0:
        raise ValueError(f"fixed_gain_channels: expected a PID preset with f_K != 1, got preset {preset.name!r}")
    omega = np.asarray(omega, float)
    g = discrete_response(ss, h, omega, delay)
    controller = build_controller(preset, n_instances=1, dt=h)
    outer, inner = (controller.linear_response(omega, inner_band=b) for b in (False, True))
    per_gain = (inner.error - outer.error) / ((pid.f_k - 1.0) * pid.k_p)  # d(error response)/d(K_p)
    gains = np.asarray(gains, float)[:, None]
    error = outer.error + (gains - pid.k_p) * per_gain
    k = current_per_metre
    i_per_xc = k * (error + outer.command) / (1.0 + k * (error * g["x_p"] + outer.load_pressure * g["p_load"]))
    return {"x_p": g["x_p"] * i_per_xc, "x_l1": g["x_l1"] * i_per_xc}


def closed_rod_loop(ss: StateSpace, current_per_metre: float) -> StateSpace:
    """Continuous proportional rod loop i = k (X_c - X_p): input X_c (m), outputs X_p, X_L1."""
    k = current_per_metre
    r = ss.output_row("x_p")
    a = ss.a - k * ss.b[:, [0]] @ ss.c[[r]]
    return StateSpace(a, k * ss.b[:, [0]], ss.c, np.zeros((len(ss.output_names), 1)), ss.state_names, ("x_c",),
                      ss.output_names)


def closed_loop_poles(ss: StateSpace, preset: ControllerSpec, current_per_metre: float, h: float) -> np.ndarray:
    """Discrete poles (z) of the ZOH-sampled plant under the preset's proportional rod loop.

    Used for the settling rule: the notch, derivative and feedforward filters are fast or outside the
    loop, and the slow integral path is handled by the sweep's trend terms, so the proportional loop
    carries the modes that decide settling."""
    cl = closed_rod_loop(ss, current_per_metre * preset.nominal_gain)
    ad, *_ = cont2discrete((cl.a, cl.b, cl.c, cl.d), h, method="zoh")
    return np.linalg.eigvals(ad)


def closed_loop_modes_with_dpf(ss: StateSpace, k_i: float, k_dpf: float, tau: float):
    """Modes (0-400 rad/s) of the continuous proportional rod loop i = k_i (X_c - X_p) with dynamic
    pressure feedback i -= k_i K_dpf tau s/(tau s + 1) P_L (Fig. 13), or None if unstable."""
    a, b = ss.a, ss.b[:, 0]
    c_x, c_p = ss.c[ss.output_row("x_p")], ss.c[ss.output_row("p_load")]
    n = a.shape[0]
    acl = np.zeros((n + 1, n + 1))  # extra state: the high-pass filter's low-pass part z' = (P_L - z)/tau
    acl[:n, :n] = a + np.outer(b, k_i * (-c_x - k_dpf * c_p))
    acl[:n, n] = b * k_i * k_dpf
    acl[n, :n], acl[n, n] = c_p / tau, -1.0 / tau
    ev = np.linalg.eigvals(acl)
    return None if np.any(ev.real > 0) else complex_modes(ev)
