"""The measured response a fit explains: one closed-loop channel (X_L1/X_c or X_p/X_c) at one command
amplitude, and which of its frequencies are held out of the fit.

The file is the sweep's CSV format or `omega_rad_s,amplitude_db,phase_deg` (frequency.tables); a rig's
time series becomes one through `gimbal frf --timeseries`.  Phase is needed: the loop's delay and its
valve lag show in the phase long before the amplitude.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.tables import read_frf_table, select_frf

CHANNELS = ("x_l1", "x_p")  # the closed-loop responses to the command a fit reads
SOURCE_PREFERENCE = ("measured", "simulated")  # the source taken from a sweep-format file when none is named
MAX_AMPLITUDE_DEG = 8.0  # the command stroke


@dataclass(frozen=True)
class FitData:
    """Complex response values at strictly increasing omega_rad_s (rad/s) of `channel` at a command of
    amplitude_deg (gimbal angle, deg); `holdout` marks the frequencies kept out of the fit."""

    omega_rad_s: np.ndarray
    response: np.ndarray  # complex, response / command
    channel: str
    amplitude_deg: float
    holdout: np.ndarray  # bool per frequency
    origin: str  # where the data came from (for messages and the overlay's provenance)

    @property
    def fitted(self) -> np.ndarray:
        return ~self.holdout

    @property
    def amplitude_db(self) -> np.ndarray:
        return 20.0 * np.log10(np.abs(self.response))

    @property
    def phase_deg(self) -> np.ndarray:
        return np.degrees(np.unwrap(np.angle(self.response)))


def _fmt_list(values) -> str:
    return ", ".join(f"{v:g}" for v in values)


def parse_holdout(text: str | None) -> tuple[float, ...]:
    """`--holdout LIST`: comma-separated frequencies, rad/s (none: an empty tuple)."""
    if text is None:
        return ()
    try:
        values = tuple(float(t) for t in text.split(","))
    except ValueError:
        raise InputError(f"--holdout: expected comma-separated frequencies in rad/s, got {text!r}") from None
    if not all(np.isfinite(values)) or any(v <= 0 for v in values):
        raise InputError(f"--holdout: expected frequencies > 0 rad/s, got {text!r}")
    return values


def fit_data(response: FrequencyResponse, channel: str, amplitude_deg: float | None, holdout=(),
             origin: str = "the data") -> FitData:
    """FitData from a frequency response: the command amplitude from the response (a sweep's CSV carries
    it) or `amplitude_deg`, which must agree; the held-out frequencies must be among the measured ones."""
    if channel not in CHANNELS:
        raise InputError(f"--channel: expected one of {', '.join(CHANNELS)} (a closed-loop response to the command), "
                         f"got {channel!r}")
    if response.phase_deg is None:
        raise InputError(f"{origin}: expected amplitude and phase (the fit reads both), got no phase_deg column")
    carried = response.fixed_amplitude_deg
    if response.amplitude_deg is not None and carried is None:
        raise InputError(f"{origin}: expected one command amplitude throughout, got a schedule "
                         f"({response.curve}); the fit balances the loop at one amplitude")
    if amplitude_deg is None:
        if carried is None:
            raise InputError(f"{origin}: the table does not say its command amplitude; expected --amplitude-deg")
        amplitude_deg = carried
    elif carried is not None and not np.isclose(carried, amplitude_deg, rtol=1e-6, atol=0.0):
        raise InputError(f"--amplitude-deg: expected the table's own amplitude {carried:g} deg, got {amplitude_deg:g}")
    if not (np.isfinite(amplitude_deg) and 0.0 < amplitude_deg <= MAX_AMPLITUDE_DEG):
        raise InputError(f"--amplitude-deg: expected 0 < A <= {MAX_AMPLITUDE_DEG:g} deg (the command stroke), got "
                         f"{amplitude_deg!r}")
    omega = response.omega_rad_s
    held = np.zeros(omega.shape, bool)
    for w in holdout:
        hit = np.flatnonzero(np.isclose(omega, w, rtol=1e-6, atol=0.0))
        if not hit.size:
            raise InputError(f"--holdout: expected frequencies of the data ({_fmt_list(omega)} rad/s), got {w:g}")
        held[hit] = True
    return FitData(omega.copy(), response.complex(), channel, float(amplitude_deg), held, origin)


def read_fit_data(path: str | Path, channel: str, source: str | None, amplitude_deg: float | None,
                  holdout=()) -> FitData:
    """The measured response of `channel` in a CSV of either format (see the module docstring); source
    selects among a sweep file's sources (default: measured, else simulated)."""
    path = Path(path)
    table = read_frf_table(path)
    if source is None and not (len(table) == 1 and table[0].channel is None):
        present = [r.source for r in table if r.channel == channel]
        source = next((s for s in SOURCE_PREFERENCE if s in present), None)
    if amplitude_deg is not None:
        curves = [r for r in table if r.channel == channel and r.source == source]
        if len(curves) == 1:
            amplitude_deg_sel = None  # one curve: its own amplitude is checked against the option
        else:
            amplitude_deg_sel = amplitude_deg
    else:
        amplitude_deg_sel = None
    response = select_frf(table, channel, source, where=str(path), amplitude_deg=amplitude_deg_sel)
    return fit_data(response, channel, amplitude_deg, holdout, str(path))
