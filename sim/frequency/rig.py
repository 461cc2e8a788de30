"""A measured stepped-sine record (the rig's time series) through the same estimator as the simulated
sweep, so measured and simulated data are processed identically.

Record format (CSV, header first; blank and '#' lines skipped): `time_s`, `omega_rad_s` (the
frequency of the segment the sample belongs to), `command`, and one or more response columns, each
becoming a channel of that name (response / command, e.g. `x_p`, `x_l1`; any one consistent unit).
One segment per frequency: the rows of one omega_rad_s, contiguous, time increasing (each segment may
start its own clock).  Per segment the last `measure_periods` whole periods (default 4, the sweep's)
are fitted by timedomain.measures.sine_fit -- sin, cos, constant and trend, least squares -- exactly as
`gimbal sweep` fits its instances; the response's phasor over the command's is the channel's value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.tables import read_rows
from engine_gimbal.sim.timedomain.measures import sine_fit, whole_periods

REQUIRED = ("time_s", "omega_rad_s", "command")
MEASURE_PERIODS = 4  # the sweep's (frequency.sweep.SweepJob.measure_periods)


@dataclass(frozen=True)
class Record:
    """A stepped-sine record: per column a 1-D array, the response columns' names, and the segments'
    frequencies (rad/s) with their row slices."""

    columns: dict
    responses: tuple[str, ...]
    segments: tuple[tuple[float, slice], ...]


def _rows(path: Path) -> tuple[list[str], list[tuple[int, list[float]]]]:
    """The header and (line number, values) of every data line (tables.read_rows), each a finite number."""
    header, fields_of = read_rows(path, "time-series")
    rows = []
    for lineno, fields in fields_of:
        bad = next((f for f in fields if not _is_number(f)), None)
        if bad is not None:
            raise InputError(f"{path}, line {lineno}: expected numbers, got {bad!r}")
        values = [float(f) for f in fields]
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{path}, line {lineno}: expected finite numbers, got {','.join(fields)!r}")
        rows.append((lineno, values))
    return header, rows


def _segments(path: Path, omega: np.ndarray, t: np.ndarray, lines: list[int]) -> tuple[tuple[float, slice], ...]:
    """Contiguous runs of one frequency, each with time increasing."""
    starts = [0] + [k for k in range(1, len(omega)) if omega[k] != omega[k - 1]]
    seen, segments = set(), []
    for a, b in zip(starts, starts[1:] + [len(omega)]):
        w = float(omega[a])
        if w <= 0:
            raise InputError(f"{path}, line {lines[a]}: expected omega_rad_s > 0, got {w:g}")
        if w in seen:
            raise InputError(f"{path}, line {lines[a]}: expected one contiguous segment per frequency, got {w:g} rad/s "
                             f"again")
        seen.add(w)
        bad = np.flatnonzero(np.diff(t[a:b]) <= 0)
        if bad.size:
            k = a + int(bad[0]) + 1
            raise InputError(f"{path}, line {lines[k]}: expected time_s increasing within a segment, got {t[k]:g} after "
                             f"{t[k - 1]:g}")
        segments.append((w, slice(a, b)))
    return tuple(segments)


def read_record(path: str | Path) -> Record:
    """A stepped-sine record (see the module docstring); InputError naming the line on anything else."""
    path = Path(path)
    header, rows = _rows(path)
    missing = [c for c in REQUIRED if c not in header]
    responses = tuple(c for c in header if c not in REQUIRED)
    if missing or not responses or len(set(header)) != len(header):
        raise InputError(f"{path}: expected columns {','.join(REQUIRED)} and one or more response columns (each "
                         f"named once), got {','.join(header)}")
    if not rows:
        raise InputError(f"{path}: no data rows after the header")
    data = np.array([v for _, v in rows])
    cols = {name: data[:, k] for k, name in enumerate(header)}
    return Record(cols, responses, _segments(path, cols["omega_rad_s"], cols["time_s"], [n for n, _ in rows]))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def record_responses(record: Record, measure_periods: int = MEASURE_PERIODS, source: str = "measured",
                     where: str = "the record") -> list[FrequencyResponse]:
    """One FrequencyResponse per response column over the segments' frequencies (sorted), each point
    the phasor of the response over the command's on the segment's last `measure_periods` whole periods."""
    if measure_periods < 1:
        raise InputError(f"--measure-periods: expected at least 1, got {measure_periods}")
    ratios = {name: [] for name in record.responses}
    omegas = []
    for w, rows in sorted(record.segments, key=lambda s: s[0]):
        t = record.columns["time_s"][rows]
        period = 2 * np.pi / w
        step = t[1] - t[0] if len(t) > 1 else 0.0
        span = t[-1] + step - t[0]
        if span < measure_periods * period * (1 - 1e-9):
            raise InputError(f"{where}: the {w:g} rad/s segment lasts {span:.4g} s, expected at least {measure_periods} "
                             f"periods ({measure_periods * period:.4g} s)")
        sel = whole_periods(t, w, t[-1] + step - measure_periods * period)
        tt = t[sel]
        command = sine_fit(tt, record.columns["command"][rows][sel], w)
        if command == 0:
            raise InputError(f"{where}: the command of the {w:g} rad/s segment has no sine at that frequency")
        omegas.append(w)
        for name in record.responses:
            ratios[name].append(sine_fit(tt, record.columns[name][rows][sel], w) / command)
    return [FrequencyResponse.from_complex(np.array(omegas), np.array(v), name, source) for name, v in ratios.items()]
