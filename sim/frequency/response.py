"""The frequency-response record: amplitude (dB) and phase (deg) over omega (rad/s), labelled by
channel and source.  dB and degrees are the record's edge units (what tables and plots show); the
complex value is one call away."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine_gimbal.sim.errors import InputError

SOURCES = ("simulated", "linearized", "measured")  # measured: a rig record through `gimbal frf --timeseries`


def as_float_array(values, name: str) -> np.ndarray:
    try:
        a = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of numbers, got {type(values).__name__}") from None
    if a.ndim != 1:
        raise InputError(f"{name} must be 1-D, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite, got {a[~np.isfinite(a)][0]} at index "
                         f"{int(np.flatnonzero(~np.isfinite(a))[0])}")
    return a


def check_grid(omega: np.ndarray, name: str = "omega_rad_s") -> None:
    if omega.size and omega[0] <= 0.0:
        raise InputError(f"{name} must be > 0 rad/s, got {omega[0]:g}")
    bad = np.flatnonzero(np.diff(omega) <= 0.0)
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{name} must increase strictly, got {omega[i + 1]:g} after {omega[i]:g} (index {i + 1})")


@dataclass(frozen=True)
class FrequencyResponse:
    """Amplitude (dB) and optional phase (deg) at strictly increasing omega_rad_s (rad/s).

    channel and source label a sweep's rows (for example ``structural`` / ``simulated``); a plain
    measured table has neither.
    """

    omega_rad_s: np.ndarray
    amplitude_db: np.ndarray
    phase_deg: np.ndarray | None = None
    channel: str | None = None
    source: str | None = None

    def __post_init__(self):
        omega = as_float_array(self.omega_rad_s, "omega_rad_s")
        amp = as_float_array(self.amplitude_db, "amplitude_db")
        phase = None if self.phase_deg is None else as_float_array(self.phase_deg, "phase_deg")
        if amp.shape != omega.shape or (phase is not None and phase.shape != omega.shape):
            raise InputError(f"omega_rad_s, amplitude_db and phase_deg must have one length, got {omega.size}, "
                             f"{amp.size} and {'-' if phase is None else phase.size}")
        check_grid(omega)
        object.__setattr__(self, "omega_rad_s", omega)
        object.__setattr__(self, "amplitude_db", amp)
        object.__setattr__(self, "phase_deg", phase)

    @classmethod
    def from_complex(cls, omega_rad_s, response, channel: str | None = None,
                     source: str | None = None) -> FrequencyResponse:
        """From complex response values; phase unwrapped along omega (deg)."""
        h = np.asarray(response, dtype=complex)
        return cls(omega_rad_s, 20.0 * np.log10(np.abs(h)), np.unwrap(np.degrees(np.angle(h)), period=360.0),
                   channel, source)

    def complex(self) -> np.ndarray:
        """Complex response 10^(A/20) exp(j phase); needs phase_deg."""
        if self.phase_deg is None:
            raise InputError(f"{self.label()} has no phase_deg; the complex response needs amplitude and phase")
        return 10.0 ** (self.amplitude_db / 20.0) * np.exp(1j * np.radians(self.phase_deg))

    def label(self) -> str:
        """'channel X / source Y' or 'the response' (for messages)."""
        if self.channel is None and self.source is None:
            return "the response"
        return f"channel {self.channel!r} / source {self.source!r}"
