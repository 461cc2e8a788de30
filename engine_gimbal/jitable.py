"""The equations' common arithmetic: functions written once for the numpy loop and the compiled kernel.

A function marked `@jitable` is plain Python on numbers that may be numpy arrays (the reference loop,
vectorized over instances) or floats.  The compiled kernel (`sim.timedomain.compiled`) hands every
marked function to numba, which compiles the very same source for scalars; nothing here imports
numba, so the command line starts without it.

Both paths give the same bits when the arithmetic is the same IEEE operations in the same order
(numba keeps the order: no fastmath, no fused multiply-add).  The one trap is the transcendentals:
numpy 2 evaluates float64 exp, tanh, arctan2 (and on some CPUs sin and cos) with its own SIMD code,
which differs from the C library's by an ulp or so in a fifth of the arguments, while numba calls the
C library.  So a marked function uses this module's `exp`, `tanh`, `sin`, `cos` and `atan2` (the C
library's, element by element, on arrays too) and `where` and `clip` for choices; `np.sqrt`, `+ - * /`,
`abs`, `np.maximum` and `np.minimum` are exact in both.
"""

from __future__ import annotations

import math

import numpy as np

REGISTRY: list = []  # every @jitable function, in import order (the kernel registers them with numba)


def jitable(fn):
    """Mark `fn` as compiled into the kernel as well as called from numpy (returns it unchanged)."""
    REGISTRY.append(fn)
    return fn


def _elementwise(fn, nargs: int):
    ufunc = np.frompyfunc(fn, nargs, 1)

    def apply(*args):
        if any(isinstance(a, np.ndarray) for a in args):
            return np.asarray(ufunc(*args), dtype=np.float64)
        return fn(*(float(a) for a in args))

    apply.__name__ = fn.__name__
    apply.__doc__ = f"The C library's {fn.__name__}, element by element on arrays (bit-equal to numba's)."
    return apply


exp = _elementwise(math.exp, 1)
tanh = _elementwise(math.tanh, 1)
sin = _elementwise(math.sin, 1)
cos = _elementwise(math.cos, 1)
atan2 = _elementwise(math.atan2, 2)

LIBM = {"exp": exp, "tanh": tanh, "sin": sin, "cos": cos, "atan2": atan2}  # name -> helper (the kernel's overloads)


def where(condition, a, b):
    """np.where(condition, a, b); on scalars `a if condition else b`."""
    return np.where(condition, a, b)


def clip(x, lo, hi):
    """min(max(x, lo), hi), the clip every stop and limiter uses (np.clip's values for non-NaN x)."""
    return np.minimum(np.maximum(x, lo), hi)
