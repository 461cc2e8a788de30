"""Vectorized cascade of second-order sections in direct form II transposed.

One coefficient set drives N independent instances. Rows follow scipy's sos layout
``[b0, b1, b2, 1, a1, a2]``, so

    H(z) = prod_i (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2).

Section i keeps two state arrays s0, s1 of shape (N,). One step is

    y = b0 u + s0;   s0 <- b1 u - a1 y + s1;   s1 <- b2 u - a2 y.

Only elementwise IEEE additions and multiplications touch the instance axis, so a run with N
instances equals N runs with one instance bit for bit.

Start-up: ``start="rest"`` begins from zero state (the filter's response from rest);
``start="steady"`` makes the first sample after ``reset()`` look as if it had been applied
forever (each section starts in the steady state of a constant input), so a differentiating block
fed a non-zero first sample does not kick.
"""

import numpy as np

from engine_gimbal.jitable import jitable

from ._checks import instance_array, instance_count, positive
from .errors import ParameterError

__all__ = ["SosFilter", "sos_response", "section_step", "section_prime"]

_STARTS = ("rest", "steady")


@jitable
def section_step(x, s0, s1, b0, b1, b2, a1, a2, first_order):
    """One sample through one DF-II-T section: (y, s0, s1).  first_order (b2 = a2 = 0): s1 stays 0
    (the same numbers as the full update)."""
    y = b0 * x + s0
    if first_order:
        return y, b1 * x - a1 * y, s1
    return y, b1 * x - a1 * y + s1, b2 * x - a2 * y


@jitable
def section_prime(x, b0, b2, a2, dc_gain):
    """The steady state of one section under a constant input x: (y, s0, s1)."""
    y = dc_gain * x
    return y, y - b0 * x, b2 * x - a2 * y


def sos_response(sos: np.ndarray, omega_rad_s, dt: float) -> np.ndarray:
    """Frequency response of a discrete sos cascade at ``omega_rad_s`` (z = exp(j omega dt)).

    Returns a complex array of the shape of ``omega_rad_s``; an empty cascade gives ones.
    """
    w = np.asarray(omega_rad_s, dtype=np.float64)
    zi = np.exp(-1j * w * dt)
    h = np.ones(w.shape, dtype=np.complex128)
    for b0, b1, b2, _, a1, a2 in np.asarray(sos, dtype=np.float64).reshape(-1, 6):
        h *= (b0 + zi * (b1 + zi * b2)) / (1.0 + zi * (a1 + zi * a2))
    return h


class SosFilter:
    """Cascade of biquads with explicit DF-II-T state, vectorized over N instances.

    Parameters
    ----------
    sos : array (K, 6)
        Section coefficients ``[b0, b1, b2, a0, a1, a2]``; each row is normalized by its a0.
        K = 0 gives the identity.
    dt : float
        Sample period h (s); used only by ``frequency_response``.
    n_instances : int
        Number N of independent instances; inputs and outputs have shape (N,).
    start : "rest" or "steady"
        State after ``reset()`` (see module docstring).
    """

    def __init__(self, sos, dt: float = 0.001, n_instances: int = 1, *, start: str = "rest"):
        rows = np.array(sos, dtype=np.float64).reshape(-1, 6)
        if not np.all(np.isfinite(rows)):
            raise ParameterError(f"sos coefficients must be finite, got {rows.tolist()}")
        if np.any(rows[:, 3] == 0.0):
            raise ParameterError(f"sos a0 coefficients must be non-zero, got {rows[:, 3].tolist()}")
        if start not in _STARTS:
            raise ParameterError(f"start must be one of {_STARTS}, got {start!r}")
        rows = rows / rows[:, 3:4]
        dc_den = 1.0 + rows[:, 4] + rows[:, 5]
        if start == "steady" and np.any(dc_den == 0.0):
            raise ParameterError("start='steady' needs finite DC gains, got a section with a pole at z = 1")
        rows.setflags(write=False)
        self.sos = rows
        self.dt = positive(dt, "dt", " s")
        self.n_instances = instance_count(n_instances)
        self.start = start
        self._coef = [tuple(float(c) for c in r) for r in rows]
        self._dc = [float(g) for g in (rows[:, 0] + rows[:, 1] + rows[:, 2]) / np.where(dc_den == 0.0, 1.0, dc_den)]
        self._first_order = [r[2] == 0.0 and r[5] == 0.0 for r in self._coef]
        self.reset()

    @property
    def state(self) -> np.ndarray:
        """Copy of the state, shape (K, 2, N)."""
        return np.array([np.stack([s0, s1]) for s0, s1 in zip(self._s0, self._s1)]).reshape(-1, 2, self.n_instances)

    def reset(self) -> None:
        """Zero the state; with ``start="steady"`` the next sample primes it."""
        zero = np.zeros(self.n_instances)
        self._s0 = [zero] * len(self._coef)  # arrays are replaced, never written in place
        self._s1 = [zero] * len(self._coef)
        self._primed = self.start == "rest"

    def step(self, u) -> np.ndarray:
        """Advance one sample: input ``u`` of shape (N,), returns the output of shape (N,)."""
        x = instance_array(u, self.n_instances, "filter input").copy()
        s0, s1 = self._s0, self._s1
        if not self._primed:
            self._prime(x)
        for i, (b0, b1, b2, _, a1, a2) in enumerate(self._coef):
            x, s0[i], s1[i] = section_step(x, s0[i], s1[i], b0, b1, b2, a1, a2, self._first_order[i])
        return x

    def _prime(self, x: np.ndarray) -> None:
        """Set every section to the steady state of the constant input ``x`` (start="steady")."""
        for i, ((b0, _, b2, _, _, a2), g) in enumerate(zip(self._coef, self._dc)):
            x, self._s0[i], self._s1[i] = section_prime(x, b0, b2, a2, g)
        self._primed = True

    def frequency_response(self, omega_rad_s) -> np.ndarray:
        """Complex response of the discrete cascade at ``omega_rad_s`` (rad/s)."""
        return sos_response(self.sos, omega_rad_s, self.dt)
