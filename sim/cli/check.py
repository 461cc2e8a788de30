"""`gimbal check --spec FILE RUN_DIR`: a run's frequency response against a specification's envelope
(frequency.spec), and the specification's minimum margins read off the run's loop gain."""

from __future__ import annotations

import sys
from pathlib import Path

from engine_gimbal.sim.errors import ExitCode, InputError
from engine_gimbal.sim.frequency.injection import CHANNEL, loop_from_response
from engine_gimbal.sim.frequency.spec import check_margins, check_response, read_spec
from engine_gimbal.sim.frequency.tables import read_frf_table, select_frf
from engine_gimbal.sim.io import dumps, save_figure
from engine_gimbal.sim.linear.margins import margins
from engine_gimbal.sim.output.plots.spec import spec_figure
from engine_gimbal.sim.output.run import SWEEP_CSV

CHECK_PNG = "spec_check.png"


def add_parser(sub):
    p = sub.add_parser(
        "check", help="check a frequency response against a specification's envelope and minimum margins",
        description="Check a run's frequency response (RUN_DIR/frequency_response.csv, or a CSV in the sweep or "
                    "plain format) against the amplitude and phase bounds of a specification (TOML, bounds "
                    "interpolated in log omega between its points), at the specification's points and at every "
                    "response frequency between them; and its minimum margins against the margins read off the "
                    "response's loop gain (open_loop_direct). Prints pass/fail per point, the worst margins to the "
                    "envelope and the score (the smallest margin / tolerance); writes a Bode plot with the envelope. "
                    "Exit 0 if everything passes, 1 if not, 2 on bad input.")
    p.add_argument("run", type=Path, metavar="RUN_DIR",
                   help="a sweep run folder, or a frequency-response CSV (sweep or plain format)")
    p.add_argument("--spec", type=Path, required=True, metavar="FILE", help="the specification (TOML)")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG",
                   help=f"where to write the Bode plot with the envelope (default: RUN_DIR/{CHECK_PNG}, or beside "
                        f"the CSV as <name>_check.png; replaced if present)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table (default: off)")
    p.set_defaults(func=run)
    return p


def _csv(run: Path) -> Path:
    if run.is_dir():
        path = run / SWEEP_CSV
        if not path.is_file():
            raise InputError(f"RUN_DIR: expected a sweep run folder with {SWEEP_CSV}, got {run}, which has none")
        return path
    if not run.exists():
        raise InputError(f"RUN_DIR: expected a run folder or a CSV file, got {run}, which does not exist")
    return run


def run(args) -> int:
    spec = read_spec(args.spec)
    csv = _csv(args.run)
    plot = args.plot if args.plot is not None else (
        args.run / CHECK_PNG if args.run.is_dir() else csv.with_name(f"{csv.stem}_check.png"))
    if plot.is_dir():
        raise InputError(f"--plot: expected a file path, got {plot}, which is a folder")
    table = read_frf_table(csv)
    response = select_frf(table, spec.channel, spec.source, where=str(csv))
    check = check_response(spec, response)
    if spec.margins:
        if table[0].channel is None:
            raise InputError(f"{args.spec} [margins]: expected the loop gain ({CHANNEL}) beside the response, got a "
                             f"plain table {csv}")
        loop = select_frf(table, CHANNEL, spec.source, where=f"{csv} (for [margins])")
        check = type(check)(spec, check.points, check_margins(spec, margins(loop_from_response(loop)).loops[0].figures()))
    try:
        save_figure(spec_figure(check, response, f"{spec.name}: {response.label()} of {args.run.name}"), plot)
    except OSError as exc:
        raise InputError(f"--plot: cannot write {plot}: {exc.strerror or exc}") from None
    sys.stdout.write(dumps(_as_dict(check)) if args.json else _table(check))
    print(f"wrote {plot}", file=sys.stderr if args.json else sys.stdout)
    return ExitCode.OK if check.passed else ExitCode.CHECK_FAILED


def _fmt(x, unit: str, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f} {unit}"


def _table(check) -> str:
    spec = check.spec
    lines = [f"{spec.name}: {spec.channel} ({spec.source}) against {len(spec.points)} specification points, "
             f"{spec.span_rad_s[0]:g}-{spec.span_rad_s[1]:g} rad/s",
             f"  {'omega rad/s':>11}  {'from':<8}  {'amplitude':>10}  {'bounds dB':<15}  {'margin':>9}  "
             f"{'phase':>9}  {'bounds deg':<15}  {'margin':>9}  result"]
    for c in check.points:
        amp_b = _bounds(c.bounds, "amplitude_min_db", "amplitude_max_db")
        ph_b = _bounds(c.bounds, "phase_min_deg", "phase_max_deg")
        result = "pass" if c.passed else ("FAIL (outside the measured band)" if not c.measured else "FAIL")
        lines.append(f"  {c.omega_rad_s:>11.3f}  {c.origin:<8}  {_fmt(c.amplitude_db, 'dB'):>10}  {amp_b:<15}  "
                     f"{_fmt(c.amplitude_margin_db, 'dB'):>9}  {_fmt(c.phase_deg, 'deg', 1):>9}  {ph_b:<15}  "
                     f"{_fmt(c.phase_margin_deg, 'deg', 1):>9}  {result}")
    for m in check.margins:
        lines.append(f"  margin {m.name:<18} {'-' if m.value is None else f'{m.value:.4g}':>10}  minimum {m.minimum:g}  "
                     f"{'pass' if m.passed else 'FAIL'}" + ("  (no crossing in the band)" if m.value is None else ""))
    lines.append(f"worst margin to the envelope: {_fmt(check.worst_amplitude_margin_db, 'dB')} amplitude, "
                 f"{_fmt(check.worst_phase_margin_deg, 'deg')} phase; score (smallest margin / tolerance) "
                 f"{check.score:.4g}")
    lines.append("PASS" if check.passed else "FAIL")
    return "\n".join(lines) + "\n"


def _bounds(b: dict, lo: str, hi: str) -> str:
    if lo in b and hi in b:
        return f"{b[lo]:.2f} .. {b[hi]:.2f}"
    if lo in b:
        return f">= {b[lo]:.2f}"
    if hi in b:
        return f"<= {b[hi]:.2f}"
    return "-"


def _as_dict(check) -> dict:
    return {"spec": check.spec.name, "channel": check.spec.channel, "source": check.spec.source,
            "passed": check.passed, "score": check.score,
            "worst_amplitude_margin_db": check.worst_amplitude_margin_db,
            "worst_phase_margin_deg": check.worst_phase_margin_deg,
            "points": [{"omega_rad_s": c.omega_rad_s, "from": c.origin, "amplitude_db": c.amplitude_db,
                        "phase_deg": c.phase_deg, "bounds": c.bounds, "amplitude_margin_db": c.amplitude_margin_db,
                        "phase_margin_deg": c.phase_margin_deg, "passed": c.passed} for c in check.points],
            "margins": [{"name": m.name, "minimum": m.minimum, "value": m.value, "passed": m.passed}
                        for m in check.margins]}
