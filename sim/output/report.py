"""`gimbal report`: a one-page markdown report of a run, built from its run record.

`build_report` reads a `RunRecord` (in memory, or read back from a folder by `RunRecord.from_folder`)
and returns a `Report`, a plain record of the report's content in the units the run's files use (SI,
except angles in deg and frequencies in rad/s); `render_markdown` only reads that record and converts
to friendly units (MPa, mm, mA) at the edge.  Sweeps: per channel and source the features of
frequency.features (peaks, dips, steepest phase change; for X_p/X_c and X_L1/X_c the low-frequency
gain, -3 dB bandwidth and -90 deg crossing) and the largest simulated-minus-linearized difference per
channel.  Scenarios: the summary figures.  Checks: the files agree with run.json, the structure is
linear, a step settles.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine_gimbal.sim.frequency.features import (
    BANDWIDTH_DROP_DB,
    FLAT_DB,
    PHASE_WINDOW_RATIO,
    PROMINENCE_DB,
    Difference,
    ResponseFeatures,
    largest_difference,
    response_features,
)
from engine_gimbal.sim.linear.loopgain import LoopResponse
from engine_gimbal.sim.linear.margins import margins
from engine_gimbal.sim.output.margins import margins_rows
from engine_gimbal.sim.output.run import RUN_JSON, SCENARIO_CSV, SWEEP_CSV, RunRecord
from engine_gimbal.sim.output.sizing import sizing_of, sizing_rows
from engine_gimbal.sim.signals import DISPLAY_UNITS, channel
from engine_gimbal.sim.timedomain.measures import Envelope
from engine_gimbal.sim.timedomain.scenarios import Scenario, scenario_summary

REPORT_NAME = "report.md"
PLOTS = {"sweep": (("Bode", "bode.png"),), "scenario": (("Time series", "timeseries.png"),)}
BANDWIDTH_CHANNELS = ("x_p", "x_l1")  # closed-loop responses to the command X_c
CLOSED_LOOP_DC_GAIN_DB = 0.0  # they track at DC: unity gain, the -3 dB reference when the grid starts too high
# Structural (X_L1/X_p) simulated against linearized: the README measures this channel linear within
# 0.05 dB at every amplitude; 10x that margin in amplitude, 3 deg in phase (observed: up to 0.5 deg).
STRUCTURAL_TOL_DB, STRUCTURAL_TOL_DEG = 0.5, 3.0
SUMMARY_RTOL = 1e-9  # run.json's summary against the same figures recomputed from the time series
SUMMARY_LABELS = {
    "final_gimbal_angle_deg": "final gimbal angle",
    "peak_gimbal_angle_deg": "peak gimbal angle",
    "commanded_angle_deg": "commanded gimbal angle",
    "limited_angle_deg": "largest command the limiter lets through",
    "nozzle_settling_time_2pct_s": "nozzle (X_L1) settling time into 2 % of the step",
    "nozzle_overshoot_pct": "nozzle (X_L1) overshoot",
    "rod_settling_time_2pct_s": "rod settling time into 2 % of the step",
    "rod_overshoot_pct": "rod overshoot",
    "x_l1_tracking_gain_db": "tracking gain X_L1/X_c",
    "x_l1_tracking_phase_deg": "tracking phase X_L1/X_c",
    "x_p_tracking_gain_db": "tracking gain X_p/X_c",
    "x_p_tracking_phase_deg": "tracking phase X_p/X_c",
    "tracking_window_start_s": "tracking measured from",
    "tracking_window_end_s": "tracking measured to",
    "max_abs_rod_error_m": "largest rod error |X_c - X_p|",
    "max_abs_load_pressure_pa": "largest load pressure |P_A - P_B|",
    "max_abs_current_a": "largest valve current",
    "max_abs_rod_velocity_m_s": "largest rod velocity",
    "min_supply_pressure_pa": "lowest supply pressure",
    "valve_current_beyond_rated_s": "valve current beyond its rating for",
    "spool_on_stop_s": "spool on its stops (|opening| >= 0.999) for",
    "rod_on_end_stop_s": "rod on its end stop for",
    "cavitation_floor_s": "a chamber at the cavitation floor for",
    "supply_gate_closed_s": "supply gate (Eq. 23) closed for",
}
_ORDER = {k: n for n, k in enumerate(SUMMARY_LABELS)}  # the report lists the summary in SUMMARY_LABELS' order
_SUFFIX_UNITS = (("_m_s", "m/s"), ("_pa", "Pa"), ("_deg", "deg"), ("_pct", "%"), ("_db", "dB"), ("_m", "m"),
                 ("_a", "A"), ("_s", "s"))
COARSE_GRID_STEP = 0.05  # grid points more than 5 % apart around a peak or dip: its refined values are rough
LINEARIZED_NOTE = ("`linearized` is the loop linearized at this sweep's amplitude: a harmonic balance in which the gain "
                   "band (Eq. 21), the integral taper (Eq. 25), the coil's current limit, the valve's orifice law, the "
                   "seal and bearing friction and the command's rate limit take their describing functions at the "
                   "amplitudes the loop produces at each frequency. `small_signal` is the loop linearized at rest "
                   "(inside the e_n band, gates open, no friction, the valve at null): where the two part, the "
                   "loop is not linear at this amplitude, and margins belong to the linearized curve. What remains "
                   "between simulated and linearized is what a first harmonic leaves out (the waveforms' harmonics).")
LOOP_CHANNEL = "open_loop_direct"  # the loop gain the margins are read off (current injection)
LIMIT_COLUMNS = (("valve_current_beyond_rated_s", "current beyond rated"), ("spool_on_stop_s", "spool on its stops"),
                 ("rod_on_end_stop_s", "rod on its end stop"), ("cavitation_floor_s", "at the cavitation floor"))


# ---- the report ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Figure:
    """A headline figure in the unit its run.json key names (SI, or deg, %); value None: not reached."""

    key: str
    label: str
    value: float | None
    unit: str


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    detail: str


@dataclass(frozen=True)
class Plot:
    label: str
    path: Path  # absolute
    exists: bool


@dataclass(frozen=True)
class Report:
    """The content of a run folder's report (see the module docstring).  parameters: (label, value, unit)
    with value a str, number, tuple of numbers or None, in the unit given."""

    kind: str
    run_dir: Path
    model: str
    preset: str
    amplitude_deg: float  # command amplitude as gimbal angle (a sweep's first)
    amplitude_text: str  # all of them in words ("0.05, 0.5, 2 deg", "scheduled 0.05-2 deg")
    parameters: tuple[tuple[str, object, str], ...]
    data_note: str | None
    synthetic: bool
    plots: tuple[Plot, ...]
    recordings: tuple[Path, ...]
    scenario: str | None = None
    features: tuple[ResponseFeatures, ...] = ()
    differences: tuple[Difference, ...] = ()
    invalid_channels: tuple[str, ...] = ()
    figures: tuple[Figure, ...] = ()
    checks: tuple[Check, ...] = ()
    limits: tuple = ()  # sweeps: per frequency the limits reached while measured (SweepInfo.limits)
    envelope: dict | None = None  # the limits judged against (timedomain.measures.Envelope, SI)
    sizing: tuple[tuple[str, str, str], ...] = ()  # scenarios: output.sizing rows (quantity, value, note)
    margins: tuple[tuple[str, tuple], ...] = ()  # sweeps: (source, output.margins rows) of the loop gain

    @property
    def checks_passed(self) -> bool:
        return all(c.passed for c in self.checks)


# ---- compute ---------------------------------------------------------------------------------------

def _plots(run_dir: Path, kind: str) -> tuple[Plot, ...]:
    expected = [Plot(label, (run_dir / name).resolve(), (run_dir / name).is_file()) for label, name in PLOTS[kind]]
    known = {p.path.name for p in expected}
    extra = [Plot(p.stem, p.resolve(), True) for p in sorted(run_dir.glob("*.png")) if p.name not in known]
    return tuple(expected + extra)


def _recordings(run_dir: Path, record: RunRecord) -> tuple[Path, ...]:
    """The .rrd files inside the folder and the one the record names (`--rrd` may write it anywhere)."""
    found = {p.resolve() for p in run_dir.glob("*.rrd")}
    if record.recording is not None and record.recording.path is not None:
        named = Path(record.recording.path)
        named = named if named.is_absolute() else (Path.cwd() / named)
        if named.is_file():
            found.add(named.resolve())
    return tuple(sorted(found))


def _common_parameters(record: RunRecord) -> tuple:
    i = record.inputs
    rows = [("model", i.model.path, ""), ("configuration", i.config.path, "")]
    if i.overlay is not None:
        rows.append(("configuration overlay", i.overlay.path, ""))
    rows.append(("controller preset", i.preset, ""))
    rows.append(("co-simulation engine", i.engine, ""))
    if i.overrides:
        rows.append(("set above the defaults", ", ".join(f"{n} = {i.parameters.get(n, '?'):g} ({o})"
                                                         for n, o in i.overrides.items()), ""))
    if i.modified_model:
        rows.append(("modified model", ", ".join(i.modified_model) + ": the model file's calibration table does "
                                                                      "not describe this run", ""))
    rows.append(("parameter set (SHA-256)", i.parameters_sha256 or "-", ""))
    return tuple(rows)


def _envelope_rows(env: dict) -> tuple:
    """The limits a run is judged against, for "What was run" (SI; none if not recorded)."""
    if not env:
        return ()
    return (("valve rated current", env["rated_current_a"], "A"), ("rod half-stroke to the end stops",
                                                                    env["half_stroke_m"], "m"),
            ("command limiter stroke", env["stroke_limit_m"], "m"), ("cavitation floor", env["cavitation_floor_pa"], "Pa"))


def _versions(record: RunRecord) -> str | None:
    return ", ".join(f"{k} {v}" for k, v in record.versions.items()) or None


def _sweep(record: RunRecord) -> dict:
    sw = record.sweep
    invalid = record.invalid_channels
    kept = record.valid_responses()
    by_key = {(r.channel, r.source, r.curve): r for r in kept}
    differences = []
    for ch, curve in dict.fromkeys((r.channel, r.curve) for r in kept):
        for twin in ("linearized", "small_signal"):
            if (ch, "simulated", curve) in by_key and (ch, twin, curve) in by_key:
                d = largest_difference(by_key[(ch, "simulated", curve)], by_key[(ch, twin, curve)])
                if d is not None:
                    differences.append(d)
    checks = []
    grid = np.sort(np.asarray(sw.frequencies_rad_s, dtype=float))
    responses = record.responses
    off = [r for r in responses if r.omega_rad_s.shape != grid.shape or not np.allclose(r.omega_rad_s, grid,
                                                                                           rtol=1e-12, atol=0.0)]
    checks.append(Check(f"{SWEEP_CSV} holds the frequencies of {RUN_JSON}", not off,
                        f"{grid.size} frequencies, {len(responses)} responses" if not off else
                        f"{len(off)} of {len(responses)} responses differ, first {off[0].label()}"))
    structural = [d for d in differences if d.channel == "structural" and d.source == "linearized"]
    if structural:
        d = max(structural, key=lambda d: (d.amplitude_db, d.phase_deg or 0.0))
        ok = all(d.amplitude_db <= STRUCTURAL_TOL_DB and (d.phase_deg is None or d.phase_deg <= STRUCTURAL_TOL_DEG)
                 for d in structural)
        phase = "" if d.phase_deg is None else f", {d.phase_deg:.2f} deg at {d.phase_omega_rad_s:.2f} rad/s"
        at = f" ({d.curve})" if d.curve and len(structural) > 1 else ""
        checks.append(Check(f"structural X_L1/X_p: simulated within {STRUCTURAL_TOL_DB:g} dB / {STRUCTURAL_TOL_DEG:g} "
                            f"deg of linearized (the structure is linear)", ok,
                            f"largest {d.amplitude_db:.3f} dB at {d.amplitude_omega_rad_s:.2f} rad/s{phase}{at}"))
    params = (("kind", "stepped-sine sweep", ""), *_common_parameters(record),
              ("command amplitude (gimbal angle)", record.amplitude_text if sw.amplitude_schedule is None else
               "scheduled: " + ", ".join(f"{a:g} deg at {w:g} rad/s" for w, a in sw.amplitude_schedule), ""),
              ("frequencies", tuple(sw.frequencies_rad_s), "rad/s"),
              ("settle / measure periods", f"{sw.settle_periods} / {sw.measure_periods}", ""),
              ("least settling time (the loop's slowest mode)", sw.settle_s, "s"),
              ("current-injection twin (open_loop_direct)", sw.direct_reason, ""),
              ("channels not valid for this preset", ", ".join(invalid) or "none", ""), *_envelope_rows(sw.envelope),
              ("wall time", sw.wall_time_s, "s"), ("simulated time", sw.simulated_time_s, "s"),
              ("instance-steps", sw.instance_steps, ""), ("versions", _versions(record), ""))
    features = tuple(response_features(r, CLOSED_LOOP_DC_GAIN_DB if r.channel in BANDWIDTH_CHANNELS else None)
                     for r in kept)
    loop_rows = tuple((r.source, tuple(margins_rows(margins(LoopResponse.single(r.omega_rad_s, r.complex(), r.source)))))
                      for r in kept if r.channel == LOOP_CHANNEL and r.phase_deg is not None and r.omega_rad_s.size >= 2)
    return {"parameters": params, "checks": tuple(checks), "features": features,
            "differences": tuple(differences), "invalid_channels": invalid, "limits": tuple(sw.limits),
            "envelope": dict(sw.envelope) or None, "margins": loop_rows}


def _unit_of(key: str) -> str:
    return next((unit for suffix, unit in _SUFFIX_UNITS if key.endswith(suffix)), "")


def _scenario(record: RunRecord) -> dict:
    info, ts = record.scenario, record.series
    summary = info.summary
    sc = Scenario(info.name, info.duration_s, info.amplitude_deg,
                  10.0 if info.frequency_rad_s is None else info.frequency_rad_s)
    figures = tuple(Figure(k, SUMMARY_LABELS.get(k, k.replace("_", " ")), None if v is None else float(v), _unit_of(k))
                    for k, v in sorted(summary.items(), key=lambda kv: _ORDER.get(kv[0], len(_ORDER))))
    checks = []
    if "rod_settling_time_2pct_s" in summary:
        t_s = summary["rod_settling_time_2pct_s"]
        checks.append(Check("rod settled into 2 % of the step by the end of the run", t_s is not None,
                            f"settled at {t_s:.3f} s of {info.duration_s:g} s" if t_s is not None else
                            f"still outside the band at {info.duration_s:g} s"))
    n = ts.time.size
    checks.append(Check(f"{SCENARIO_CSV} has the {RUN_JSON} sample count", info.samples == n,
                        f"{n} rows" + ("" if info.samples == n else f", {RUN_JSON} says {info.samples}")))
    env = Envelope(**info.envelope) if info.envelope else None
    again = scenario_summary(ts, sc, env)
    shared = [k for k in summary if k in again]
    off = [k for k in shared if not _same(summary[k], again[k])]
    checks.append(Check(f"{RUN_JSON} summary agrees with {SCENARIO_CSV} (recomputed)", not off,
                        f"{len(shared)} figures compared, relative tolerance {SUMMARY_RTOL:g}" if not off else
                        f"{len(off)} of {len(shared)} differ: " + ", ".join(
                            f"{k} {summary[k]!r} against {again[k]!r}" for k in off[:3])))
    params = (("kind", "time-domain scenario", ""),
              ("scenario", f"{info.name}: {info.description}" if info.description else info.name, ""),
              *_common_parameters(record), ("duration", info.duration_s, "s"),
              ("command amplitude (gimbal angle)", info.amplitude_deg, "deg"), *_envelope_rows(info.envelope))
    if info.frequency_rad_s is not None:
        params += (("sine frequency", info.frequency_rad_s, "rad/s"),)
    params += (("samples (1 kHz)", n, ""), ("versions", _versions(record), ""))
    sizing = () if record.sizing is None else tuple(sizing_rows(sizing_of(record)))
    return {"scenario": info.name, "parameters": params, "figures": figures, "checks": tuple(checks),
            "envelope": dict(info.envelope) or None, "sizing": sizing}


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(float(a), float(b), rel_tol=SUMMARY_RTOL, abs_tol=1e-12)


def build_report(record: RunRecord, run_dir: str | Path) -> Report:
    """The report's content of a run whose folder is (or will be) `run_dir`."""
    run_dir = Path(run_dir)
    parts = _sweep(record) if record.kind == "sweep" else _scenario(record)
    return Report(kind=record.kind, run_dir=run_dir.resolve(), model=record.inputs.model.path,
                  preset=record.inputs.preset, amplitude_deg=record.amplitude_deg,
                  amplitude_text=record.amplitude_text, data_note=record.data,
                  synthetic=record.synthetic, plots=_plots(run_dir, record.kind),
                  recordings=_recordings(run_dir, record), **parts)


# ---- render --------------------------------------------------------------------------------------

def _sig(x: float, digits: int = 4) -> str:
    if x == 0.0:
        return "0"
    if not 1e-3 <= abs(x) < 1e6:
        return f"{x:.{digits - 1}e}"
    return np.format_float_positional(x, precision=digits, unique=False, fractional=False, trim="-")


def _fixed(x: float | None, decimals: int = 2, none: str = "above the grid") -> str:
    return none if x is None else f"{x:.{decimals}f}"


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(head: tuple[str, ...], rows: list[tuple]) -> list[str]:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return lines + ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]


def _param_value(value, unit: str) -> str:
    if value is None:
        return "-"
    if isinstance(value, tuple):
        shown = ", ".join(f"{v:g}" for v in value) if len(value) <= 10 else f"{value[0]:g} ... {value[-1]:g}"
        return f"{shown} {unit} ({len(value)} values)".replace("  ", " ")
    if isinstance(value, float):
        value = f"{value:.4g}" if unit == "s" and value >= 1 else f"{value:g}"
    return f"{value} {unit}".strip()


def _label(name: str | None) -> str:
    try:
        return f"{channel(name).label} ({name})"
    except KeyError:
        return str(name)


def _source(f: ResponseFeatures, several: bool) -> str:
    """The source, with the curve's command amplitude when the run has several ("linearized, 0.5 deg")."""
    return f"{f.source}, {f.curve}" if f.curve and several else str(f.source)


def _link(path: Path, base: Path) -> str:
    rel = Path(os.path.relpath(path, base)).as_posix()
    return f"<{rel}>" if any(c in rel for c in " ()<>") else rel


def _figure_value(f: Figure) -> tuple[str, str]:
    unit, factor = DISPLAY_UNITS.get(f.unit, (f.unit, 1.0)) if f.unit != "m/s" else ("mm/s", 1e3)
    if f.value is None:
        return "not reached in the run", unit
    return _sig(f.value * factor), unit


def render_markdown(report: Report, link_base: str | Path | None = None, links: bool = True) -> str:
    """The report as one markdown page; plots and recordings linked relative to link_base (default: the
    run folder, i.e. as for RUN_DIR/report.md); links=False leaves them out (a page shown elsewhere,
    such as inside a recording)."""
    base = Path(link_base).resolve() if link_base is not None else report.run_dir
    model = Path(report.model).name
    if report.kind == "sweep":
        title = f"# Sweep report: {model}, preset {report.preset}, {report.amplitude_text}"
    else:
        title = f"# Scenario report: {report.scenario}, {model}, preset {report.preset}, {report.amplitude_deg:g} deg"
    out = [title, "", f"Run folder `{report.run_dir}`."]
    if report.synthetic:
        out += ["", f"**Synthetic data**: made by the simulator, not measured ({RUN_JSON}: \"{report.data_note}\")."]
    elif report.data_note:
        out += ["", f"Data: {report.data_note}."]
    out += ["", "## What was run", ""]
    out += _table(("parameter", "value"), [(k, _param_value(v, u)) for k, v, u in report.parameters])
    out += ["", "## Results", ""]
    out += _sweep_results(report) if report.kind == "sweep" else _scenario_results(report)
    if report.checks:
        out += ["", "## Checks", ""]
        out += _table(("check", "result", "detail"),
                      [(c.name, "pass" if c.passed else "**FAIL**", c.detail) for c in report.checks])
    if not links:
        return "\n".join(out).rstrip() + "\n"
    out += ["", "## Plots", ""]
    for p in report.plots:
        out += [f"![{p.label}]({_link(p.path, base)})" if p.exists else
                f"{p.label}: `{p.path.name}` is not in the run folder.", ""]
    for r in report.recordings:
        out += [f"Rerun recording: [{r.name}]({_link(r, base)}) (open with `rerun {r.name}`).", ""]
    return "\n".join(out).rstrip() + "\n"


def _off_grid(value: float | None, below: bool, f: ResponseFeatures) -> str:
    """A frequency feature, or where it lies when not inside the grid: never a number it is not."""
    if value is not None:
        return f"{value:.2f}"
    if below:
        return f"below {f.low_frequency_omega_rad_s:g} rad/s"
    return f"above {f.highest_omega_rad_s:g} rad/s" if f.highest_omega_rad_s is not None else "above the grid"


def _reference(f: ResponseFeatures) -> str:
    if f.low_frequency_flat is False:
        return (f"{f.bandwidth_reference_db:g} dB, the unity DC gain (the lowest grid point is "
                f"{abs(f.low_frequency_gain_db - f.bandwidth_reference_db):.2f} dB off it: not flat)")
    return f"{f.bandwidth_reference_db:.2f} dB, the gain at {f.low_frequency_omega_rad_s:g} rad/s"


def _sweep_results(report: Report) -> list[str]:
    out = []
    several = len({f.curve for f in report.features}) > 1
    bw = [f for f in report.features if f.channel in BANDWIDTH_CHANNELS]
    if bw:
        out += ["### Closed loop", ""]
        out += _table(("channel", "source", "low-frequency gain, dB", "at, rad/s", "-3 dB bandwidth, rad/s",
                       "-3 dB below", "-90 deg crossing, rad/s"),
                      [(_label(f.channel), _source(f, several), _fixed(f.low_frequency_gain_db),
                        _fixed(f.low_frequency_omega_rad_s),
                        _off_grid(f.bandwidth_rad_s, f.bandwidth_below_grid, f), _reference(f),
                        _off_grid(f.phase_crossing_rad_s, f.phase_crossing_below_grid, f)) for f in bw])
        out += ["", (f"Bandwidth: the first frequency {BANDWIDTH_DROP_DB:g} dB below the gain at the lowest frequency "
                     f"when that point is in the flat region (within {FLAT_DB:g} dB of the closed loop's unity DC "
                     f"gain), else {BANDWIDTH_DROP_DB:g} dB below 0 dB, 'below' the grid if the lowest point is "
                     "already there; bandwidth and crossing interpolated linearly in log omega between grid points."),
                ""]
    out += _limits_section(report)
    out += _margins_section(report)
    out += ["### Amplitude peaks and dips", ""]
    rows = [(_label(f.channel), _source(f, several), e.kind, _fixed(e.omega_rad_s), _fixed(e.amplitude_db),
             _fixed(e.refined_omega_rad_s), _fixed(e.refined_amplitude_db), _fixed(e.phase_omega_rad_s, none="-"))
            for f in report.features for e in f.extrema]
    if rows:
        out += _table(("channel", "source", "extremum", "omega, rad/s", "amplitude, dB", "refined omega, rad/s",
                       "refined amplitude, dB", "steepest phase change, rad/s"), rows)
    else:
        out += ["No interior peak or dip in the grid."]
    out += ["", (f"Peaks and dips: interior extrema at least {PROMINENCE_DB:g} dB prominent, at the grid point and "
                 "refined by a parabola through its neighbours. A resonance is not where the amplitude peaks: it sits "
                 "where the phase falls fastest (peaks; rises fastest at dips) per unit log omega, searched between "
                 f"the neighbouring extrema and within a factor {PHASE_WINDOW_RATIO:g}; '-' where the phase does not "
                 "fall (rise) there."), ""]
    coarse = sorted({e.omega_rad_s for f in report.features for e in f.extrema
                     if e.grid_step is not None and e.grid_step > COARSE_GRID_STEP})
    if coarse:
        out += [(f"**Coarse grid**: the grid points around the extrema at {', '.join(f'{w:g}' for w in coarse)} rad/s "
                 f"are more than {100 * COARSE_GRID_STEP:g} % apart, so the refined values there are rough (a resonance "
                 "can sit a few rad/s off); sweep with `--dense` (1 rad/s steps, 40-250 rad/s) for resonance work."), ""]
    if report.differences:
        out += ["### Simulated against its linear twins", ""]
        out += _table(("channel", "amplitude", "against", "largest amplitude difference, dB", "at, rad/s",
                       "largest phase difference, deg", "at, rad/s"),
                      [(_label(d.channel), d.curve or "-", d.source, _fixed(d.amplitude_db, 3),
                        _fixed(d.amplitude_omega_rad_s), _fixed(d.phase_deg, 2, "-"), _fixed(d.phase_omega_rad_s, 2, "-"))
                       for d in report.differences])
        out += ["", LINEARIZED_NOTE]
    if report.invalid_channels:
        out += ["", (f"Left out: {', '.join(report.invalid_channels)} (flagged not valid in {RUN_JSON} for this "
                     "preset: feedforward or gain switching).")]
    return out


def _margins_section(report: Report) -> list[str]:
    if not report.margins:
        return []
    out = ["### Stability margins", ""]
    for source, rows in report.margins:
        out += [f"Loop gain {LOOP_CHANNEL} ({source}), broken at the valve current:", ""]
        out += _table(("margin", "value", "where"), list(rows))
        out += [""]
    out += [("Read off the sweep's own grid, interpolated in log omega between its points: a coarse grid places "
             "the crossings roughly. `gimbal margins --measure` refines the grid around them; `gimbal margins` "
             "gives the linearized loop's exactly (small signal)."), ""]
    return out


def _ms(seconds: float) -> str:
    return "0" if seconds == 0 else f"{1e3 * seconds:.0f}"


def _limits_section(report: Report) -> list[str]:
    """Sweeps: the frequencies at which a limit was reached while measuring, or one line saying none was."""
    entries = [e for e in report.limits if e is not None]
    if not entries:
        return []
    rated = "" if not report.envelope else f" (rated {1e3 * report.envelope['rated_current_a']:g} mA)"
    out = ["### Limits while measured", ""]
    hit = [e for e in entries if any(e[k] > 0.0 for k, _ in LIMIT_COLUMNS)]
    if not hit:
        top = max(e["max_abs_current_a"] for e in entries)
        return out + [f"None reached: the valve current stayed within its rating{rated}, at most {1e3 * top:.1f} mA; "
                      "the spool off its stops, the rod off its end stops and the chambers above the cavitation "
                      "floor at every frequency.", ""]
    out += _table(("omega, rad/s", f"largest current, mA{rated}", *(f"{w}, ms" for _, w in LIMIT_COLUMNS),
                   "measuring window, ms"),
                  [(f"{e['omega_rad_s']:g}", f"{1e3 * e['max_abs_current_a']:.1f}",
                    *(_ms(e[k]) for k, _ in LIMIT_COLUMNS), _ms(e["measure_s"])) for e in hit])
    return out + ["", (f"Only the frequencies that reached a limit are listed ({len(hit)} of {len(entries)}): their "
                       "points are not small-signal. Times count the 1 kHz samples at the limit."), ""]


def _scenario_results(report: Report) -> list[str]:
    rows = [(f.label, *_figure_value(f)) for f in report.figures]
    out = _table(("figure", "value", "unit"), rows) if rows else ["run.json holds no summary figures."]
    if report.sizing:
        out += ["", "### Sizing", "",
                "What the actuator has against what this run asked of it (`gimbal sizing` prints the same and draws "
                "the force-velocity plane; test-stand gravity, no vehicle acceleration). Margins are available over "
                "required.", ""]
        out += _table(("quantity", "value", "note"), list(report.sizing))
    return out


# ---- the headline of `gimbal simulate` -----------------------------------------------------------

def _g(summary: dict, key: str, scale: float = 1.0, fmt: str = ".3g", none: str = "not reached") -> str:
    v = summary.get(key)
    return none if v is None else format(v * scale, fmt)


def headline(record: RunRecord) -> list[str]:
    """A scenario run's headline figures in a few lines (display units): nozzle and rod settling and
    overshoot (steps) or tracking (sines), peaks, the limits reached and a clipped command."""
    info, s = record.scenario, record.scenario.summary
    out = []
    if "nozzle_settling_time_2pct_s" in s:
        for what, key in (("nozzle X_L1", "nozzle"), ("rod X_p    ", "rod")):
            out.append(f"{what}: 2 % settling {_g(s, f'{key}_settling_time_2pct_s', fmt='.3f', none='not within the run')}"
                       f" s, overshoot {_g(s, f'{key}_overshoot_pct', fmt='.1f')} %")
    if s.get("x_l1_tracking_gain_db") is not None:
        out.append(f"tracking at {info.frequency_rad_s:g} rad/s ({_g(s, 'tracking_window_start_s')}-"
                   f"{_g(s, 'tracking_window_end_s')} s): X_L1/X_c {_g(s, 'x_l1_tracking_gain_db', fmt='+.2f')} dB "
                   f"{_g(s, 'x_l1_tracking_phase_deg', fmt='+.1f')} deg, X_p/X_c "
                   f"{_g(s, 'x_p_tracking_gain_db', fmt='+.2f')} dB {_g(s, 'x_p_tracking_phase_deg', fmt='+.1f')} deg")
    rated = info.envelope.get("rated_current_a")
    out.append(f"peaks: load pressure {_g(s, 'max_abs_load_pressure_pa', 1e-6, '.3g')} MPa, valve current "
               f"{_g(s, 'max_abs_current_a', 1e3, '.3g')} mA" + ("" if rated is None else f" (rated {1e3 * rated:g} mA)")
               + f", rod velocity {_g(s, 'max_abs_rod_velocity_m_s', 1.0, '.3g')} m/s")
    if "valve_current_beyond_rated_s" in s:
        out.append("limits: " + ", ".join(f"{words} {_ms(s[key])} ms" for key, words in LIMIT_COLUMNS))
    if "limited_angle_deg" in s and abs(s["limited_angle_deg"]) < abs(s["commanded_angle_deg"]) * (1 - 1e-9):
        out.append(f"command: {s['commanded_angle_deg']:g} deg asked, {s['limited_angle_deg']:.3g} deg let through "
                   "by the command limiter")
    return out
