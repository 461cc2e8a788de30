"""Command and injection sources of the co-simulation: picklable records t (s) -> values (N,).

One record, `Waveform`, describes every built-in source, instance by instance: a value G(a s(t)) with
a unit shape s (off, constant, a sine, or a sine that starts with a half-cosine ramp over its first
period, so the loop is not kicked), an amplitude a, and G = R sin(.) when it is a gimbal angle taken
through the geometry at arm R (control.rod_command), or the identity for a rod position or a current.
Both co-simulations evaluate it with the same shared functions (`ramped_sine`, `sine`, rod_command),
so the compiled kernel reads a Waveform as data.  Any other callable t -> (N,) values is a valid source
for the numpy loop (`--engine reference`) only.  Frequencies of sines a digital loop samples must lie
below its Nyquist limit pi / h.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine_gimbal.control import rod_command
from engine_gimbal.jitable import cos, jitable, sin, where
from engine_gimbal.sim.errors import InputError

OFF, CONSTANT, SINE, RAMPED_SINE = 0, 1, 2, 3  # Waveform.shape codes
SHAPES = {OFF: "off", CONSTANT: "constant", SINE: "sine", RAMPED_SINE: "ramped sine"}


def validate_frequencies(freqs, control_period: float) -> tuple[float, ...]:
    """Distinct frequencies in (0, pi/h) rad/s, as floats; InputError naming the first bad one."""
    nyquist = np.pi / control_period
    out = []
    for w in freqs:
        if not np.isfinite(w) or w <= 0:
            raise InputError(f"frequency: expected a value > 0 rad/s, got {w!r}")
        if w >= nyquist:
            raise InputError(f"frequency: expected below the control Nyquist limit pi/h = {nyquist:.1f} rad/s, got {w!r}")
        out.append(float(w))
    if len(set(out)) != len(out):
        raise InputError("frequencies: expected distinct values, got a repeated one")
    return tuple(out)


@jitable
def sine(t, omega):
    """sin(omega t)."""
    return sin(omega * t)


@jitable
def ramped_sine(t, omega):
    """r(t) sin(omega t), r a half-cosine ramp from 0 to 1 over the first period 2 pi / omega."""
    ramp_t = 2 * np.pi / omega
    ramp = where(t < ramp_t, 0.5 - 0.5 * cos(np.pi * np.minimum(t / ramp_t, 1.0)), 1.0)
    return ramp * sin(omega * t)


@dataclass(frozen=True, eq=False)
class Waveform:
    """Per instance (arrays of shape (N,)): value = G(amplitude * s(t)); shape codes OFF (0), CONSTANT
    (s = 1), SINE (sin omega t) and RAMPED_SINE (the ramp over the first period, then the sine); G =
    arm sin(.) where arm > 0 (a gimbal angle in rad to rod metres), the identity where arm = 0 (a rod
    position in m, or a current in A).  OFF gives exactly 0."""

    shape: np.ndarray
    amplitude: np.ndarray
    omega: np.ndarray
    arm: np.ndarray

    def __post_init__(self):
        arrays = [np.atleast_1d(np.asarray(getattr(self, k), dtype=int if k == "shape" else float))
                  for k in ("shape", "amplitude", "omega", "arm")]
        n = max(len(a) for a in arrays)
        for k, a in zip(("shape", "amplitude", "omega", "arm"), arrays):
            object.__setattr__(self, k, np.broadcast_to(a, (n,)).copy())
        if not np.isin(self.shape, tuple(SHAPES)).all():
            raise ValueError(f"waveform: expected shape codes {SHAPES}, got {self.shape.tolist()}")
        moving = (self.shape == SINE) | (self.shape == RAMPED_SINE)
        if not (np.all(self.omega[moving] > 0) and np.all(np.isfinite(self.amplitude)) and np.all(self.arm >= 0)):
            raise ValueError("waveform: expected omega > 0 rad/s for sines, finite amplitudes and arms >= 0 m")

    def __len__(self) -> int:
        return len(self.shape)

    def __call__(self, t: float) -> np.ndarray:
        out = np.zeros(len(self))
        for code, unit in ((CONSTANT, None), (SINE, sine), (RAMPED_SINE, ramped_sine)):
            k = np.flatnonzero(self.shape == code)
            if k.size:
                value = self.amplitude[k] if unit is None else self.amplitude[k] * unit(t, self.omega[k])
                geometry = self.arm[k] > 0.0
                out[k] = np.where(geometry, rod_command(value, self.arm[k]), value)
        return out

    def instance(self, j: int) -> Waveform:
        """Instance j alone."""
        return Waveform(self.shape[j:j + 1], self.amplitude[j:j + 1], self.omega[j:j + 1], self.arm[j:j + 1])

    @staticmethod
    def stack(parts) -> Waveform:
        """The instances of several waveforms, in order."""
        return Waveform(*(np.concatenate([getattr(p, k) for p in parts]) for k in ("shape", "amplitude", "omega", "arm")))

    def __eq__(self, other) -> bool:
        return isinstance(other, Waveform) and all(np.array_equal(getattr(self, k), getattr(other, k))
                                                   for k in ("shape", "amplitude", "omega", "arm"))

    def __hash__(self) -> int:
        return hash(tuple(tuple(getattr(self, k).tolist()) for k in ("shape", "amplitude", "omega", "arm")))


def off(n: int = 1) -> Waveform:
    """No source: exactly 0 on n instances."""
    return Waveform(np.full(n, OFF), np.zeros(n), np.zeros(n), np.zeros(n))


def gimbal_sine(omega_rad_s, amplitude_rad: float, arm_m: float, ramp: bool = True) -> Waveform:
    """X_c = R sin(theta_a s(t)) per omega (m), s the ramped sine (or the plain one)."""
    w = np.atleast_1d(np.asarray(omega_rad_s, float))
    return Waveform(np.full(len(w), RAMPED_SINE if ramp else SINE), amplitude_rad, w, arm_m)


def gimbal_step(angle_rad: float, arm_m: float) -> Waveform:
    """X_c = R sin(theta) from t = 0 (m)."""
    return Waveform(CONSTANT, angle_rad, 0.0, arm_m)


def current_sine(omega_rad_s, amplitude_a: float, ramp: bool = True) -> Waveform:
    """i = i_a s(t) per omega (A): a current injected at the plant input to measure the loop gain."""
    w = np.atleast_1d(np.asarray(omega_rad_s, float))
    return Waveform(np.full(len(w), RAMPED_SINE if ramp else SINE), amplitude_a, w, 0.0)


def rod_sine(amplitude_m: float, omega_rad_s: float) -> Waveform:
    """X_c = a sin(omega t) (m), no ramp: a rod-position sine."""
    return Waveform(SINE, amplitude_m, omega_rad_s, 0.0)


def rod_step(x_m: float) -> Waveform:
    """X_c = x from t = 0 (m)."""
    return Waveform(CONSTANT, x_m, 0.0, 0.0)
