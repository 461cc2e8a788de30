"""The frequency-response record: amplitude (dB) and phase (deg) over omega (rad/s), labelled by
channel and source.  dB and degrees are the record's edge units (what tables and plots show); the
complex value is one call away."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine_gimbal.sim.errors import InputError

# simulated: the co-simulation's stepped sines; linearized: the loop balanced at the sweep's amplitude
# (linear.balance, describing functions); small_signal: the loop linearized at rest (amplitude -> 0);
# measured: a rig record through `gimbal frf --timeseries`
SOURCES = ("simulated", "linearized", "small_signal", "measured")
SWEEP_SOURCES = SOURCES[:3]  # what a sweep writes for every channel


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
    measured table has neither.  amplitude_deg: the sweep's command amplitude (gimbal angle, deg) at each
    frequency -- one value throughout for a fixed amplitude, varying along a scheduled sweep; None where
    it is not known.
    """

    omega_rad_s: np.ndarray
    amplitude_db: np.ndarray
    phase_deg: np.ndarray | None = None
    channel: str | None = None
    source: str | None = None
    amplitude_deg: np.ndarray | None = None

    def __post_init__(self):
        omega = as_float_array(self.omega_rad_s, "omega_rad_s")
        amp = as_float_array(self.amplitude_db, "amplitude_db")
        phase = None if self.phase_deg is None else as_float_array(self.phase_deg, "phase_deg")
        if amp.shape != omega.shape or (phase is not None and phase.shape != omega.shape):
            raise InputError(f"omega_rad_s, amplitude_db and phase_deg must have one length, got {omega.size}, "
                             f"{amp.size} and {'-' if phase is None else phase.size}")
        check_grid(omega)
        command = None
        if self.amplitude_deg is not None:
            command = np.broadcast_to(as_float_array(np.atleast_1d(self.amplitude_deg), "amplitude_deg"),
                                      omega.shape).copy()
            if np.any(command <= 0.0):
                raise InputError(f"amplitude_deg must be > 0, got {command[command <= 0.0][0]:g}")
        object.__setattr__(self, "omega_rad_s", omega)
        object.__setattr__(self, "amplitude_db", amp)
        object.__setattr__(self, "phase_deg", phase)
        object.__setattr__(self, "amplitude_deg", command)

    @classmethod
    def from_complex(cls, omega_rad_s, response, channel: str | None = None, source: str | None = None,
                     amplitude_deg=None) -> FrequencyResponse:
        """From complex response values; phase unwrapped along omega (deg)."""
        h = np.asarray(response, dtype=complex)
        return cls(omega_rad_s, 20.0 * np.log10(np.abs(h)), np.unwrap(np.degrees(np.angle(h)), period=360.0),
                   channel, source, amplitude_deg)

    @property
    def fixed_amplitude_deg(self) -> float | None:
        """The command amplitude (deg) when it is one value throughout, else None (scheduled or unknown)."""
        a = self.amplitude_deg
        return None if a is None or not np.all(a == a[0]) else float(a[0])

    @property
    def curve(self) -> str:
        """The command amplitude as a label: '0.5 deg', 'scheduled 0.05-2 deg', or '' when unknown."""
        a = self.amplitude_deg
        if a is None:
            return ""
        fixed = self.fixed_amplitude_deg
        return f"{fixed:g} deg" if fixed is not None else f"scheduled {a.min():g}-{a.max():g} deg"

    def complex(self) -> np.ndarray:
        """Complex response 10^(A/20) exp(j phase); needs phase_deg."""
        if self.phase_deg is None:
            raise InputError(f"{self.label()} has no phase_deg; the complex response needs amplitude and phase")
        return 10.0 ** (self.amplitude_db / 20.0) * np.exp(1j * np.radians(self.phase_deg))

    def label(self) -> str:
        """'channel X / source Y[ at A deg]' or 'the response' (for messages)."""
        if self.channel is None and self.source is None:
            return "the response"
        at = f" at {self.curve}" if self.curve else ""
        return f"channel {self.channel!r} / source {self.source!r}{at}"
