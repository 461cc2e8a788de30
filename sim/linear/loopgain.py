"""The loop gain as a frequency response, from any source: the small-signal linear loop, the
amplitude-aware loop (describing functions), a measured or simulated current-injection sweep.

`LoopResponse` holds L(j omega) at the loop's break points as an (n, m, m) complex array over omega
(m loops; the rod loop today is m = 1, broken at the valve current), closed with negative feedback:
S = (I + L)^-1, T = I - S.  For a single loop this is the sweep's `open_loop_direct` channel,
-u_before/u_after of a current injection.  A source that can be evaluated anywhere (a model) carries
`evaluate`; a measured one is only known on its grid and is interpolated (`at`): amplitude (dB) and
unwrapped phase (deg) each by a monotone cubic (PCHIP) in log omega, never extrapolated.

Nothing here assumes one loop: margins (`linear.margins`) break one loop at a time with the others
closed and bound the multiloop disk margin from sigma_max.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import numpy as np
from scipy.interpolate import PchipInterpolator

from engine_gimbal.control import ControllerSpec
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.linear.balance import QuasiLinearLoop, gimbal_sine_fundamental, injection_amplitude
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.linear.loop import linear_channels
from engine_gimbal.sim.linear.statespace import StateSpace
from engine_gimbal.sim.plant.setup import Setup
from engine_gimbal.sim.plant.statics import OperatingPoint

LOOP_CURRENT = "valve_current"  # the rod loop's break point: the coil current (where a current is injected)
MODEL_POINTS = 3000  # grid of a model source, log spaced from its lowest frequency to just below Nyquist
AMPLITUDE_POINTS = 300  # grid of the amplitude-aware loop: each point is a harmonic balance; crossings are refined exactly


@dataclass(frozen=True)
class LoopResponse:
    """L(j omega) at strictly increasing omega_rad_s (rad/s): gain (n, m, m) complex, loops the m
    break points' names, source what it came from (for tables and plots).  evaluate: L at any omega
    (array (k,) -> (k, m, m)) for a model, None for data.  band_rad_s: where L is known."""

    omega_rad_s: np.ndarray
    gain: np.ndarray
    loops: tuple[str, ...]
    source: str
    evaluate: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self):
        w = np.asarray(self.omega_rad_s, float)
        g = np.asarray(self.gain, complex)
        m = len(self.loops)
        if w.ndim != 1 or w.size < 2 or np.any(w <= 0) or np.any(np.diff(w) <= 0):
            raise InputError(f"loop response ({self.source}): expected at least 2 strictly increasing frequencies "
                             f"> 0 rad/s, got {w.size}")
        if g.shape != (w.size, m, m):
            raise InputError(f"loop response ({self.source}): expected a gain of shape ({w.size}, {m}, {m}), "
                             f"got {g.shape}")
        if not np.all(np.isfinite(g)):
            k = int(np.flatnonzero(~np.isfinite(g).reshape(w.size, -1).all(axis=1))[0])
            raise InputError(f"loop response ({self.source}): expected finite values, got {g[k].ravel()[0]} at "
                             f"{w[k]:g} rad/s (a failed frequency?)")
        object.__setattr__(self, "omega_rad_s", w)
        object.__setattr__(self, "gain", g)

    @property
    def band_rad_s(self) -> tuple[float, float]:
        return float(self.omega_rad_s[0]), float(self.omega_rad_s[-1])

    @property
    def n_loops(self) -> int:
        return len(self.loops)

    @classmethod
    def single(cls, omega_rad_s, gain, source: str, loop: str = LOOP_CURRENT,
               evaluate: Callable[[np.ndarray], np.ndarray] | None = None) -> LoopResponse:
        """One loop from a complex (n,) array (and an evaluator returning (k,))."""
        g = np.asarray(gain, complex)[:, None, None]
        ev = None if evaluate is None else (lambda w: np.asarray(evaluate(w), complex)[:, None, None])
        return cls(omega_rad_s, g, (loop,), source, ev)

    def at(self, omega_rad_s) -> np.ndarray:
        """L at omega (k,) -> (k, m, m): exact for a model; for data interpolated in log omega inside
        the band (InputError outside it)."""
        w = np.atleast_1d(np.asarray(omega_rad_s, float))
        if self.evaluate is not None:
            return np.asarray(self.evaluate(w), complex).reshape(w.size, self.n_loops, self.n_loops)
        lo, hi = self.band_rad_s
        if np.any(w < lo * (1 - 1e-12)) or np.any(w > hi * (1 + 1e-12)):
            raise InputError(f"loop response ({self.source}): known from {lo:g} to {hi:g} rad/s, asked at "
                             f"{w[(w < lo) | (w > hi)][0]:g} rad/s")
        return self._interpolant(np.clip(w, lo, hi))

    @cached_property
    def _interpolant(self):
        """PCHIP in log omega per matrix entry: of log amplitude and unwrapped phase where the entry is
        never zero (a loop's own gain), else of its real and imaginary parts (a zero coupling term)."""
        x = np.log(self.omega_rad_s)
        flat = self.gain.reshape(len(x), -1)
        polar = np.all(flat != 0, axis=0)
        amp = PchipInterpolator(x, np.log(np.abs(flat[:, polar])), axis=0) if polar.any() else None
        phase = PchipInterpolator(x, np.unwrap(np.angle(flat[:, polar]), axis=0), axis=0) if polar.any() else None
        cart = (PchipInterpolator(x, np.concatenate([flat[:, ~polar].real, flat[:, ~polar].imag], axis=1), axis=0)
                if (~polar).any() else None)
        n_cart = int(np.count_nonzero(~polar))
        m = self.n_loops

        def f(w):
            u = np.log(w)
            out = np.empty((len(w), m * m), complex)
            if amp is not None:
                out[:, polar] = np.exp(amp(u) + 1j * phase(u))
            if cart is not None:
                c = cart(u)
                out[:, ~polar] = c[:, :n_cart] + 1j * c[:, n_cart:]
            return out.reshape(len(w), m, m)

        return f


def model_grid(lowest_rad_s: float, h: float, points: int = MODEL_POINTS) -> np.ndarray:
    """The grid a model source is tabulated on: log spaced from `lowest_rad_s` to 0.999 pi/h."""
    return np.geomspace(lowest_rad_s, 0.999 * np.pi / h, points)


def linear_loop(ss: StateSpace, preset: ControllerSpec, current_per_metre: float, h: float, delay: float = 0.0,
                inner_band: bool = True, lowest_rad_s: float = 0.1, source: str = "linearized") -> LoopResponse:
    """The small-signal loop gain of the sampled linear loop (`linear.loop.linear_channels`'
    open_loop_direct: the controller's small-signal response inside the e_n band, gates open), exact
    at any omega, tabulated from `lowest_rad_s` to just below the Nyquist frequency pi/h."""

    def evaluate(w):
        return linear_channels(ss, preset, current_per_metre, h, np.asarray(w, float), inner_band=inner_band,
                               delay=delay)["open_loop_direct"]

    w = model_grid(lowest_rad_s, h)
    return LoopResponse.single(w, evaluate(w), source, evaluate=evaluate)


def amplitude_loop(setup: Setup, amplitude_deg: float, point: OperatingPoint | None = None, lowest_rad_s: float = 0.1,
                   source: str | None = None, injected: bool = False) -> LoopResponse:
    """The loop gain under a command sine of amplitude_deg (gimbal angle, deg), each frequency balanced
    through the describing functions of the controller's and the plant's nonlinearities (linear.balance:
    gain band and taper, current limit, orifice law, friction, rate limit), at the operating `point`
    (default mid-stroke); `injected`: balanced instead under the current sine a current-injection
    measurement at that amplitude applies (command off; balance.injection_amplitude), the like of a
    `--measure` sweep.  Exact at any omega (one balance per frequency, the frequencies of a call balanced
    together), tabulated on AMPLITUDE_POINTS frequencies."""
    loop = QuasiLinearLoop(setup, linear_plant(setup.plant, setup.hydraulics, point=point))
    amplitude_rad, arm = np.radians(amplitude_deg), setup.plant.arm
    command_m = gimbal_sine_fundamental(amplitude_rad, arm)
    current_a = injection_amplitude(arm, amplitude_rad, setup.current_per_metre)

    def evaluate(w):
        if injected:
            return np.array([b.loop_gain for b in loop.balance_many(w, 0.0, current_a)])
        return loop.loop_gain(w, command_m)

    w = model_grid(lowest_rad_s, setup.config.simulation.control_period, AMPLITUDE_POINTS)
    return LoopResponse.single(w, evaluate(w), source or f"linearized at {amplitude_deg:g} deg", evaluate=evaluate)
