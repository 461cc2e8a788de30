"""`gimbal fit`: update the model from a measured closed-loop response and say how far to trust it (fit)."""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path

from engine_gimbal.sim.cli.options import (
    ALIASES,
    add_aliases,
    add_config,
    add_controller,
    add_engine,
    add_model,
    run_folder,
    settings,
    show_config,
    workers_of,
)
from engine_gimbal.sim.errors import ExitCode
from engine_gimbal.sim.fit.data import CHANNELS, parse_holdout, read_fit_data
from engine_gimbal.sim.fit.estimate import check_points, fit_model, given_noise
from engine_gimbal.sim.fit.free import parse_free
from engine_gimbal.sim.fit.model import FitFailed, ModelFamily, check_family
from engine_gimbal.sim.fit.overlay import overlay_text
from engine_gimbal.sim.fit.record import fit_record, residual_csv
from engine_gimbal.sim.io import dumps, save_figure, staged_folder, write_atomic
from engine_gimbal.sim.output.fit import fit_text
from engine_gimbal.sim.output.plots.fit import fit_figure
from engine_gimbal.sim.plant.setup import load_setup

FILES = ("fit.json", "fitted.toml", "residuals.csv", "fit.png")


def add_parser(sub, presets):
    p = sub.add_parser(
        "fit", help="update the model from a measured closed-loop response (estimates, standard errors, overlay)",
        description="Fit registered parameters (--free) to a measured closed-loop response of x_l1 or x_p to the "
                    "command at one amplitude: weighted least squares on the loop balanced at that amplitude, then "
                    "refined on simulated stepped-sine sweeps (the compiled kernel), so the estimate is the "
                    "nonlinear model's. Prints the estimates with standard errors, the correlation matrix, "
                    "identifiability warnings, the residual per frequency and the prediction error at held-out "
                    "frequencies; writes a run folder with the updated values as a configuration overlay. Exit 0; "
                    "1 if the refinement does not converge or the model goes unstable; 2 on bad input.")
    p.add_argument("--measured", type=Path, required=True, metavar="CSV",
                   help="the measured response: the sweep's CSV format or omega_rad_s,amplitude_db,phase_deg (a rig's "
                        "time series: through `gimbal frf --timeseries` first)")
    p.add_argument("--channel", default="x_l1", choices=CHANNELS,
                   help="the response in the file: x_l1 (X_L1/X_c) or x_p (X_p/X_c) (default: x_l1)")
    p.add_argument("--source", default=None, metavar="NAME",
                   help="source of a sweep-format file (default: measured, else simulated)")
    p.add_argument("--amplitude-deg", type=float, default=None, metavar="A",
                   help="the test's command amplitude as gimbal angle, deg (default: the sweep file's amplitude_deg; "
                        "needed for a plain table)")
    p.add_argument("--free", required=True, metavar="LIST",
                   help="the parameters to fit: registered names (`gimbal parameters`), comma-separated, model values "
                        "included, each bounded by its plausible range or NAME=LO:HI inside it (SI units)")
    p.add_argument("--holdout", default=None, metavar="LIST",
                   help="frequencies of the data (rad/s, comma-separated) kept out of the fit; the prediction error "
                        "there is reported beside the fit residual (default: none)")
    p.add_argument("--noise-db", type=float, default=None, metavar="DB",
                   help="the data's amplitude noise (1 sigma, dB), with --noise-deg (default: estimated from the "
                        "residuals)")
    p.add_argument("--noise-deg", type=float, default=None, metavar="DEG",
                   help="the data's phase noise (1 sigma, deg), with --noise-db (default: estimated)")
    add_config(p)
    add_aliases(p)
    add_model(p)
    add_controller(p, presets)
    add_engine(p, workers=True)
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help=f"the run folder for {', '.join(FILES)}: new or empty (default: runs/fit-<date>-<time>)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    sets = settings(args, ALIASES)
    model = None if args.model is None else str(args.model)
    config = None if args.config is None else str(args.config)
    setup = load_setup(model, config, args.controller, sets)
    if args.show_config:
        sys.stdout.write(show_config(setup))
        return ExitCode.OK
    noise = given_noise(args.noise_db, args.noise_deg)
    free = parse_free(args.free, setup.parameters.values)
    data = read_fit_data(args.measured, args.channel, args.source, args.amplitude_deg, parse_holdout(args.holdout))
    out = run_folder(args.out, "fit")
    family = ModelFamily(model, config, args.controller, sets, free, data.channel, tuple(map(float, data.omega_rad_s)),
                         data.amplitude_deg, args.engine, workers_of(args))
    check_family(family)
    check_points(len(free), data)
    n_fit = int(data.fitted.sum())
    t0 = time.perf_counter()
    try:
        result = fit_model(family, data, noise, report=lambda text: print(text, file=sys.stderr))
    except FitFailed as exc:
        print(f"gimbal fit: failed: {exc}; nothing written", file=sys.stderr)
        return ExitCode.CHECK_FAILED
    digest = hashlib.sha256(args.measured.read_bytes()).hexdigest()
    preset = setup.preset.name
    header = (f"fit of {data.channel}/X_c at {data.amplitude_deg:g} deg, preset {preset}, "
              f"{model or 'the shipped 6th-order model'}; data {args.measured} ({n_fit} fit, "
              f"{int(data.holdout.sum())} held out)")
    carried = {name: (setup.parameters.values[name], layer) for name, layer in setup.parameters.overridden().items()}
    run_info = {"measured": str(args.measured), "measured_sha256": digest, "model": model, "config": config,
                "preset": preset, "sets": [f"{s.name}={s.value!r} ({s.origin})" for s in sets],
                "channel": data.channel, "amplitude_deg": data.amplitude_deg, "engine": args.engine,
                "wall_time_s": time.perf_counter() - t0, "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    provenance = [f"gimbal fit: the model updated from {args.measured} (sha256 {digest[:16]}...)",
                  f"{data.channel}/X_c at {data.amplitude_deg:g} deg, preset {preset}, "
                  f"{n_fit} fit and {int(data.holdout.sum())} held-out frequencies, {run_info['date']}",
                  f"model {model or 'the shipped models/engine_gimbal.xml'}, base config {config or 'none'}",
                  f"noise {result.final.noise.amplitude_db:.3g} dB / {result.final.noise.phase_deg:.3g} deg "
                  f"({result.final.noise.origin}); fit.json beside this file holds the correlations and residuals",
                  "use: gimbal sweep --config THIS_FILE (and --model the same model)"]
    for w in result.warnings:
        provenance.append(f"warning: {w}")
    overlay = overlay_text(result, carried, provenance, args.controller)
    text = fit_text(result, header)
    with staged_folder(out) as stage:
        write_atomic(stage / FILES[0], dumps(fit_record(result, run_info)))
        write_atomic(stage / FILES[1], overlay)
        write_atomic(stage / FILES[2], residual_csv(result))
        title = (f"{data.channel}/X_c at {data.amplitude_deg:g} deg, preset {preset}: {n_fit} fit and "
                 f"{int(data.holdout.sum())} held-out frequencies of {args.measured.name}")
        save_figure(fit_figure(result, title), stage / FILES[3])
    sys.stdout.write(text)
    print(f"wrote {out}/{', '.join(FILES)}")
    for w in result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    if not result.final.converged:
        return ExitCode.CHECK_FAILED
    return ExitCode.OK
