"""`gimbal robust`: a Monte Carlo robustness study over a tolerance file, locally or on a Dask cluster,
as a run folder that survives interruption (sim.robust)."""

from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path

from engine_gimbal.sim.cli.options import (
    ALIASES,
    add_aliases,
    add_config,
    add_controller,
    add_model,
    eta_text,
    frequency_grid,
    settings,
    show_config,
)
from engine_gimbal.sim.errors import ExitCode, InputError
from engine_gimbal.sim.executor import ONE_BLAS_THREAD, Processes, cluster_executor, machine_workers
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.spec import read_spec
from engine_gimbal.sim.io import check_target, dumps, save_figure, write_atomic
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.output.plots.robust import bands_figure
from engine_gimbal.sim.robust.design import DESIGNS, make_design
from engine_gimbal.sim.robust.evaluate import METHODS, StudyBase, modes_of
from engine_gimbal.sim.robust.study import (
    TABLE,
    VERIFY_TABLE,
    ModeCounts,
    Study,
    finish_table,
    open_folder,
    run_samples,
    worst_samples,
    write_state,
)
from engine_gimbal.sim.robust.summary import format_summary, response_bands, summarize
from engine_gimbal.sim.robust.tolerances import resolve_tolerances

SUMMARY, BANDS = "summary.json", "bands.png"
DEFAULT_SAMPLES, DEFAULT_REPLICATES, DEFAULT_SEED = 256, 8, 20
SCHEDULER = re.compile(r"^(tcp|tls|inproc|ucx)://[^\s/]+$")


def add_parser(sub, presets):
    p = sub.add_parser(
        "robust", help="robustness by Monte Carlo over a tolerance file (pass probability, bands, drivers)",
        description="A robustness study: every sample of a scrambled Sobol design (randomized replicates) or "
                    "of the corners of a tolerance file is a plant of its own (any registered parameter: "
                    "hydraulics, controller, delay, thrust, the model's structure), evaluated by the linear route "
                    "(the sample linearized, small-signal loop), the balanced loop at the command amplitude, or "
                    "simulated stepped-sine sweeps. Writes a run folder (samples.csv row by row as samples "
                    "finish, summary.json, bands.png); rerunning the same command on the folder resumes it. "
                    "Exit 0 when the study completes (failed samples are rows with their error), 2 on bad input, "
                    "130 interrupted (finished rows kept).")
    add_config(p)
    add_aliases(p)
    add_model(p)
    add_controller(p, presets)
    p.add_argument("--tolerances", type=Path, required=True, metavar="FILE",
                   help="the tolerance file (TOML: a distribution or corners per registered parameter, each with "
                        "its reason; see configs/tolerances/paper_actuator.toml)")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help=f"QMC samples over all replicates, a multiple of --replicates (with --sobol: base rows, "
                        f"each costing d + 2 samples; not with --design corners; default {DEFAULT_SAMPLES})")
    p.add_argument("--replicates", type=int, default=DEFAULT_REPLICATES, metavar="R",
                   help=f"independently scrambled replicates, whose spread gives the pass probability's interval "
                        f"(default {DEFAULT_REPLICATES})")
    p.add_argument("--design", choices=DESIGNS[::2], default="qmc",
                   help="qmc (scrambled Sobol) or corners (the full factorial of every parameter's corners) "
                        "(default qmc)")
    p.add_argument("--sobol", action="store_true",
                   help="a Saltelli design for variance-based (Sobol) indices of the objective (default: off)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"the design's seed (default {DEFAULT_SEED})")
    p.add_argument("--spec", type=Path, default=None, metavar="FILE",
                   help="a specification (TOML, as for gimbal check): each sample's check, pass probability "
                        "(default: none; the objective is then the lowest gain margin)")
    p.add_argument("--method", choices=METHODS, default="linear",
                   help="linear (each sample linearized, small-signal loop: thousands in seconds), balanced (the "
                        "loop balanced at --amplitude-deg through the describing functions, about a second a "
                        "sample) or simulate (stepped-sine sweeps of the co-simulation) (default linear)")
    p.add_argument("--verify", type=int, default=0, metavar="K",
                   help="after a linear or balanced study, simulate its K worst samples (verify.csv) (default 0)")
    p.add_argument("--frequencies", default=None, metavar="LIST",
                   help="the grid, comma-separated rad/s (default: the sweep's 20 frequencies 2 ... 160 rad/s)")
    p.add_argument("--amplitude-deg", type=float, default=0.5, metavar="A",
                   help="command amplitude as gimbal angle, deg, of the balanced and simulated routes (default 0.5)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"local worker processes (default: the machine's cores, {machine_workers()} here)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the samples on a dask.distributed cluster at this scheduler address (tcp://HOST:PORT) "
                        "instead of local workers (default: local)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="the study folder: new, empty, or this very study to resume (default: "
                        "runs/robust-<date>-<time>)")
    p.add_argument("--rrd", type=Path, default=None, metavar="FILE",
                   help="also write the bands as a Rerun recording (.rrd) (default: none)")
    p.set_defaults(func=run)
    return p


def _check(args) -> None:
    if not args.tolerances.is_file():
        raise InputError(f"--tolerances: expected a tolerance file, got {args.tolerances}, which does not exist")
    if args.sobol and args.design == "corners":
        raise InputError("--sobol: expected a QMC design (a Saltelli design is random), got it with --design corners")
    if args.verify < 0:
        raise InputError(f"--verify: expected K >= 0 samples to simulate, got {args.verify}")
    if args.verify and args.method == "simulate":
        raise InputError("--verify: expected a linear or balanced study (a simulated one is its own verification), "
                         "got --method simulate")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers: expected at least 1, got {args.workers}")
    if args.scheduler is not None:
        if args.workers is not None:
            raise InputError("--workers: expected either local workers or --scheduler, got both")
        if not SCHEDULER.match(args.scheduler):
            raise InputError(f"--scheduler: expected a scheduler address such as tcp://HOST:PORT, got {args.scheduler!r}")
    if not (0.0 < args.amplitude_deg <= 8.0):
        raise InputError(f"--amplitude-deg: expected 0 < A <= 8 deg (the command stroke), got {args.amplitude_deg!r}")
    if args.rrd is not None and args.rrd.suffix != ".rrd":
        raise InputError(f"--rrd: expected a file name ending in .rrd, got {str(args.rrd)!r}")


def _progress(label: str):
    """(done, running, failed, total) -> a bar on stderr when it is a terminal; silent otherwise."""
    if not sys.stderr.isatty():
        return None
    start = time.monotonic()

    def show(done: int, running: int, failed: int, total: int) -> None:
        f = done / total if total else 1.0
        n = int(30 * f)
        sys.stderr.write(f"\r{label} [{'#' * n}{'.' * (30 - n)}] {done}/{total} done, {running} running, "
                         f"{failed} failed  {eta_text(time.monotonic() - start, f):<16}")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def run(args) -> int:
    _check(args)
    spec = None if args.spec is None else read_spec(args.spec)
    base = StudyBase(None if args.model is None else str(args.model), None if args.config is None else str(args.config),
                     args.controller, settings(args, ALIASES), frequency_grid(args.frequencies), args.amplitude_deg, spec)
    setup = base.setup()
    if args.show_config:
        sys.stdout.write(show_config(setup))
        return ExitCode.OK
    out = check_target(Path(args.out) if args.out else Path("runs") / time.strftime("robust-%Y%m%d-%H%M%S"), "--out")
    tol = resolve_tolerances(args.tolerances, setup.parameters.values)
    kind = "saltelli" if args.sobol else args.design
    samples = args.samples if args.samples is not None or kind == "corners" else DEFAULT_SAMPLES
    design = make_design(tol, kind, samples, args.replicates, args.seed)
    nominal = modes_of(linear_plant(setup.plant, setup.hydraulics).small_signal)
    study = Study(base, tol, design, args.method, ModeCounts(len(nominal.composite), len(nominal.structural_poles),
                                                            len(nominal.structural_zeros)))
    inputs = study.inputs(None if args.spec is None else str(args.spec))
    inputs["verify"] = args.verify
    resumed = open_folder(out, inputs)
    executor = cluster_executor(args.scheduler) if args.scheduler else Processes(
        args.workers or machine_workers(), env=ONE_BLAS_THREAD)
    t0 = time.perf_counter()
    try:
        rows = run_samples(study, args.method, list(range(len(design))), out / TABLE, executor,
                           _progress(f"robust ({args.method})"))
        verify = None
        if args.verify:
            worst = worst_samples(study, rows, args.verify)
            verify = run_samples(study, "simulate", worst, out / VERIFY_TABLE, executor, _progress("verify (simulate)"))
    finally:
        if hasattr(executor, "close"):
            executor.close()
    finish_table(out / TABLE, study.columns, rows)
    if verify is not None:
        finish_table(out / VERIFY_TABLE, study.columns, verify)
    summary = summarize(study, rows, verify)
    _outputs(out, study, rows, summary, args)
    write_state(out, inputs, "complete", wall_time_s=time.perf_counter() - t0, resumed=resumed,
                workers=executor.workers, backend=type(executor).__name__)
    sys.stdout.write(format_summary(study, summary))
    print(f"wrote {out}/{TABLE}, {SUMMARY}, {BANDS}" + (f", {VERIFY_TABLE}" if verify is not None else "")
          + (f"; {args.rrd}" if args.rrd else ""))
    return ExitCode.OK


def _outputs(out: Path, study: Study, rows: dict, summary: dict, args) -> None:
    write_atomic(out / SUMMARY, dumps(json.loads(json.dumps(summary, default=float))))
    b = response_bands(study, rows)
    title = (f"{study.base.channel}: {len(study.design) - 1} samples, {study.design.kind} design, {study.method} route"
             + (f", against {study.base.spec.name}" if study.base.spec else "") + " (synthetic)")
    save_figure(bands_figure(b["omega_rad_s"], b["bands"], b["nominal"], study.base.spec, title, study.base.channel),
                out / BANDS)
    if args.rrd is not None:
        from engine_gimbal.sim.output.recording import write_recording

        rows_ = [FrequencyResponse(b["omega_rad_s"], b["nominal"][0], b["nominal"][1], study.base.channel, "nominal")]
        rows_ += [FrequencyResponse(b["omega_rad_s"], a, ph, study.base.channel, f"p{p:g}")
                  for p, (a, ph) in b["bands"].items()]
        write_recording(args.rrd, bode_rows=rows_, markdown=f"# robust study\n\n```\n{format_summary(study, summary)}```\n")
