"""`gimbal simulate`: one time-domain scenario as a run folder."""

from __future__ import annotations

import sys
from pathlib import Path

from engine_gimbal.sim.cli.options import (
    ALIASES,
    add_aliases,
    add_config,
    add_controller,
    add_engine,
    add_model,
    add_recording,
    finish,
    progress_bar,
    rrd_target,
    run_folder,
    settings,
    show_config,
)
from engine_gimbal.sim.cli.recording import recording_request
from engine_gimbal.sim.errors import ExitCode, InputError
from engine_gimbal.sim.output.folder import write_run_folder
from engine_gimbal.sim.output.plots.timeplot import time_figure
from engine_gimbal.sim.output.records import scenario_record
from engine_gimbal.sim.output.report import headline
from engine_gimbal.sim.output.timeview import time_view
from engine_gimbal.sim.plant.setup import load_setup
from engine_gimbal.sim.timedomain.scenarios import (
    DEFAULT_AMPLITUDE_DEG,
    DEFAULT_FREQUENCY_RAD_S,
    SCENARIOS,
    SINE_SCENARIOS,
    Scenario,
    run_scenario,
)


def add_parser(sub, presets):
    p = sub.add_parser("simulate", help="time-domain scenario: CSV, plot and run.json",
                       description="Run one time-domain scenario through the co-simulation and write a run folder: "
                                   "timeseries.csv (1 kHz, units in the column names), timeseries.png and "
                                   "run.json (parameters and headline figures). Scenarios: "
                                   + "; ".join(f"{k}: {v}" for k, v in SCENARIOS.items()) + ".")
    p.add_argument("--scenario", required=True, choices=tuple(SCENARIOS), help="which scenario")
    add_config(p)
    add_aliases(p)
    add_model(p)
    add_controller(p, presets)
    p.add_argument("--duration-s", type=float, default=2.0, help="simulated time, s (default 2)")
    p.add_argument("--amplitude-deg", type=float, default=None,
                   help="command amplitude as gimbal angle, deg (default: 1 step/startup, 0.5 sine/pressure-loss, "
                        "10 stroke-end)")
    p.add_argument("--frequency-rad-s", type=float, default=None,
                   help=f"sine frequency, rad/s, for the sine scenarios ({', '.join(SINE_SCENARIOS)}) only "
                        f"(default {DEFAULT_FREQUENCY_RAD_S:g})")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder, new or empty (default: runs/<scenario>-<date>-<time>)")
    add_engine(p, workers=False)
    add_recording(p, "the 3-D engine and every signal over the scenario, the run's report")
    p.set_defaults(func=run)
    return p


def _frequency(args) -> float:
    """The sine frequency (rad/s); InputError if given to a scenario that has no sine."""
    if args.frequency_rad_s is None:
        return DEFAULT_FREQUENCY_RAD_S
    if args.scenario not in SINE_SCENARIOS:
        raise InputError(f"--frequency-rad-s: expected only with a sine scenario ({', '.join(SINE_SCENARIOS)}), got "
                         f"it with --scenario {args.scenario}, which has no sine")
    return args.frequency_rad_s


def run(args) -> int:
    amp = DEFAULT_AMPLITUDE_DEG[args.scenario] if args.amplitude_deg is None else args.amplitude_deg
    sc = Scenario(args.scenario, args.duration_s, amp, _frequency(args))
    sets = settings(args, ALIASES)
    if args.show_config:
        sys.stdout.write(show_config(load_setup(args.model, args.config, args.controller, sets)))
        return ExitCode.OK
    out = run_folder(args.out, args.scenario)
    rrd = rrd_target(args, out)
    setup = load_setup(args.model, args.config, args.controller, sets)
    run_ = run_scenario(setup, sc, record_qpos=rrd is not None, progress=progress_bar(args.scenario),
                        engine=args.engine)
    record = scenario_record(setup, run_)
    title = f"{args.scenario}: {Path(setup.plant.source).name}, preset {setup.preset.name}, {amp} deg (synthetic)"
    request = None if rrd is None else recording_request(
        rrd, args.magnify, setup, run_.series, f"the `{sc.name}` scenario ({sc.duration_s:g} s)", bode=False)
    view = time_view(record.series, record.scenario, record.scenario.envelope)
    record = write_run_folder(record, out, {"timeseries.png": time_figure(record.series, title, view=view)}, request)
    written = "" if record.recording is None or record.recording.path is None else f"; {record.recording.path}"
    print(f"wrote {out}/timeseries.csv, timeseries.png, run.json ({record.scenario.samples} rows, "
          f"{sc.duration_s} s simulated){written}")
    for line in headline(record):
        print(f"  {line}")
    return finish("simulate", record)
