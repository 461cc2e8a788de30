"""Command feedforward F(X_c): the reduced-order velocity term of Eq. 27 or the inverse model of Eq. 26.

Signals: command X_c in m of rod travel, output in m of valve command v (at null the rod velocity is
K_o v). So K_f is in s, and K_f = 1/K_o would be perfect velocity feedforward.

* ``VelocityFeedforward`` realizes Eq. 27, K_f s X_c, as the practical differentiator
  K_f s/(tau s + 1), backward Euler (``derivative.derivative_sos``). Its low-frequency response is
  K_f j omega with a relative error of about omega (tau + h/2).
* ``InverseModelFeedforward`` realizes Eq. 26, the inverse of the normalized rod loop,

      F(s) = s (s/omega_v + 1) prod_c (s^2/omega_c^2 + 2 zeta_c s/omega_c + 1)
             / (K_o prod_L (s^2/omega_L^2 + 2 zeta_L s/omega_L + 1)),

  which is improper (relative degree r = 2 n_c - 2 n_L + 2 for n_c composite and n_L structural
  pole pairs). It is made proper by r extra real poles (s/omega_f + 1)^-r at a chosen fast
  frequency omega_f, then discretized by the plain (not prewarped) bilinear transform:
  scipy ``bilinear_zpk`` + ``zpk2sos``. The discrete filter at omega equals the continuous one
  at (2/h) tan(omega h/2).

``noise_amplification(sos, dt)`` returns the gain from command/sensor noise to the output at Nyquist
and for white noise (RMS out / RMS in), to show why Eq. 27 replaces Eq. 26.
Both feedforwards start in the steady state of their first sample after ``reset()`` (no kick).
"""

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.signal import bilinear_zpk, sosfilt, zpk2sos

from ._checks import below_nyquist, instance_count, non_negative, positive
from .derivative import derivative_sos
from .errors import ParameterError
from .sos import SosFilter, sos_response

__all__ = [
    "VelocityFeedforwardParams",
    "InverseModelParams",
    "VelocityFeedforward",
    "InverseModelFeedforward",
    "NoiseAmplification",
    "noise_amplification",
    "make_feedforward",
]


@dataclass(frozen=True)
class VelocityFeedforwardParams:
    """Eq. 27: k_f_s = K_f (s, >= 0; 0 is the feedforward switched off), tau_s = differentiator filter time
    constant (s, >= 0)."""

    k_f_s: float
    tau_s: float

    def __post_init__(self):
        non_negative(self.k_f_s, "k_f_s", " s")
        non_negative(self.tau_s, "tau_s", " s")


@dataclass(frozen=True)
class InverseModelParams:
    """Eq. 26 inputs.

    k_o_rad_s: K_o (rad/s). omega_v_rad_s: servo-valve bandwidth omega_v (rad/s).
    composite_modes, structural_modes: tuples of (omega rad/s, zeta) pole pairs of the rod loop
    (composite hydro-mechanical, Table 3/4) and of the load effect's numerator (structural).
    filter_omega_rad_s: omega_f of the added real poles that make Eq. 26 proper (rad/s).
    """

    k_o_rad_s: float
    omega_v_rad_s: float
    composite_modes: tuple[tuple[float, float], ...]
    structural_modes: tuple[tuple[float, float], ...]
    filter_omega_rad_s: float

    def __post_init__(self):
        positive(self.k_o_rad_s, "k_o_rad_s", " rad/s")
        positive(self.omega_v_rad_s, "omega_v_rad_s", " rad/s")
        positive(self.filter_omega_rad_s, "filter_omega_rad_s", " rad/s")
        for group in ("composite_modes", "structural_modes"):
            for i, mode in enumerate(getattr(self, group), start=1):
                if len(mode) != 2:
                    raise ParameterError(f"{group}[{i}] must be a pair (omega rad/s, zeta), got {mode!r}")
                positive(mode[0], f"{group}[{i}] omega", " rad/s")
                positive(mode[1], f"{group}[{i}] zeta")

    @property
    def filter_order(self) -> int:
        """Number r of added real poles: the relative degree of Eq. 26 (never negative)."""
        return max(0, 2 * len(self.composite_modes) - 2 * len(self.structural_modes) + 2)


def _quadratic_roots(modes: Sequence[tuple[float, float]]) -> list[complex]:
    """Roots of prod (s^2 + 2 zeta omega s + omega^2)."""
    roots: list[complex] = []
    for w, z in modes:
        roots.extend(np.roots([1.0, 2.0 * z * w, w * w]).astype(np.complex128))
    return roots


class _Feedforward:
    """Common run-time part: a steady-start ``SosFilter`` on X_c."""

    def __init__(self, sos: np.ndarray, dt: float, n_instances: int):
        self._filter = SosFilter(sos, dt, instance_count(n_instances), start="steady")
        self.dt = self._filter.dt
        self.n_instances = self._filter.n_instances

    @property
    def sos(self) -> np.ndarray:
        """Discrete coefficients of the realized filter (rows [b0, b1, b2, 1, a1, a2])."""
        return self._filter.sos

    def reset(self) -> None:
        """Clear the state; the next command sample primes it."""
        self._filter.reset()

    def step(self, x_c) -> np.ndarray:
        """One cycle: command X_c (m, shape (N,)) -> feedforward (m of v, shape (N,))."""
        return self._filter.step(x_c)

    def frequency_response(self, omega_rad_s) -> np.ndarray:
        """Response of the discrete filter at ``omega_rad_s`` (rad/s), complex."""
        return self._filter.frequency_response(omega_rad_s)


class VelocityFeedforward(_Feedforward):
    """Eq. 27 as K_f s/(tau s + 1), backward Euler; see module docstring."""

    def __init__(self, params: VelocityFeedforwardParams, dt: float = 0.001, n_instances: int = 1):
        self.params = params
        super().__init__(derivative_sos(params.k_f_s, params.tau_s, dt), dt, n_instances)

    def ideal_response(self, omega_rad_s) -> np.ndarray:
        """Eq. 27 itself, K_f j omega."""
        return 1j * np.asarray(omega_rad_s, dtype=np.float64) * self.params.k_f_s


class InverseModelFeedforward(_Feedforward):
    """Eq. 26 with r fast real poles at omega_f, bilinear-discretized; see module docstring."""

    def __init__(self, params: InverseModelParams, dt: float = 0.001, n_instances: int = 1):
        self.params = params
        h = positive(dt, "dt", " s")
        below_nyquist(params.filter_omega_rad_s, h, "filter_omega_rad_s")
        below_nyquist(params.omega_v_rad_s, h, "omega_v_rad_s")
        for w, _ in params.composite_modes + params.structural_modes:
            below_nyquist(w, h, "mode frequency")
        z, p, k = self.continuous_zpk()
        zd, pd, kd = bilinear_zpk(z, p, k, fs=1.0 / h)
        super().__init__(zpk2sos(zd, pd, kd), h, n_instances)

    def continuous_zpk(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Zeros, poles and gain of Eq. 26 times (s/omega_f + 1)^-r (the filter discretized)."""
        prm = self.params
        r = prm.filter_order
        zeros = [0.0, -prm.omega_v_rad_s] + _quadratic_roots(prm.composite_modes)
        poles = _quadratic_roots(prm.structural_modes) + [-prm.filter_omega_rad_s] * r
        gain = prm.filter_omega_rad_s**r / (prm.k_o_rad_s * prm.omega_v_rad_s)
        for w, _ in prm.composite_modes:
            gain /= w * w
        for w, _ in prm.structural_modes:
            gain *= w * w
        return np.array(zeros, dtype=np.complex128), np.array(poles, dtype=np.complex128), gain

    def continuous_response(self, omega_rad_s) -> np.ndarray:
        """Response of the proper continuous filter (Eq. 26 with the added poles) at j omega."""
        s = 1j * np.asarray(omega_rad_s, dtype=np.float64)
        z, p, k = self.continuous_zpk()
        h = np.full(s.shape, k, dtype=np.complex128)
        for zz in z:
            h = h * (s - zz)
        for pp in p:
            h = h / (s - pp)
        return h

    def ideal_response(self, omega_rad_s) -> np.ndarray:
        """Eq. 26 itself (improper) at s = j omega."""
        w = np.asarray(omega_rad_s, dtype=np.float64)
        return self.continuous_response(w) * (1.0 + 1j * w / self.params.filter_omega_rad_s) ** self.params.filter_order


@dataclass(frozen=True)
class NoiseAmplification:
    """Noise gains of a discrete filter (output units per input unit).

    nyquist_gain: |H| at omega = pi/h (sample-to-sample alternating noise).
    white_noise_gain: RMS output / RMS input for white noise sampled at h, i.e. the H2 norm
    sqrt(sum_k g_k^2) of the impulse response g.
    """

    nyquist_gain: float
    white_noise_gain: float


def noise_amplification(sos: np.ndarray, dt: float) -> NoiseAmplification:
    """Noise gains of the sos cascade ``sos`` sampled at ``dt`` (s); needs a stable filter."""
    sos = np.array(sos, dtype=np.float64).reshape(-1, 6)  # a writable copy for sosfilt
    poles = np.concatenate([np.roots(row[3:]) for row in sos] + [np.zeros(1)])
    radius = float(np.max(np.abs(poles)))
    if radius >= 1.0:
        raise ParameterError(f"noise_amplification needs poles inside the unit circle, got radius {radius:g}")
    # Impulse response long enough for the slowest pole to decay by 1e-16 (plus margin).
    length = 64 if radius == 0.0 else int(math.ceil(math.log(1e-16) / math.log(radius))) * 2 + 64
    impulse = np.zeros(length)
    impulse[0] = 1.0
    g = sosfilt(sos, impulse)
    nyquist = abs(complex(sos_response(sos, math.pi / dt, dt)))
    return NoiseAmplification(nyquist_gain=nyquist, white_noise_gain=float(np.sqrt(np.sum(g * g))))


def make_feedforward(params, dt: float = 0.001, n_instances: int = 1):
    """Build the feedforward block matching ``params`` (one of the two parameter records)."""
    if isinstance(params, VelocityFeedforwardParams):
        return VelocityFeedforward(params, dt, n_instances)
    if isinstance(params, InverseModelParams):
        return InverseModelFeedforward(params, dt, n_instances)
    raise ParameterError(
        f"feedforward parameters must be VelocityFeedforwardParams or InverseModelParams, got {type(params).__name__}"
    )
