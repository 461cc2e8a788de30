"""Frequency-response tables: CSV reading and writing, and comparison tolerances.

Two response formats (header line first; blank lines and lines starting with '#' are skipped):

* sweep format, ``omega_rad_s,amplitude_deg,channel,source,amplitude_db,phase_deg`` -- one row per
  frequency, command amplitude (gimbal angle, deg), channel and source; source is one of `SOURCES`.
  The rows of one channel and source form one curve if their frequencies increase strictly (a fixed
  amplitude, or an amplitude schedule whose amplitude_deg varies along it), else one curve per
  amplitude (a family: every amplitude over the same frequencies).  The earlier format without the
  amplitude_deg column is still read (amplitudes unknown);
* plain (measured) format, ``omega_rad_s,amplitude_db[,phase_deg]``.

Tolerance tables: ``omega_rad_s,amplitude_tol_db[,phase_tol_deg]``.  Frequencies are in rad/s,
amplitudes in dB (20 log10), phases in degrees; inside the code everything else is SI.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine_gimbal.sim import paper
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import SOURCES, FrequencyResponse, as_float_array, check_grid
from engine_gimbal.sim.io import write_atomic

SWEEP_COLUMNS = ("omega_rad_s", "amplitude_deg", "channel", "source", "amplitude_db", "phase_deg")
LEGACY_SWEEP_COLUMNS = ("omega_rad_s", "channel", "source", "amplitude_db", "phase_deg")  # before amplitude_deg
PLAIN_COLUMNS = ("omega_rad_s", "amplitude_db")  # optionally followed by phase_deg
TOLERANCE_COLUMNS = ("omega_rad_s", "amplitude_tol_db")  # optionally followed by phase_tol_deg


@dataclass(frozen=True)
class Tolerances:
    """Allowed |difference| per frequency: amplitude (dB) and optional phase (deg) at omega_rad_s (rad/s)."""

    omega_rad_s: np.ndarray
    amplitude_tol_db: np.ndarray
    phase_tol_deg: np.ndarray | None = None
    origin: str = "tolerance table"

    def __post_init__(self):
        omega = as_float_array(self.omega_rad_s, "omega_rad_s")
        amp = as_float_array(self.amplitude_tol_db, "amplitude_tol_db")
        phase = None if self.phase_tol_deg is None else as_float_array(self.phase_tol_deg, "phase_tol_deg")
        if amp.shape != omega.shape or (phase is not None and phase.shape != omega.shape):
            raise InputError("omega_rad_s, amplitude_tol_db and phase_tol_deg must have one length")
        check_grid(omega)
        for name, a in (("amplitude_tol_db", amp), ("phase_tol_deg", phase)):
            if a is not None and np.any(a <= 0.0):
                raise InputError(f"{name} must be > 0, got {a[a <= 0.0][0]:g}")
        for name, a in (("omega_rad_s", omega), ("amplitude_tol_db", amp), ("phase_tol_deg", phase)):
            if a is not None:
                a.setflags(write=False)
                object.__setattr__(self, name, a)

    def at(self, omega_rad_s) -> tuple[np.ndarray, np.ndarray | None]:
        """Tolerances at the given frequencies, which must be listed (relative match 1e-9)."""
        w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        idx = np.array([int(np.argmin(np.abs(self.omega_rad_s - x))) for x in w], dtype=int)
        missing = w[~np.isclose(self.omega_rad_s[idx], w, rtol=1e-9, atol=0.0)]
        if missing.size:
            raise InputError(f"{self.origin} lists no tolerance at {_fmt_list(missing)} rad/s; it covers "
                             f"{_fmt_list(self.omega_rad_s)} rad/s")
        return self.amplitude_tol_db[idx], None if self.phase_tol_deg is None else self.phase_tol_deg[idx]


@dataclass(frozen=True)
class AmplitudeSchedule:
    """A sweep's command amplitude over frequency (the rig practice of smaller sines at higher frequency):
    gimbal-angle amplitudes amplitude_deg (deg, > 0) at strictly increasing omega_rad_s (rad/s), read
    between rows linearly in log omega and log amplitude, held beyond the first and the last row."""

    omega_rad_s: tuple[float, ...]
    amplitude_deg: tuple[float, ...]
    origin: str = "amplitude schedule"

    def __post_init__(self):
        omega = as_float_array(self.omega_rad_s, "omega_rad_s")
        amp = as_float_array(self.amplitude_deg, "amplitude_deg")
        if amp.shape != omega.shape or omega.size < 1:
            raise InputError(f"{self.origin}: expected one amplitude_deg per omega_rad_s and at least one row, got "
                             f"{omega.size} and {amp.size}")
        check_grid(omega)
        if np.any(amp <= 0.0):
            raise InputError(f"{self.origin}: amplitude_deg must be > 0, got {amp[amp <= 0.0][0]:g}")
        object.__setattr__(self, "omega_rad_s", tuple(map(float, omega)))
        object.__setattr__(self, "amplitude_deg", tuple(map(float, amp)))

    def at(self, omega_rad_s) -> np.ndarray:
        """The amplitudes (deg) at the given frequencies (rad/s)."""
        w = np.log(np.atleast_1d(np.asarray(omega_rad_s, float)))
        return np.exp(np.interp(w, np.log(self.omega_rad_s), np.log(self.amplitude_deg)))


SCHEDULE_COLUMNS = ("omega_rad_s", "amplitude_deg")


def read_amplitude_schedule(path: str | Path) -> AmplitudeSchedule:
    """An amplitude schedule ``omega_rad_s,amplitude_deg`` (rad/s strictly increasing, deg > 0; '#' lines
    and blank lines skipped); InputError naming the line and what it holds."""
    path = Path(path)
    header, rows = read_rows(path, "amplitude schedule")
    if set(header) != set(SCHEDULE_COLUMNS):
        raise _columns_error(path, ",".join(SCHEDULE_COLUMNS), header, SCHEDULE_COLUMNS)
    if not rows:
        raise InputError(f"{path}: no data rows after the header; at least 1 frequency expected")
    col = {name: i for i, name in enumerate(header)}
    omega = [_number(f[col["omega_rad_s"]], path, line, "omega_rad_s") for line, f in rows]
    amp = [_number(f[col["amplitude_deg"]], path, line, "amplitude_deg") for line, f in rows]
    lines = [line for line, _ in rows]
    _check_increasing(path, omega, lines, "")
    bad = next((k for k, a in enumerate(amp) if a <= 0.0), None)
    if bad is not None:
        raise InputError(f"{path}, line {lines[bad]}, column amplitude_deg: expected an amplitude > 0 deg, got "
                         f"{amp[bad]:g}")
    return AmplitudeSchedule(tuple(omega), tuple(amp), origin=str(path))


# Paper Table 2: amplitude tolerances of the structural (X_L1/X_p) model identification.
TABLE2_TOLERANCES = Tolerances(
    omega_rad_s=np.array([w for w, _ in paper.TABLE2_TOLERANCES]),
    amplitude_tol_db=np.array([tol for _, tol in paper.TABLE2_TOLERANCES]),
    origin="the built-in tolerances (paper Table 2)",
)


def _fmt_list(values, limit: int = 12) -> str:
    vals = [f"{v:g}" for v in values]
    return ", ".join(vals if len(vals) <= limit else vals[:limit] + [f"... ({len(vals)} in all)"])


# ---- reading -------------------------------------------------------------------------------------

def read_rows(path: Path, what: str) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header names and (line number, fields) of each data line; '#' lines and blank lines skipped."""
    if not path.is_file():
        raise InputError(f"{what} file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8-sig")  # tolerate a byte-order mark (spreadsheet exports)
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what} file {path}: {exc}") from None
    header, rows = None, []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        fields = [f.strip() for f in next(csv.reader([line]))]
        if header is None:
            header = fields
        else:
            if len(fields) != len(header):
                raise InputError(f"{path}, line {lineno}: expected {len(header)} fields ({','.join(header)}), "
                                 f"got {len(fields)}")
            rows.append((lineno, fields))
    if header is None:
        raise InputError(f"{what} file {path} is empty; expected a header line")
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise InputError(f"{path}: column {', '.join(dupes)} appears more than once in the header")
    return header, rows


def _number(cell: str, path: Path, lineno: int, column: str) -> float:
    try:
        x = float(cell)
    except ValueError:
        raise InputError(f"{path}, line {lineno}, column {column}: expected a number, got {cell!r}") from None
    if not math.isfinite(x):
        raise InputError(f"{path}, line {lineno}, column {column}: expected a finite number, got {cell!r}")
    return x


def _columns_error(path: Path, expected: str, header: list[str], required: tuple[str, ...],
                   optional: tuple[str, ...] = ()) -> InputError:
    missing = [c for c in required if c not in header]
    extra = [c for c in header if c not in required + optional]
    detail = "; ".join(p for p in (f"missing {', '.join(missing)}" if missing else "",
                                   f"unexpected {', '.join(extra)}" if extra else "") if p)
    return InputError(f"{path}: expected columns {expected}, got {','.join(header) or '(none)'} ({detail})")


def _check_increasing(path: Path, omegas: list[float], lines: list[int], where: str) -> None:
    for k, (w, line) in enumerate(zip(omegas, lines)):
        if w <= 0.0:
            raise InputError(f"{path}, line {line}: omega_rad_s must be > 0, got {w:g}")
        if k and w <= omegas[k - 1]:
            raise InputError(f"{path}, line {line}: omega_rad_s must increase strictly{where}, got {w:g} "
                             f"after {omegas[k - 1]:g}")


def _table_format(path: Path, header: list[str]) -> str:
    """'sweep' or 'plain' from a header; InputError naming the columns that are missing or unexpected."""
    sweep_expected = ",".join(SWEEP_COLUMNS)
    plain_expected = "omega_rad_s,amplitude_db[,phase_deg]"
    hs = set(header)
    if hs == set(SWEEP_COLUMNS):
        return "sweep"
    if hs == set(LEGACY_SWEEP_COLUMNS):
        return "legacy"
    if hs in (set(PLAIN_COLUMNS), set(PLAIN_COLUMNS) | {"phase_deg"}):
        return "plain"
    if hs & {"channel", "source"}:
        columns = SWEEP_COLUMNS if "amplitude_deg" in hs else LEGACY_SWEEP_COLUMNS
        raise _columns_error(path, ",".join(columns), header, columns)
    if hs & {"omega_rad_s", "amplitude_db", "phase_deg"}:
        raise _columns_error(path, plain_expected, header, PLAIN_COLUMNS, ("phase_deg",))
    raise InputError(f"{path}: header {','.join(header)} matches neither the sweep format ({sweep_expected}) "
                     f"nor the plain format ({plain_expected})")


MIN_CURVE_POINTS = 2  # a response read as a curve (compare, identify interpolate or fit it) needs two frequencies


def read_frf_table(path: str | Path, min_frequencies: int = MIN_CURVE_POINTS) -> list[FrequencyResponse]:
    """All responses in a CSV file: one per curve (channel, source and command amplitude) in file order
    for the sweep format, a single unlabelled one for the plain format.  The format is detected from the
    header.  Each must hold at least `min_frequencies`: two where a curve is needed (the default), one for
    a sweep's own result (a one-frequency sweep is a spot check)."""
    path = Path(path)
    header, rows = read_rows(path, "frequency-response")
    fmt = _table_format(path, header)
    col = {name: i for i, name in enumerate(header)}
    has_phase = "phase_deg" in col
    names = ("omega_rad_s", "amplitude_db") + (("phase_deg",) if has_phase else ()) + (
        ("amplitude_deg",) if fmt == "sweep" else ())
    groups: dict[tuple[str | None, str | None], dict[str, list]] = {}
    for lineno, fields in rows:
        key = (None, None)
        if fmt != "plain":
            key = (fields[col["channel"]], fields[col["source"]])
            if not key[0]:
                raise InputError(f"{path}, line {lineno}, column channel: expected a channel name, got ''")
            if key[1] not in SOURCES:
                raise InputError(f"{path}, line {lineno}, column source: expected one of {', '.join(SOURCES)}, "
                                 f"got {key[1]!r}")
        g = groups.setdefault(key, {"line": [], **{n: [] for n in names}})
        g["line"].append(lineno)
        for name in names:
            g[name].append(_number(fields[col[name]], path, lineno, name))
    need = f"at least {min_frequencies} expected"
    if not groups:
        raise InputError(f"{path}: no data rows after the header; {need}")
    out = []
    for (channel, source), g in groups.items():
        for curve in _curves(g, fmt == "sweep"):
            where = "" if fmt == "plain" else f" within channel {channel!r} / source {source!r}" + (
                f" at {curve['amplitude_deg'][0]:g} deg" if "split" in curve else "")
            if len(curve["line"]) < min_frequencies:
                raise InputError(f"{path}: {len(curve['line'])} frequency{where}, {need} (a curve to compare with "
                                 f"or fit needs {MIN_CURVE_POINTS})")
            _check_increasing(path, curve["omega_rad_s"], curve["line"], where)
            out.append(FrequencyResponse(np.array(curve["omega_rad_s"]), np.array(curve["amplitude_db"]),
                                         np.array(curve["phase_deg"]) if has_phase else None, channel, source,
                                         np.array(curve["amplitude_deg"]) if fmt == "sweep" else None))
    return out


def _curves(group: dict, amplitudes: bool) -> list[dict]:
    """The curves of one channel and source: the whole group if its frequencies increase strictly (or
    there are no amplitudes), else one per amplitude_deg value in order of appearance (marked 'split')."""
    w = group["omega_rad_s"]
    if not amplitudes or all(b > a for a, b in zip(w[:-1], w[1:])):
        return [group]
    out: dict[float, dict] = {}
    for k, a in enumerate(group["amplitude_deg"]):
        c = out.setdefault(a, {"split": True, **{n: [] for n in group}})
        for n in group:
            c[n].append(group[n][k])
    return list(out.values())


def _choose(present: list[str], wanted: str | None, kind: str, where: str) -> str:
    if wanted is None:
        if len(present) > 1:
            raise InputError(f"{where} holds several {kind}s ({', '.join(present)}); select one with --{kind}")
        return present[0]
    if wanted not in present:
        raise InputError(f"{where} has no {kind} {wanted!r}; {kind}s present: {', '.join(present)}")
    return wanted


def select_frf(responses: list[FrequencyResponse], channel: str | None = None, source: str | None = None,
               where: str = "the table", amplitude_deg: float | None = None) -> FrequencyResponse:
    """The response of one channel, source and command amplitude (deg).  None selects the only one
    present, else is an error.  A plain (unlabelled) table has a single response, returned whatever
    channel/source ask for."""
    if len(responses) == 1 and responses[0].channel is None:
        return responses[0]
    ch = _choose(list(dict.fromkeys(r.channel for r in responses)), channel, "channel", where)
    of_channel = [r for r in responses if r.channel == ch]
    src = _choose(list(dict.fromkeys(r.source for r in of_channel)), source, "source", f"{where} channel {ch!r}")
    curves = [r for r in of_channel if r.source == src]
    if len(curves) == 1 and amplitude_deg is None:
        return curves[0]
    labels = ", ".join(r.curve or "unknown" for r in curves)
    if amplitude_deg is None:
        raise InputError(f"{where} channel {ch!r} / source {src!r} holds several amplitudes ({labels}); select one "
                         f"with --amplitude-deg")
    hit = [r for r in curves if r.fixed_amplitude_deg is not None
           and np.isclose(r.fixed_amplitude_deg, amplitude_deg, rtol=1e-9, atol=0.0)]
    if not hit:
        raise InputError(f"{where} channel {ch!r} / source {src!r} has no curve at {amplitude_deg:g} deg; "
                         f"amplitudes present: {labels}")
    return hit[0]


def read_frf(path: str | Path, channel: str | None = None, source: str | None = None,
             amplitude_deg: float | None = None) -> FrequencyResponse:
    """One response from a CSV file of either format (see the module docstring).

    channel, source and amplitude_deg select among a sweep file's curves; when omitted, the file must hold
    only one.  They are ignored for a plain file (it has no labels).
    """
    return select_frf(read_frf_table(path), channel, source, where=str(path), amplitude_deg=amplitude_deg)


def read_tolerances(path: str | Path) -> Tolerances:
    """A tolerance table ``omega_rad_s,amplitude_tol_db[,phase_tol_deg]`` (rad/s, dB, deg; tolerances > 0)."""
    path = Path(path)
    header, rows = read_rows(path, "tolerance")
    known = TOLERANCE_COLUMNS + ("phase_tol_deg",)
    if set(header) not in (set(TOLERANCE_COLUMNS), set(known)):
        raise _columns_error(path, "omega_rad_s,amplitude_tol_db[,phase_tol_deg]", header, TOLERANCE_COLUMNS,
                            ("phase_tol_deg",))
    if not rows:
        raise InputError(f"{path}: no data rows after the header; at least 1 frequency expected")
    col = {name: i for i, name in enumerate(header)}
    names = [c for c in known if c in col]
    values = {n: [_number(f[col[n]], path, line, n) for line, f in rows] for n in names}
    lines = [line for line, _ in rows]
    _check_increasing(path, values["omega_rad_s"], lines, "")
    for n in names[1:]:
        bad = next((line for line, v in zip(lines, values[n]) if v <= 0.0), None)
        if bad is not None:
            raise InputError(f"{path}, line {bad}, column {n}: expected a tolerance > 0, "
                             f"got {values[n][lines.index(bad)]:g}")
    return Tolerances(np.array(values["omega_rad_s"]), np.array(values["amplitude_tol_db"]),
                      np.array(values["phase_tol_deg"]) if "phase_tol_deg" in values else None, origin=str(path))


# ---- writing -------------------------------------------------------------------------------------

def _check_label(value, kind: str) -> str:
    if not isinstance(value, str) or not value or value != value.strip() or any(c in value for c in ',"\n\r#'):
        raise InputError(f"{kind} must be a non-empty name without commas, quotes, '#', line breaks or "
                         f"surrounding spaces, got {value!r}")
    return value


def sweep_csv_text(rows: list[FrequencyResponse]) -> str:
    """The sweep-format CSV text of the responses (each with channel, source and phase), phases
    unwrapped along each response's own grid from low to high frequency.  With their command amplitudes
    (every row has amplitude_deg) the amplitude_deg column is written; without (none has) the earlier
    five-column format."""
    if not rows:
        raise InputError("a sweep table needs at least one response, got none")
    known = [r.amplitude_deg is not None for r in rows if isinstance(r, FrequencyResponse)]
    if any(known) and not all(known):
        raise InputError("a sweep table's responses must all carry their command amplitude or none, got a mix")
    with_amplitude = all(known)
    seen, lines = set(), [",".join(SWEEP_COLUMNS if with_amplitude else LEGACY_SWEEP_COLUMNS)]
    for r in rows:
        if not isinstance(r, FrequencyResponse):
            raise InputError(f"rows must be FrequencyResponse records, got {type(r).__name__}")
        ch, src = _check_label(r.channel, "channel"), _check_label(r.source, "source")
        if src not in SOURCES:
            raise InputError(f"source must be one of {', '.join(SOURCES)}, got {src!r}")
        key = (ch, src, None if r.amplitude_deg is None else tuple(r.amplitude_deg))
        if key in seen:
            raise InputError(f"{r.label()} appears twice; one response each expected")
        seen.add(key)
        if r.phase_deg is None:
            raise InputError(f"{r.label()} has no phase_deg; the sweep format needs phase")
        if r.omega_rad_s.size < 1:
            raise InputError(f"{r.label()} has no frequency, at least 1 expected")
        phase = np.unwrap(r.phase_deg, period=360.0)
        if with_amplitude:
            lines += [f"{w!r},{c!r},{ch},{src},{a!r},{p!r}" for w, c, a, p in
                      zip(map(float, r.omega_rad_s), map(float, r.amplitude_deg), map(float, r.amplitude_db),
                          map(float, phase))]
        else:
            lines += [f"{w!r},{ch},{src},{a!r},{p!r}"
                      for w, a, p in zip(map(float, r.omega_rad_s), map(float, r.amplitude_db), map(float, phase))]
    return "\n".join(lines) + "\n"


def write_sweep_csv(path: str | Path, rows: list[FrequencyResponse]) -> None:
    """Write responses in the sweep format, atomically (see `sweep_csv_text`)."""
    write_atomic(path, sweep_csv_text(rows))
