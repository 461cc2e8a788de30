"""Nonlinear PID of Eq. 21-25, vectorized over N instances.

Signals: error e = X_c - X_p (m of rod travel), output v (m; the simulator turns v into valve
current so that at null the rod velocity is K_o v). Hence K_p is dimensionless, K_i in 1/s, K_d in s.

    v = P + I + D

* P (Eq. 21): gain f_K K_p while |e| <= e_n, K_p beyond; f_K scales only this term.
* I (Eq. 22-25): gate g = K_i1 K_i2 K_i3 with
  K_i1 (Eq. 23) = 0 if |P_s| <= supply_fraction * P_sn else 1 (supply-pressure gate),
  K_i2 (Eq. 24) = 1 if |X_p| <= stroke_fraction * X_pmax else 0 (stroke gate),
  K_i3 (Eq. 25, read as a continuous taper) = 1 for |e| <= a, (a + b - |e|)/b for
  a < |e| < a + b, 0 for |e| >= a + b.
  Discrete rule, forward Euler of the gated error:
      I_term[k] = K_in * S[k],   S[k+1] = S[k] + g[k] * e[k] * h.
  The gate multiplies the increment, not the accumulated value: a closed gate HOLDS S (no reset)
  and integration resumes from the held value when the gate reopens. Forward Euler gives the
  integral no direct feedthrough (one cycle of delay, h = 1 ms).
* D: K_d s/(tau_d s + 1) applied to e, backward Euler (``derivative.derivative_sos``); it starts
  in the steady state of its first sample after ``reset()``, so an initial error gives no kick.

With K_in = 0 the integral is off (S stays 0). The gate values are still reported for logging; a
gate whose parameters are not configured is reported as NaN ("not configured").
"""

import math
from dataclasses import dataclass

import numpy as np

from engine_gimbal.jitable import clip, jitable, where

from . import describing
from ._checks import instance_array, instance_count, non_negative, positive, real
from .derivative import derivative_sos
from .errors import ParameterError
from .sos import SosFilter

__all__ = ["PidParams", "PidTerms", "NonlinearPid"]


@jitable
def proportional_term(e, e_n, kp_inner, kp):
    """Eq. 21: f_K K_p e inside the band |e| <= e_n, K_p e outside (kp_inner = f_K K_p)."""
    return where(abs(e) <= e_n, kp_inner, kp) * e


@jitable
def supply_gate(p_supply, limit):
    """Eq. 23: 0 while |P_s| <= supply_fraction P_sn (= limit), else 1."""
    return where(abs(p_supply) > limit, 1.0, 0.0)


@jitable
def stroke_gate(x_p, limit):
    """Eq. 24: 1 while |X_p| <= stroke_fraction X_pmax (= limit), else 0."""
    return where(abs(x_p) <= limit, 1.0, 0.0)


@jitable
def error_taper(e, a, b, end):
    """Eq. 25 read as a continuous taper: 1 for |e| <= a, (a + b - |e|)/b between, 0 beyond (end = a + b)."""
    ae = abs(e)
    return where(ae <= a, 1.0, clip((end - ae) / b, 0.0, 1.0))


@jitable
def integral_update(integral, g1, g2, g3, e, dt):
    """S + g e h with the gate g = K_i1 K_i2 K_i3: forward Euler of the gated error (m s)."""
    return integral + g1 * g2 * g3 * e * dt


@dataclass(frozen=True)
class PidParams:
    """Parameters of the nonlinear PID (SI units; names follow Table 5 and Eq. 21-25).

    k_p: K_p (-). f_k: f_K (-), > 0 (Eq. 21 wants > 1; 1 switches the enlargement off).
    e_n_m: e_n (m), band of the enlarged gain. k_i_per_s: K_in (1/s). k_d_s: K_d (s).
    tau_d_s: derivative filter time constant (s). p_supply_nominal_pa: P_sn (Pa).
    supply_fraction: threshold of Eq. 23 (0.9). stroke_max_m: X_pmax (m). stroke_fraction:
    threshold of Eq. 24 (0.95). taper_a_m, taper_b_m: a and b of Eq. 25 (m).
    The four gate parameters are required when k_i_per_s > 0.
    """

    k_p: float
    f_k: float = 1.0
    e_n_m: float = 0.0
    k_i_per_s: float = 0.0
    k_d_s: float = 0.0
    tau_d_s: float = 0.0
    p_supply_nominal_pa: float | None = None
    supply_fraction: float = 0.9
    stroke_max_m: float | None = None
    stroke_fraction: float = 0.95
    taper_a_m: float | None = None
    taper_b_m: float | None = None

    def __post_init__(self):
        real(self.k_p, "k_p")
        positive(self.f_k, "f_k")
        non_negative(self.e_n_m, "e_n_m", " m")
        non_negative(self.k_i_per_s, "k_i_per_s", " 1/s")
        non_negative(self.k_d_s, "k_d_s", " s")
        non_negative(self.tau_d_s, "tau_d_s", " s")
        positive(self.supply_fraction, "supply_fraction")
        positive(self.stroke_fraction, "stroke_fraction")
        optional = (
            ("p_supply_nominal_pa", " Pa", positive),
            ("stroke_max_m", " m", positive),
            ("taper_a_m", " m", non_negative),
            ("taper_b_m", " m", positive),
        )
        for name, unit, check in optional:
            value = getattr(self, name)
            if value is not None:
                check(value, name, unit)
            elif self.k_i_per_s > 0.0:
                raise ParameterError(
                    f"{name} is required when k_i_per_s > 0 (got k_i_per_s = {self.k_i_per_s:g}), got None"
                )


@dataclass(frozen=True)
class PidTerms:
    """Named terms of one PID step, arrays of shape (N,): p, i, d (m) and the Eq. 23-25 gates."""

    p: np.ndarray
    i: np.ndarray
    d: np.ndarray
    gate_supply: np.ndarray
    gate_stroke: np.ndarray
    gate_error: np.ndarray


class NonlinearPid:
    """Nonlinear PID of Eq. 21-25 with explicit state (integral S, derivative filter).

    ``step(e, p_supply, x_p)`` takes arrays of shape (N,) in m, Pa, m and returns v (m);
    ``terms`` holds the named terms and gates of the last step.
    """

    def __init__(self, params: PidParams, dt: float = 0.001, n_instances: int = 1):
        self.params = params
        self.dt = positive(dt, "dt", " s")
        self.n_instances = instance_count(n_instances)
        p = params
        self._kp_inner = p.f_k * p.k_p
        self._supply_limit = None if p.p_supply_nominal_pa is None else p.supply_fraction * p.p_supply_nominal_pa
        self._stroke_limit = None if p.stroke_max_m is None else p.stroke_fraction * p.stroke_max_m
        self._taper_end = None if p.taper_a_m is None or p.taper_b_m is None else p.taper_a_m + p.taper_b_m
        self._derivative = (
            SosFilter(derivative_sos(p.k_d_s, p.tau_d_s, self.dt), self.dt, self.n_instances, start="steady")
            if p.k_d_s > 0.0
            else None
        )
        self._integral = np.zeros(self.n_instances)
        self.reset()

    @property
    def integral(self) -> np.ndarray:
        """Copy of the integral state S = sum(g e h) (m s); the I term is K_in S."""
        return self._integral.copy()

    def reset(self) -> None:
        """Zero the integral and the derivative filter; clear ``terms``."""
        self._integral[...] = 0.0
        if self._derivative is not None:
            self._derivative.reset()
        z = np.zeros(self.n_instances)
        self.terms = PidTerms(z, z, z, z, z, z)

    def gates(self, e, p_supply, x_p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gate values (K_i1, K_i2, K_i3) of Eq. 23-25 for arrays e (m), p_supply (Pa), x_p (m)."""
        n = self.n_instances
        nan = np.full(n, math.nan)
        g1 = nan if self._supply_limit is None else supply_gate(p_supply, self._supply_limit)
        g2 = nan if self._stroke_limit is None else stroke_gate(x_p, self._stroke_limit)
        if self._taper_end is None:
            g3 = nan
        else:
            g3 = error_taper(e, self.params.taper_a_m, self.params.taper_b_m, self._taper_end)
        return g1, g2, g3

    def step(self, e, p_supply, x_p) -> np.ndarray:
        """One control cycle; returns v = P + I + D (m), shape (N,)."""
        n = self.n_instances
        e = instance_array(e, n, "error e")
        p_supply = instance_array(p_supply, n, "supply pressure p_supply")
        x_p = instance_array(x_p, n, "rod position x_p")
        prm = self.params
        p = proportional_term(e, prm.e_n_m, self._kp_inner, prm.k_p)
        g1, g2, g3 = self.gates(e, p_supply, x_p)
        if prm.k_i_per_s > 0.0:
            i = prm.k_i_per_s * self._integral
            self._integral[...] = integral_update(self._integral, g1, g2, g3, e, self.dt)
        else:
            i = np.zeros(n)
        d = self._derivative.step(e) if self._derivative is not None else np.zeros(n)
        self.terms = PidTerms(p, i, d, g1, g2, g3)
        return p + i + d

    def frequency_response(self, omega_rad_s, *, inner_band: bool = False, amplitude_m=None) -> np.ndarray:
        """Response v/e of the discrete PID with the gates of Eq. 23-24 open (=1), complex.

        Small signal (``amplitude_m`` None): the Eq. 25 gate open too, and ``inner_band`` selects the
        proportional gain f_K K_p (|e| <= e_n) instead of K_p.  ``amplitude_m`` (m, a scalar or one per
        omega): the error is a sine of that amplitude, and the proportional and integral gains are the
        describing functions of Eq. 21 and of the Eq. 25 taper (``describing.gain_band``,
        ``describing.error_taper``); ``inner_band`` must then be False.  The forward-Euler integral
        contributes K_in h z^-1 / (1 - z^-1).
        """
        prm = self.params
        w = np.asarray(omega_rad_s, dtype=np.float64)
        zi = np.exp(-1j * w * self.dt)
        if amplitude_m is None:
            kp, taper = (self._kp_inner if inner_band else prm.k_p), 1.0
        elif inner_band:
            raise ParameterError(f"PID response: expected either inner_band or an error amplitude, got both "
                                 f"(amplitude {amplitude_m!r} m)")
        else:
            kp = describing.gain_band(amplitude_m, prm.k_p, prm.f_k, prm.e_n_m)
            taper = 1.0 if self._taper_end is None else describing.error_taper(amplitude_m, prm.taper_a_m, prm.taper_b_m)
        h = np.broadcast_to(np.asarray(kp, dtype=np.complex128), w.shape).copy()
        if prm.k_i_per_s > 0.0:
            h = h + prm.k_i_per_s * taper * self.dt * zi / (1.0 - zi)
        if self._derivative is not None:
            h = h + self._derivative.frequency_response(w)
        return h
