"""Describing functions of the controller's amplitude-dependent elements: the gain each one has for the
first harmonic of a sine, as a function of the sine's amplitude (closed forms).

* `gain_band`: Eq. 21's proportional term, f_K K_p e for |e| <= e_n and K_p e beyond -- a jump at the
  band's edge, so its describing function falls from f_K K_p to K_p as the error leaves the band;
* `error_taper`: the Eq. 25 gate times the error, g(e) e, which the integral accumulates (1 inside a,
  tapering to 0 at a + b);
* `rate_limiter`: the command limiter's rate limit (control.CommandLimiter) on a command sine -- complex:
  a limited sine lags and shrinks.

Amplitudes are first-harmonic peaks in metres of rod travel (the controller's units), velocities in m/s,
frequencies in rad/s.  All take arrays.
"""

import numpy as np
from scipy.optimize import brentq

__all__ = ["gain_band", "error_taper", "rate_limiter"]


def _band_fraction(amplitude, edge):
    """(2/pi)(t - sin t cos t), t = asin(min(1, edge / amplitude)): the describing function of the window
    y = x for |x| <= edge, 0 beyond (1 while the sine stays inside)."""
    a = np.maximum(np.asarray(amplitude, float), 1e-300)
    t = np.arcsin(np.minimum(1.0, edge / a))
    return (2.0 / np.pi) * (t - np.sin(t) * np.cos(t))


def gain_band(amplitude_m, k_p: float, f_k: float, e_n_m: float):
    """Gain (dimensionless, v/e) of Eq. 21's proportional term for an error sine of `amplitude_m` (m):
    K_p [1 + (f_K - 1) w(E)], w the window's describing function of the band |e| <= e_n (`_band_fraction`);
    f_K K_p while E <= e_n, K_p as E grows far beyond it."""
    if e_n_m == 0.0:
        return np.full(np.shape(amplitude_m), float(k_p)) if np.ndim(amplitude_m) else float(k_p)
    return k_p * (1.0 + (f_k - 1.0) * _band_fraction(amplitude_m, e_n_m))


def _s2(t):
    return 0.5 * t - 0.25 * np.sin(2.0 * t)  # integral of sin^2


def _s3(t):
    return -np.cos(t) + np.cos(t) ** 3 / 3.0  # integral of sin^3


def error_taper(amplitude_m, a_m: float, b_m: float):
    """Gain (dimensionless, 0..1) of the gated integrand g(e) e of Eq. 25 for an error sine of
    `amplitude_m` (m): g = 1 for |e| <= a, (a + b - |e|) / b up to a + b, 0 beyond.  1 while E <= a; the
    integral's describing function is K_in times this."""
    e = np.maximum(np.asarray(amplitude_m, float), 1e-300)
    ta = np.arcsin(np.minimum(1.0, a_m / e))
    tb = np.arcsin(np.minimum(1.0, (a_m + b_m) / e))
    inner = e * _s2(ta)
    ramp = (a_m + b_m) * e / b_m * (_s2(tb) - _s2(ta)) - e * e / b_m * (_s3(tb) - _s3(ta))
    return 4.0 / (np.pi * e) * (inner + ramp)


def _rate_limited(rho: float) -> complex:
    """Describing function of a rate limit rho = r / (A omega) < 1 on the sine A sin(theta) (theta = omega t).

    The limited output follows the sine where its slope is within the limit and ramps at the limit
    (rho A per radian) elsewhere.  Half-wave symmetric: on the half period [t_m, t_m + pi] it follows the
    sine up to t_a = pi - acos(rho) (where the falling sine becomes too steep), then ramps down until it
    meets the sine again at t_m + pi: sin t_a + sin t_m = rho (t_m + pi - t_a).  Below
    rho = 2 / sqrt(4 + pi^2) it never catches the sine: a triangle of peak rho pi A / 2 whose turns lie
    on the sine."""
    t_a = np.pi - np.arccos(rho)
    if 2.0 * np.sqrt(1.0 - rho * rho) > rho * np.pi:  # a triangle wave
        return complex(4.0 * rho / np.pi * np.exp(-1j * (0.5 * np.pi - np.arcsin(0.5 * np.pi * rho))))
    t_m = brentq(lambda t: np.sin(t_a) + np.sin(t) - rho * (t + np.pi - t_a), np.arccos(rho), t_a, xtol=1e-15)
    t_e = t_m + np.pi
    c0 = np.sin(t_a) + rho * t_a  # the ramp is c0 - rho theta (per unit A)

    def ramp_sin(t):  # integral of (c0 - rho t) sin t
        return -c0 * np.cos(t) - rho * (np.sin(t) - t * np.cos(t))

    def ramp_cos(t):  # integral of (c0 - rho t) cos t
        return c0 * np.sin(t) - rho * (np.cos(t) + t * np.sin(t))

    b1 = _s2(t_a) - _s2(t_m) + ramp_sin(t_e) - ramp_sin(t_a)
    a1 = 0.5 * (np.sin(t_a) ** 2 - np.sin(t_m) ** 2) + ramp_cos(t_e) - ramp_cos(t_a)
    return complex(2.0 / np.pi * (b1 + 1j * a1))


def rate_limiter(amplitude_m, omega_rad_s, rate_m_s: float):
    """Complex gain (output fundamental over input, dimensionless) of a rate limit `rate_m_s` (m/s) on the
    command sine A sin(omega t) of amplitude `amplitude_m` (m) at `omega_rad_s` (rad/s): 1 while
    A omega <= rate, then smaller and lagging (`_rate_limited`; a continuous-time limit, which the
    limiter's per-cycle clip approaches while omega h << 1)."""
    a, w = np.broadcast_arrays(np.asarray(amplitude_m, float), np.asarray(omega_rad_s, float))
    rho = np.where(a * w > 0.0, rate_m_s / np.where(a * w > 0.0, a * w, 1.0), np.inf)
    out = np.array([1.0 + 0j if r >= 1.0 else _rate_limited(float(r)) for r in rho.ravel()]).reshape(rho.shape)
    return out if out.shape else complex(out)
