"""Small validation helpers shared by the blocks (private)."""

import math
from numbers import Real

import numpy as np

from .errors import ParameterError, ShapeError


def _fmt(value) -> str:
    """Format an offending value for a message: numbers with %g, anything else with repr."""
    if isinstance(value, Real) and not isinstance(value, bool):
        return f"{value:g}"
    return repr(value)


def real(value, name: str, unit: str = "") -> float:
    """Return ``value`` as a finite float or raise ParameterError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise ParameterError(f"{name} must be a finite number{unit}, got {_fmt(value)}")
    return float(value)


def positive(value, name: str, unit: str = "") -> float:
    """Return ``value`` as a float > 0 or raise ParameterError."""
    x = real(value, name, unit)
    if not x > 0.0:
        raise ParameterError(f"{name} must be > 0{unit}, got {_fmt(value)}")
    return x


def non_negative(value, name: str, unit: str = "") -> float:
    """Return ``value`` as a float >= 0 or raise ParameterError."""
    x = real(value, name, unit)
    if not x >= 0.0:
        raise ParameterError(f"{name} must be >= 0{unit}, got {_fmt(value)}")
    return x


def below_nyquist(omega: float, dt: float, name: str) -> float:
    """Return ``omega`` (rad/s) if it lies below the Nyquist limit pi/dt, else raise."""
    limit = math.pi / dt
    if not omega < limit:
        raise ParameterError(
            f"{name} must be below the Nyquist limit pi/dt = {limit:.1f} rad/s, got {_fmt(omega)}"
        )
    return omega


def instance_count(n, name: str = "n_instances") -> int:
    """Return ``n`` as an int >= 1 or raise ParameterError."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(f"{name} must be an integer >= 1, got {_fmt(n)}")
    return int(n)


def instance_array(value, n: int, name: str) -> np.ndarray:
    """Return ``value`` as a float64 array of shape (n,) or raise ShapeError."""
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (n,):
        raise ShapeError(f"{name}: expected an array of shape ({n},), got shape {a.shape}")
    return a
