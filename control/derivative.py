"""Filtered differentiator k s / (tau s + 1) as one discrete first-order section.

Used by the PID derivative (Eq. 21-25's K_d term), the velocity feedforward (Eq. 27) and, with
gain k = K_dpf tau, the dynamic-pressure-feedback high-pass of Fig. 13.

Both rules give y_k = -a1 y_{k-1} + b0 (u_k - u_{k-1}), i.e. an sos row [b0, -b0, 0, 1, a1, 0]:

* backward Euler, s -> (1 - z^-1)/h:      b0 = k/(tau + h),      a1 = -tau/(tau + h).
  Pole in [0, 1) for every tau >= 0 (tau = 0 is the plain backward difference); gain at
  Nyquist 2k/(2 tau + h); low-frequency lag about omega (tau + h/2).
* Tustin, s -> (2/h)(1 - z^-1)/(1 + z^-1): b0 = 2k/(2 tau + h),  a1 = (h - 2 tau)/(2 tau + h).
  Needs tau > 0; gain at Nyquist exactly k/tau (the continuous high-frequency gain).
"""

import numpy as np

from ._checks import non_negative, positive, real
from .errors import ParameterError

__all__ = ["derivative_sos", "METHODS"]

METHODS = ("backward_euler", "tustin")


def derivative_sos(gain: float, tau_s: float, dt: float, method: str = "backward_euler") -> np.ndarray:
    """Return the (1, 6) sos row of ``gain * s / (tau_s s + 1)`` sampled at ``dt`` (s).

    ``gain`` is in output units per (input unit/s); ``tau_s`` in s.
    """
    k = real(gain, "derivative gain")
    h = positive(dt, "dt", " s")
    if method == "backward_euler":
        tau = non_negative(tau_s, "derivative filter tau", " s")
        b0, a1 = k / (tau + h), -tau / (tau + h)
    elif method == "tustin":
        tau = positive(tau_s, "derivative filter tau", " s")
        b0, a1 = 2.0 * k / (2.0 * tau + h), (h - 2.0 * tau) / (2.0 * tau + h)
    else:
        raise ParameterError(f"derivative method must be one of {METHODS}, got {method!r}")
    return np.array([[b0, -b0, 0.0, 1.0, a1, 0.0]])
