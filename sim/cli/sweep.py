"""`gimbal sweep`: the stepped-sine frequency response, simulated and linearized, as a run folder."""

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
    workers_of,
)
from engine_gimbal.sim.cli.recording import recording_request
from engine_gimbal.sim.errors import ExitCode, InputError
from engine_gimbal.sim.frequency.sweep import (
    DEFAULT_FREQUENCIES,
    DENSE_FREQUENCIES,
    SweepJob,
    default_trace_omega,
    resolve,
    run_sweep,
)
from engine_gimbal.sim.frequency.tables import read_amplitude_schedule
from engine_gimbal.sim.output.folder import write_run_folder
from engine_gimbal.sim.output.plots.bode import bode_figure
from engine_gimbal.sim.output.records import sweep_record
from engine_gimbal.sim.plant.setup import load_setup


def add_parser(sub, presets):
    p = sub.add_parser("sweep", help="stepped-sine frequency response (simulated and linearized)",
                       description="Stepped-sine sweep of the co-simulation: every frequency side by side as "
                                   "lockstep instances; writes frequency_response.csv (simulated, linearized at the "
                                   "sweep's amplitude by harmonic balance, and small-signal), bode.png and run.json.")
    add_config(p)
    add_aliases(p)
    add_model(p)
    add_controller(p, presets)
    grid = p.add_mutually_exclusive_group()
    grid.add_argument("--frequencies", default=None,
                      help="comma-separated list, rad/s (default: 2 ... 160 rad/s, 20 points)")
    grid.add_argument("--dense", action="store_true", help="40-250 rad/s at 1 rad/s, for resonance work (default: off)")
    amp = p.add_mutually_exclusive_group()
    amp.add_argument("--amplitude-deg", type=float, default=None,
                     help="command amplitude as gimbal angle, deg (default 0.5)")
    amp.add_argument("--amplitudes", default=None, metavar="LIST",
                     help="an amplitude family: comma-separated gimbal-angle amplitudes, deg, each swept over the "
                          "whole grid in the same run (one curve per amplitude; default: one amplitude)")
    amp.add_argument("--amplitude-schedule", type=Path, default=None, metavar="FILE",
                     help="the amplitude per frequency: a CSV with header omega_rad_s,amplitude_deg (rad/s strictly "
                          "increasing, deg > 0), read linearly in log omega and log amplitude between rows and held "
                          "beyond them, at the sweep's frequencies (default: one amplitude)")
    p.add_argument("--direct", action="store_true",
                   help="also measure the loop gain by current injection (open_loop_direct) when Eq. 29-32 could "
                        "open the loop (default: only for presets where it cannot: feedforward, gain switching, "
                        "pressure feedback)")
    p.add_argument("--out", type=Path, default=None, help="output folder, new or empty (default: runs/sweep-<date>-<time>)")
    add_engine(p, workers=True)
    add_recording(p, "the 3-D engine and the signals of one frequency's instance, the Bode data, the run's report")
    p.add_argument("--rrd-omega", type=float, default=None,
                   help="with --rrd: which frequency's instance the recording shows in 3-D and over time, rad/s, "
                        "one of the sweep's (default: the one nearest the first composite rod-loop resonance)")
    p.set_defaults(func=run)
    return p


def _frequencies(args) -> tuple[float, ...]:
    if args.dense:
        return DENSE_FREQUENCIES
    if args.frequencies is None:
        return DEFAULT_FREQUENCIES
    try:
        return tuple(float(x) for x in args.frequencies.split(",") if x.strip())
    except ValueError:
        raise InputError(f"--frequencies: expected comma-separated numbers in rad/s, got {args.frequencies!r}") from None


def _amplitude(args):
    """The job's amplitude_deg: one value, a family (tuple) or a schedule (frequency.tables)."""
    if args.amplitude_schedule is not None:
        return read_amplitude_schedule(args.amplitude_schedule)
    if args.amplitudes is not None:
        try:
            values = tuple(float(x) for x in args.amplitudes.split(",") if x.strip())
        except ValueError:
            raise InputError(f"--amplitudes: expected comma-separated numbers in deg, got {args.amplitudes!r}") from None
        if not values:
            raise InputError(f"--amplitudes: expected at least one amplitude in deg, got {args.amplitudes!r}")
        if len(set(values)) != len(values):
            raise InputError(f"--amplitudes: expected distinct amplitudes, got {args.amplitudes!r}")
        return values
    return 0.5 if args.amplitude_deg is None else args.amplitude_deg


def _check_omega_timeline(frequencies) -> None:
    """The recording's Bode scalars sit on an integer timeline in milli-rad/s: frequencies must differ there."""
    keys = {round(1000 * w) for w in frequencies}
    if len(keys) != len(frequencies):
        raise InputError("--rrd: expected sweep frequencies at least 0.001 rad/s apart (the recording's omega "
                         "timeline is in milli-rad/s), got two closer than that")


def _left_out(record) -> dict:
    """The channels measured but not valid for the run's preset -> why (what the plot's legend says)."""
    measured = {r.channel for r in record.responses}
    return {ch: f"not valid for preset {record.inputs.preset} (Eq. 29-32 needs pure error feedback)"
            for ch in record.invalid_channels if ch in measured}


def run(args) -> int:
    workers_of(args)  # checked before any work
    job = SweepJob(None if args.model is None else str(args.model), None if args.config is None else str(args.config),
                   args.controller, _frequencies(args), _amplitude(args), direct=True if args.direct else None,
                   sets=settings(args, ALIASES))
    if args.show_config:
        sys.stdout.write(show_config(load_setup(job.model, job.config, job.preset, job.sets)))
        return ExitCode.OK
    out = run_folder(args.out, "sweep")
    rrd = rrd_target(args, out)
    if rrd is not None:
        _check_omega_timeline(job.frequencies_rad_s)
        if args.rrd_omega is not None and not any(abs(w - args.rrd_omega) <= 1e-9 * w for w in job.frequencies_rad_s):
            raise InputError(f"--rrd-omega: expected one of the sweep's frequencies "
                             f"({', '.join(f'{w:g}' for w in job.frequencies_rad_s)} rad/s), got {args.rrd_omega!r}")
    ctx = resolve(job)
    trace_omega = None
    if rrd is not None:
        trace_omega = default_trace_omega(ctx) if args.rrd_omega is None else args.rrd_omega
    result = run_sweep(ctx, progress=progress_bar("sweep"), trace_omega=trace_omega, engine=args.engine,
                       workers=workers_of(args))
    record = sweep_record(result)
    title = f"{Path(ctx.setup.plant.source).name}, preset {ctx.setup.preset.name}, {record.amplitude_text} (synthetic)"
    request = None
    if rrd is not None:
        tr = result.trace
        shows = (f"the {tr.omega_rad_s:g} rad/s instance (settles for {tr.settle_s:.3g} s, then fitted over "
                 f"{tr.measure_s:.3g} s)")
        request = recording_request(rrd, args.magnify, ctx.setup, tr.series, shows, bode=True,
                                    omega_rad_s=tr.omega_rad_s, settle_s=tr.settle_s, measure_s=tr.measure_s)
    figures = {"bode.png": bode_figure(list(record.valid_responses()), title, left_out=_left_out(record),
                                       saturated=record.sweep.saturated())} if record.responses else {}
    record = write_run_folder(record, out, figures, request)
    sw = record.sweep
    written = "" if record.recording is None or record.recording.path is None else f"; {record.recording.path}"
    files = "frequency_response.csv, bode.png, run.json" if record.responses else "run.json"
    print(f"wrote {out}/{files}  ({sw.wall_time_s:.1f} s wall, {sw.simulated_time_s:.1f} s simulated){written}")
    return finish("sweep", record)
