"""Dynamic pressure feedback (Fig. 13): a high-pass of the load pressure subtracted from the command.

    dpf_term = K_dpf tau s / (tau s + 1) P_L

P_L in Pa (P_A - P_B), dpf_term in m of valve command v, so K_dpf is in m/Pa and tau in s. DC gain 0
(static stiffness untouched), high-frequency gain K_dpf. At null the valve then adds a flow
-K_o A_p K_dpf P_L, i.e. it behaves like a load-pressure flow coefficient K_o A_p K_dpf
(m^3/(s Pa)) above the corner 1/tau, damping the hydraulic/composite modes.

Discretized by Tustin (``derivative.derivative_sos`` with gain K_dpf tau): DC gain exactly 0 and
Nyquist gain exactly K_dpf. Explicit state; starts in the steady state of its first sample after
``reset()``, so a static pressure at start-up gives no kick.
"""

from dataclasses import dataclass

import numpy as np

from ._checks import non_negative, positive
from .derivative import derivative_sos
from .sos import SosFilter

__all__ = ["DpfParams", "DynamicPressureFeedback"]


@dataclass(frozen=True)
class DpfParams:
    """k_dpf_m_per_pa: K_dpf (m/Pa, >= 0; 0 is the feedback switched off). tau_s: high-pass time constant
    tau (s, > 0)."""

    k_dpf_m_per_pa: float
    tau_s: float

    def __post_init__(self):
        non_negative(self.k_dpf_m_per_pa, "k_dpf_m_per_pa", " m/Pa")
        positive(self.tau_s, "tau_s", " s")


class DynamicPressureFeedback:
    """Tustin-discretized DPF high-pass, vectorized over N instances."""

    def __init__(self, params: DpfParams, dt: float = 0.001, n_instances: int = 1):
        self.params = params
        sos = derivative_sos(params.k_dpf_m_per_pa * params.tau_s, params.tau_s, dt, method="tustin")
        self._filter = SosFilter(sos, dt, n_instances, start="steady")
        self.dt = self._filter.dt
        self.n_instances = self._filter.n_instances

    @property
    def sos(self) -> np.ndarray:
        """Discrete coefficients [b0, b1, b2, 1, a1, a2]."""
        return self._filter.sos

    def reset(self) -> None:
        """Clear the state; the next pressure sample primes it."""
        self._filter.reset()

    def step(self, p_load) -> np.ndarray:
        """One cycle: load pressure P_L (Pa, shape (N,)) -> DPF term (m of v, to be subtracted)."""
        return self._filter.step(p_load)

    def frequency_response(self, omega_rad_s) -> np.ndarray:
        """Response dpf_term/P_L (m/Pa) of the discrete filter, complex."""
        return self._filter.frequency_response(omega_rad_s)

    def continuous_response(self, omega_rad_s) -> np.ndarray:
        """K_dpf tau s/(tau s + 1) at s = j omega."""
        s = 1j * np.asarray(omega_rad_s, dtype=np.float64) * self.params.tau_s
        return self.params.k_dpf_m_per_pa * s / (s + 1.0)
