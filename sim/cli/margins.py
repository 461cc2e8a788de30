"""`gimbal margins`: stability margins of the rod loop, linearized at one or many operating points, read
off a simulated current-injection sweep (refined grid) or off a measured loop-gain table."""

from __future__ import annotations

import sys
from pathlib import Path

from engine_gimbal.sim.cli.options import (
    ALIASES,
    add_aliases,
    add_config,
    add_controller,
    add_model,
    run_folder,
    settings,
    show_config,
)
from engine_gimbal.sim.errors import ExitCode, InputError
from engine_gimbal.sim.frequency.injection import CHANNEL, loop_from_response, measure_loop
from engine_gimbal.sim.frequency.sweep import SweepJob
from engine_gimbal.sim.frequency.tables import read_frf_table, select_frf
from engine_gimbal.sim.io import dumps, save_figure, staged_folder, write_atomic
from engine_gimbal.sim.linear.balance import QuasiLinearLoop
from engine_gimbal.sim.linear.limitcycle import limit_cycles
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.linear.loopgain import amplitude_loop
from engine_gimbal.sim.linear.margins import margins, worst
from engine_gimbal.sim.linear.operating import OperatingCase, linear_loop_at, operating_point, read_operating_points
from engine_gimbal.sim.output.margins import format_rows, margins_rows
from engine_gimbal.sim.output.plots.margins import loop_bode_figure, nichols_figure
from engine_gimbal.sim.plant.setup import load_setup

MEASURE_AMPLITUDE_DEG = 0.5  # the sweep's default command amplitude, whose error sets the injected current
FILES = ("margins.json", "nichols.png", "loop_bode.png")


def add_parser(sub, presets):
    p = sub.add_parser(
        "margins", help="stability margins of the rod loop (gain, phase, delay, modulus, disk; loop gain at the modes)",
        description="Stability margins of the rod loop broken at the valve current: every phase crossing with its "
                    "gain margin, every gain crossing with its phase margin, the delay margin, the modulus margin "
                    "1/max|S|, the balanced disk margin, and the loop gain at each composite mode. The loop comes from "
                    "the linearization at an operating point (default), or from a simulated current-injection sweep "
                    "with its grid refined around the crossings (--measure), or from a loop-gain table (--data). "
                    "Exit 0, 2 on bad input.")
    add_config(p)
    add_aliases(p)
    add_model(p)
    add_controller(p, presets)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--rod-position-m", type=float, default=None, metavar="X",
                       help="linearize with the rod at X m from mid-stroke (default: mid-stroke)")
    where.add_argument("--gimbal-angle-deg", type=float, default=None, metavar="A",
                       help="linearize where the gimbal rests at A deg (the rod offset is solved for; default: "
                            "mid-stroke)")
    p.add_argument("--hinge-moment-nm", type=float, default=None, metavar="M",
                   help="a held external moment about the gimbal axis, N m (default: none)")
    p.add_argument("--actual-supply-pa", type=float, default=None, metavar="PA",
                   help="the supply pressure the valve sees at the operating point, Pa, while the controller keeps "
                        "the current scaling of the nominal supply (--supply-pa sets the nominal one, to which the "
                        "scaling is matched; default: the nominal supply)")
    p.add_argument("--operating-points", type=Path, default=None, metavar="TOML",
                   help="margins at every [[point]] of this file (name, rod_position_m or gimbal_angle_deg, "
                        "hinge_moment_nm, supply_pa, thrust_kn) and the worst case over them (default: the one "
                        "point of the options above)")
    p.add_argument("--amplitude-deg", type=float, default=None, metavar="A",
                   help="command amplitude as gimbal angle, deg: the loop at that amplitude (describing functions); "
                        f"with --measure the sweep's amplitude, which sets the injected current (default: small "
                        f"signal; with --measure {MEASURE_AMPLITUDE_DEG:g})")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--measure", action="store_true",
                     help="read the margins off a simulated current-injection sweep (open_loop_direct) on a coarse "
                          "2-600 rad/s grid refined twice around the crossings; the linearized margins are shown "
                          "beside them (default: off)")
    src.add_argument("--data", type=Path, default=None, metavar="CSV",
                     help="read the margins off a loop-gain table: the sweep format (channel open_loop_direct) or "
                          "omega_rad_s,amplitude_db,phase_deg (default: none)")
    p.add_argument("--source", default=None, metavar="NAME",
                   help="with --data in the sweep format: simulated or linearized (default: simulated when both)")
    p.add_argument("--limit-cycles", action="store_true",
                   help="also predict the limit cycles the loop sustains with no command (harmonic balance of the "
                        "describing functions, linear.limitcycle: frequency, amplitude, stability) at each operating "
                        "point; a search of some 2000 balances, one to three minutes (default: off)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table (default: off)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help=f"also write {', '.join(FILES)} into this new or empty folder (default: none)")
    p.set_defaults(func=run)
    return p


def _cases(args) -> tuple[OperatingCase, ...]:
    if args.operating_points is not None:
        given = [f for f, v in (("--rod-position-m", args.rod_position_m), ("--gimbal-angle-deg", args.gimbal_angle_deg),
                                ("--hinge-moment-nm", args.hinge_moment_nm),
                                ("--actual-supply-pa", args.actual_supply_pa)) if v is not None]
        if given:
            raise InputError(f"{given[0]}: expected either it or --operating-points (whose points say where), got both")
        return read_operating_points(args.operating_points)
    point = operating_point(args.rod_position_m, args.gimbal_angle_deg, args.hinge_moment_nm, "the operating point",
                            args.actual_supply_pa)
    return (OperatingCase(point.describe(), point),)


def _check_options(args) -> None:
    if args.source is not None and args.data is None:
        raise InputError(f"--source: expected together with --data CSV, got {args.source!r} without it")
    if args.data is not None or args.measure:
        what = "--data" if args.data is not None else "--measure"
        given = [f for f, v in (("--rod-position-m", args.rod_position_m), ("--gimbal-angle-deg", args.gimbal_angle_deg),
                                ("--hinge-moment-nm", args.hinge_moment_nm), ("--actual-supply-pa", args.actual_supply_pa),
                                ("--operating-points", args.operating_points))
                 if v is not None]
        if given:
            raise InputError(f"{given[0]}: expected only with the linearization (an injection sweep runs at "
                             f"mid-stroke, a table is where it was measured), got it with {what}")
    if args.data is not None and args.limit_cycles:
        raise InputError("--limit-cycles: expected the linearization (a model), got it with --data (a table has no "
                         "describing functions)")
    if args.data is not None and args.amplitude_deg is not None:
        raise InputError("--amplitude-deg: a table was measured at its own amplitude; expected no --amplitude-deg "
                         "with --data")
    a = args.amplitude_deg
    if a is not None and not (0.0 < a <= 8.0):
        raise InputError(f"--amplitude-deg: expected 0 < A <= 8 deg (the command stroke), got {a!r}")


def run(args) -> int:
    _check_options(args)
    sets = settings(args, ALIASES)
    model = None if args.model is None else str(args.model)
    config = None if args.config is None else str(args.config)
    if args.show_config:
        sys.stdout.write(show_config(load_setup(model, config, args.controller, sets)))
        return ExitCode.OK
    out = None if args.out is None else run_folder(args.out, "margins")
    entries = []  # (LoopResponse, Margins, what)
    cycles = []  # (what, tuple[LimitCycle, ...]) per operating case, with --limit-cycles
    if args.data is not None:
        table = read_frf_table(args.data)
        sources = [t.source for t in table if t.channel == CHANNEL]
        source = args.source or ("simulated" if len(set(sources)) > 1 and "simulated" in sources else None)
        r = select_frf(table, CHANNEL, source, where=str(args.data))
        loop = loop_from_response(r, f"{args.data.name} ({r.label()})")
        entries.append((loop, margins(loop), "table"))
    else:
        cases = _cases(args)
        for case in cases:
            lin = linear_loop_at(model, config, args.controller, sets, case)
            if args.amplitude_deg is not None:
                drive = "injected current" if args.measure else "command"
                loop = amplitude_loop(lin.setup, args.amplitude_deg, case.point, injected=args.measure,
                                      source=f"linearized at a {args.amplitude_deg:g} deg {drive}, {case.name}")
                entries.append((loop, margins(loop, lin.modes), case.name))
            else:
                entries.append((lin.loop, margins(lin.loop, lin.modes), case.name))
            if args.limit_cycles:
                print(f"limit cycles at {case.name}: searching", file=sys.stderr)
                quasi = QuasiLinearLoop(lin.setup, linear_plant(lin.setup.plant, lin.setup.hydraulics, point=case.point))
                cycles.append((case.name, limit_cycles(quasi)))
        if args.measure:
            amp = MEASURE_AMPLITUDE_DEG if args.amplitude_deg is None else args.amplitude_deg
            job = SweepJob(model, config, args.controller, amplitude_deg=amp, sets=sets)
            measured = measure_loop(job, progress=lambda text: print(text, file=sys.stderr))
            modes = entries[0][1].loops[0].mode_gains
            m = margins(measured.loop, tuple((g.omega_rad_s, g.zeta) for g in modes))
            rounds = " + ".join(map(str, measured.frequencies_per_round))
            entries.append((measured.loop, m, f"injection sweep, {rounds} frequencies"))
    result = {"margins": [{"name": what, **m.as_dict()} for _, m, what in entries]}
    if args.limit_cycles:
        result["limit_cycles"] = [{"name": what, "cycles": [c.as_dict() for c in found]} for what, found in cycles]
    if len(entries) > 1 and args.operating_points is not None:
        w = worst([m for _, m, _ in entries], entries[0][0].loops[0])
        result["worst"] = {k: None if v is None else {"value": v[0], "point": entries[v[1]][2]} for k, v in w.items()}
    text = dumps(result) if args.json else _table(entries, result.get("worst")) + _cycles_table(cycles)
    if out is not None:
        title = f"{Path(entries[0][1].source).name}" if args.data is not None else _title(args, entries)
        with staged_folder(out) as stage:
            write_atomic(stage / FILES[0], dumps(result))
            pairs = [(loop, m.loops[0]) for loop, m, _ in entries]
            save_figure(nichols_figure(pairs, title), stage / FILES[1])
            save_figure(loop_bode_figure(pairs, title), stage / FILES[2])
    sys.stdout.write(text)
    if out is not None:
        print(f"wrote {out}/{', '.join(FILES)}")
    return ExitCode.OK


def _cycles_table(cycles) -> str:
    """The limit-cycle predictions as text: one line per cycle, or a line saying none is predicted."""
    parts = []
    for what, found in cycles:
        parts.append(f"limit cycles with no command, {what} (describing functions, first harmonic)\n")
        rows = [(f"cycle {k}", f"{c.omega_rad_s:.2f} rad/s",
                 f"error amplitude {1e3 * c.error_m:.4f} mm, {'stable' if c.stable else 'unstable'}")
                for k, c in enumerate(found, 1)]
        parts.append(format_rows(rows) if rows else "  none predicted\n")
    return "".join(parts)


def _title(args, entries) -> str:
    preset = args.controller or "the config's preset"
    model = "6th-order model" if args.model is None else Path(args.model).name
    return f"rod loop gain, {model}, preset {preset} (synthetic)"


def _table(entries, worst_case) -> str:
    parts = []
    for loop, m, what in entries:
        head = loop.source if what in loop.source else f"{loop.source} ({what})"
        parts.append(f"margins of {head}, loop broken at the {m.loops[0].loop.replace('_', ' ')}\n")
        parts.append(format_rows(margins_rows(m)))
    if worst_case:
        parts.append("worst case over the operating points\n")
        rows = []
        units = {"gain_margin_db": ("lowest |gain margin|", "dB", 2), "phase_margin_deg": ("lowest phase margin", "deg", 2),
                 "delay_margin_s": ("delay margin", "s", 5), "modulus_margin": ("modulus margin", "", 4),
                 "disk_alpha": ("disk margin alpha", "", 4), "mode_margin_db": ("least mode margin below 0 dB", "dB", 2)}
        for key, (label, unit, digits) in units.items():
            v = worst_case.get(key)
            rows.append((label, "none" if v is None else f"{v['value']:.{digits}f} {unit}".strip(),
                         "" if v is None else f"at {v['point']}"))
        parts.append(format_rows(rows))
    return "".join(parts)
