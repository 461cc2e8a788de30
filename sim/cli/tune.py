"""`gimbal tune`: controller parameters that meet a specification with the largest worst-case margin,
found by a seeded global search on the amplitude-aware linearized loop and verified by simulated sweeps."""

from __future__ import annotations

import dataclasses
import re
import sys
import time
from pathlib import Path

from engine_gimbal.sim.cli.options import (
    ALIASES,
    add_aliases,
    add_config,
    add_model,
    frequency_grid,
    run_folder,
    settings,
    show_config,
    workers_of,
)
from engine_gimbal.sim.errors import ExitCode, InputError
from engine_gimbal.sim.executor import ONE_BLAS_THREAD, Inline, Processes, machine_workers
from engine_gimbal.sim.frequency.spec import read_spec
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES
from engine_gimbal.sim.io import dumps, save_figure, staged_folder, write_atomic
from engine_gimbal.sim.output.plots.tune import response_of, tune_figure
from engine_gimbal.sim.output.tune import report_markdown, summary_text
from engine_gimbal.sim.plant.setup import load_setup
from engine_gimbal.sim.robust.design import make_design
from engine_gimbal.sim.robust.tolerances import resolve_tolerances
from engine_gimbal.sim.timedomain.sources import validate_frequencies
from engine_gimbal.sim.tune import record
from engine_gimbal.sim.tune.objective import (
    Problem,
    Requirements,
    assess,
    balanced_channels,
    candidate_preset,
    plant_of,
)
from engine_gimbal.sim.tune.search import SearchSettings, search
from engine_gimbal.sim.tune.space import GROUPS, build_space
from engine_gimbal.sim.tune.verify import Design, simulate_designs

FILES = ("tuned.toml", "tune.json", "bode.png", "report.md")
DEFAULT_FREE = "notch,pid,feedforward"
DEFAULT_SAMPLES = 8  # with --tolerances: plant samples the objective is taken over (each simulated twice); the
# polish costs one balanced loop per plant and candidate, so 8 keeps a default run under 10 minutes here
SAMPLE_ORIGIN = "tolerances"


def add_parser(sub, presets):
    p = sub.add_parser(
        "tune", help="tune the controller for a specification: global search, local polish, simulated verification",
        description="Search the free controller parameters (within their plausible ranges) for the largest scalar "
                    "margin of one or more specifications (the smallest margin / tolerance; > 0 passes), subject to "
                    "minimum stability margins and a stable sampled loop, on the amplitude-aware linearized loop at "
                    "the command amplitude (nominal plant, or the worst case / a quantile over tolerance samples). "
                    "Differential evolution then a compass-search polish; the winner and the start are verified by "
                    "simulated sweeps. Writes the tuned preset as a --config overlay with its provenance, tune.json, "
                    "a before/after Bode plot with the envelopes and a report. Exit 0 when the tuned design passes "
                    "every specification in simulation, 1 when not, 2 on bad input.")
    add_config(p)
    add_aliases(p)
    add_model(p)
    p.add_argument("--preset", default=None, metavar="NAME",
                   help=f"the start preset, one of {', '.join(presets)} or the --config's (default: the config's "
                        f"[control] preset)")
    p.add_argument("--spec", type=Path, action="append", required=True, metavar="FILE",
                   help="a specification (TOML, `gimbal check`'s format); repeatable: the objective is the smallest "
                        "score over them (they must share a channel and source)")
    p.add_argument("--free", default=DEFAULT_FREE, metavar="LIST",
                   help=f"comma-separated free parameters: registered names of the preset (full, or relative such as "
                        f"pid.k_p) or groups {', '.join(GROUPS)} (default {DEFAULT_FREE})")
    p.add_argument("--bound", action="append", default=[], metavar="NAME=LO:HI",
                   help="narrow a free parameter's bounds (SI), inside its plausible range; repeatable (default: the "
                        "plausible range)")
    p.add_argument("--add-notch", action="append", type=float, nargs="?", const=None, default=[], dest="add_notch",
                   metavar="OMEGA",
                   help="add a notch section, neutral at the start (zeros = poles), at OMEGA rad/s (default 100); its "
                        "parameters are free; repeatable (default: none)")
    p.add_argument("--add-dpf", action="store_true",
                   help="add a dynamic pressure feedback of zero gain at the start; its gain and time constant are "
                        "free (default: off)")
    p.add_argument("--tolerances", type=Path, default=None, metavar="TOML",
                   help="take the objective over plant samples of this tolerance file (gimbal robust's format), the "
                        "worst case or --quantile; both designs are simulated on every sample (default: the nominal)")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help=f"with --tolerances: the number of samples (scrambled Sobol, --seed), besides the nominal "
                        f"(default {DEFAULT_SAMPLES})")
    p.add_argument("--quantile", type=float, default=None, metavar="Q",
                   help="with --tolerances: maximize the lower Q quantile of the per-sample objectives instead of the "
                        "worst case, 0 < Q < 1 (default: the worst case)")
    p.add_argument("--amplitude-deg", type=float, default=0.5, metavar="A",
                   help="command amplitude as gimbal angle, deg: the sweep's, at which the specification is checked "
                        "(default 0.5)")
    p.add_argument("--frequencies", default=None, metavar="LIST",
                   help="comma-separated grid, rad/s, for the objective and the verifying sweeps (default: the sweep's "
                        f"{len(DEFAULT_FREQUENCIES)} frequencies, {DEFAULT_FREQUENCIES[0]:g}-{DEFAULT_FREQUENCIES[-1]:g})")
    p.add_argument("--min-gain-margin-db", type=float, default=Requirements.gain_margin_db, metavar="DB",
                   help=f"minimum gain margin on the small-signal and the amplitude-aware loop, dB "
                        f"(default {Requirements.gain_margin_db:g})")
    p.add_argument("--min-phase-margin-deg", type=float, default=Requirements.phase_margin_deg, metavar="DEG",
                   help=f"minimum phase margin, deg (default {Requirements.phase_margin_deg:g})")
    p.add_argument("--min-delay-margin-s", type=float, default=None, metavar="S",
                   help="minimum delay margin, s (default: one control period)")
    p.add_argument("--seed", type=int, default=SearchSettings.seed, help=f"the search's seed (default {SearchSettings.seed})")
    p.add_argument("--popsize", type=int, default=SearchSettings.popsize, metavar="M",
                   help=f"population per generation: M times the number of free parameters (default {SearchSettings.popsize})")
    p.add_argument("--generations", type=int, default=SearchSettings.generations, metavar="G",
                   help=f"at most G generations of differential evolution (default {SearchSettings.generations})")
    p.add_argument("--polish", type=int, default=SearchSettings.polish_evaluations, metavar="N",
                   help=f"evaluations of the compass-search polish, 0 for none (default {SearchSettings.polish_evaluations})")
    p.add_argument("--name", default=None, metavar="NAME",
                   help="the tuned preset's name in the overlay (default: <preset>-tuned)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"evaluate candidates on N worker processes (default: the machine's cores, {machine_workers()} here)")
    p.add_argument("--json", action="store_true", help="print tune.json instead of the summary (default: off)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help=f"write {', '.join(FILES)} into this new or empty folder (default: runs/tune-<date>-<time>)")
    p.set_defaults(func=run)
    return p


def _check(args) -> None:
    a = args.amplitude_deg
    if not (0.0 < a <= 8.0):
        raise InputError(f"--amplitude-deg: expected 0 < A <= 8 deg (the command stroke), got {a!r}")
    for flag, value, low in (("--popsize", args.popsize, 2), ("--generations", args.generations, 1),
                             ("--polish", args.polish, 0)):
        if value < low:
            raise InputError(f"{flag}: expected an integer >= {low}, got {value}")
    workers_of(args)
    if args.tolerances is None and (args.samples is not None or args.quantile is not None):
        raise InputError(f"{'--samples' if args.samples is not None else '--quantile'}: expected with --tolerances, "
                         f"got it without")
    if args.samples is not None and args.samples < 2:
        raise InputError(f"--samples: expected at least 2, got {args.samples}")
    if args.quantile is not None and not (0.0 < args.quantile < 1.0):
        raise InputError(f"--quantile: expected 0 < Q < 1, got {args.quantile!r}")
    if args.min_gain_margin_db < 0 or args.min_phase_margin_deg < 0 or (args.min_delay_margin_s or 0) < 0:
        raise InputError("--min-*-margin: expected minimum margins >= 0")
    if args.min_phase_margin_deg >= 180:
        raise InputError(f"--min-phase-margin-deg: expected below 180 deg, got {args.min_phase_margin_deg!r}")


def _specs(paths):
    specs = tuple(read_spec(p) for p in paths)
    first = specs[0]
    for s in specs[1:]:
        if (s.channel, s.source) != (first.channel, first.source):
            raise InputError(f"--spec {s.origin}: expected the channel and source of {first.origin} "
                             f"({first.channel}, {first.source}), got {s.channel}, {s.source}")
    return specs


def _samples(args, setup, seed: int):
    """The plant samples: the nominal alone, or the nominal and --samples draws of the tolerances."""
    if args.tolerances is None:
        return ((),), None
    tol = resolve_tolerances(args.tolerances, setup.parameters.values)
    control = [n for n in tol.names if n.startswith("control.")]
    if control:
        raise InputError(f"--tolerances: expected plant parameters (the controller is what is tuned), got {control[0]}")
    n = args.samples or DEFAULT_SAMPLES
    design = make_design(tol, "qmc", n + (n % 2), 2, seed)  # two replicates (make_design's minimum)
    rows = design.values[: n + 1]  # row 0 is the nominal
    return tuple(tuple(t.setting(float(v), SAMPLE_ORIGIN) for t, v in zip(tol.parameters, row)) for row in rows), tol


def run(args) -> int:
    _check(args)
    sets = settings(args, ALIASES)
    model = None if args.model is None else str(args.model)
    config = None if args.config is None else str(args.config)
    setup = load_setup(model, config, args.preset, sets)
    if args.show_config:
        sys.stdout.write(show_config(setup))
        return ExitCode.OK
    specs = _specs(args.spec)
    preset = setup.preset.name
    name = args.name or f"{preset}-tuned"
    if not re.fullmatch(r"[A-Za-z0-9_-]+", name) or name in setup.config.control.get("presets", {}):
        raise InputError(f"--name: expected a new preset name of letters, digits, '-' and '_' (not one of "
                         f"{', '.join(setup.config.control.get('presets', {}))}), got {name!r}")
    space = build_space(dict(setup.config.control), preset, [x for x in args.free.split(",") if x.strip()],
                        args.bound, args.add_notch, args.add_dpf)
    samples, tol = _samples(args, setup, args.seed)
    req = Requirements(args.min_gain_margin_db, args.min_phase_margin_deg, args.min_delay_margin_s)
    grid = validate_frequencies(frequency_grid(args.frequencies), setup.config.simulation.control_period)
    problem = Problem(model, config, preset, sets, space, specs, grid, args.amplitude_deg, req, samples, args.quantile)
    out = run_folder(args.out, "tune")
    search_settings = SearchSettings(args.seed, args.popsize, args.generations, SearchSettings.tol, args.polish)
    start = assess(problem, space.start_unit)
    say = (lambda text: print(f"tune: {text}", file=sys.stderr))
    say(f"{len(space.free)} free parameters, {len(samples)} plant{'s' if len(samples) > 1 else ''}; start objective "
        f"{start.objective:.4f} ({'feasible' if start.feasible else 'infeasible'})")
    workers = args.workers or machine_workers()
    executor = Processes(workers, env=ONE_BLAS_THREAD, persistent=True) if workers > 1 else Inline()
    try:
        return _tune(args, problem, setup, executor, start, name, tol, search_settings, out, say)
    finally:
        if hasattr(executor, "close"):
            executor.close()


def _tune(args, problem, setup, executor, start, name, tol, search_settings, out, say) -> int:
    """The search, the overlay, the verification and the outputs (the executor open)."""
    specs, samples, sets = problem.specs, problem.samples, problem.sets
    model, config, preset = problem.model, problem.config, problem.preset
    t0 = time.perf_counter()
    result = search(problem, executor, search_settings, say)
    tuned = problem.space.values(result.unit)
    header = _provenance(args, problem, tol, result, search_settings, preset)
    with staged_folder(out) as stage:
        overlay = stage / FILES[0]
        write_atomic(overlay, record.overlay_text(problem, setup, name, tuned, header))
        say("verifying by simulated sweeps (start and tuned"
            + (f", {len(samples)} plants each)" if len(samples) > 1 else ")"))
        designs = [Design("start", model, config, preset, sets), Design("tuned", model, str(overlay), None, ())]
        verification = simulate_designs(designs, specs, problem.frequencies_rad_s, args.amplitude_deg, samples,
                                        executor, None)
        wall = time.perf_counter() - t0
        doc = _record(args, problem, tol, start, result, search_settings, verification, name, tuned, wall)
        write_atomic(overlay, record.overlay_text(problem, setup, name, tuned,
                                                  header + _verified_lines(doc["verification"], specs)))
        doc["files"]["overlay_sha256"] = record.file_hash(overlay)
        write_atomic(stage / FILES[1], dumps(doc))
        save_figure(_figure(problem, setup, result, verification, name), stage / FILES[2])
        write_atomic(stage / FILES[3], report_markdown(doc, FILES[2]))
    sys.stdout.write(dumps(doc) if args.json else summary_text(doc))
    print(f"wrote {out}/{', '.join(FILES)}", file=sys.stderr if args.json else sys.stdout)
    nominal = verification.designs["tuned"][0]
    return ExitCode.OK if all(nominal.passed) and result.assessment.feasible else ExitCode.CHECK_FAILED


def _provenance(args, problem, tol, result, s, preset) -> list[str]:
    specs = ", ".join(f"{sp.origin} (sha256 {record.file_hash(sp.origin)[:12]})" for sp in problem.specs)
    lines = ["Tuned controller preset, written by `gimbal tune` (engine_gimbal).",
             f"start: preset {preset!r}" + (f", --config {args.config}" if args.config else "")
             + (f", --model {args.model} (pass it again)" if args.model else ""),
             f"specification(s): {specs}",
             f"tolerances: {args.tolerances} ({len(problem.samples)} plants incl. the nominal, "
             f"{'worst case' if problem.quantile is None else f'quantile {problem.quantile:g}'})" if tol else
             "tolerances: none (the nominal plant)",
             f"objective: the smallest specification score on the amplitude-aware linearized loop at "
             f"{problem.amplitude_deg:g} deg, subject to GM >= {problem.requirements.gain_margin_db:g} dB, "
             f"PM >= {problem.requirements.phase_margin_deg:g} deg, delay margin >= "
             f"{problem.requirements.delay_margin_s if problem.requirements.delay_margin_s is not None else 'one control period'}"
             f"{' s' if problem.requirements.delay_margin_s is not None else ''}, a stable sampled loop",
             f"search: seed {s.seed}, differential evolution popsize {s.popsize} x {len(problem.space.free)}, "
             f"{result.generations} generations, polish {s.polish_evaluations}; {result.evaluations} evaluations in "
             f"{result.wall_time_s:.0f} s",
             f"linearized objective of the tuned design: {result.assessment.objective:.6g} "
             f"({'feasible' if result.assessment.feasible else 'INFEASIBLE'})"]
    p = result.assessment.plants[0] if result.assessment.plants else None
    if p is not None:
        m = p.amplitude_margins
        lines.append(f"margins (amplitude-aware, nominal): GM {_fmt(m['gain_margin_db'])} dB, PM "
                     f"{_fmt(m['phase_margin_deg'])} deg, delay {_fmt(m['delay_margin_s'])} s; sampled-loop pole radius "
                     f"{p.pole_radius:.6f}")
    return lines


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def _verified_lines(v: dict, specs) -> list[str]:
    lines = []
    for label in ("start", "tuned"):
        d = v[label]
        parts = [f"{s.name}: score {_fmt(d['plants'][0]['scores'][s.name])}, "
                 f"{'pass' if d['plants'][0]['passed'][s.name] else 'FAIL'}"
                 + (f", pass rate {100 * d['pass_rate'][s.name]:.0f} % of {len(d['plants'])} plants"
                    if len(d["plants"]) > 1 else "") for s in specs]
        lines.append(f"verified by simulated sweeps, {label}: " + "; ".join(parts))
    return lines


def _record(args, problem, tol, start, result, s, verification, name, tuned, wall) -> dict:
    return {"schema": 1, "kind": "tune",
            "inputs": {"model": problem.model, "config": problem.config, "preset": problem.preset,
                       "sets": [[x.name, x.value, x.origin] for x in problem.sets],
                       "specs": [{"path": sp.origin, "name": sp.name, "sha256": record.file_hash(sp.origin)}
                                 for sp in problem.specs],
                       "tolerances": None if tol is None else {"path": str(args.tolerances),
                                                               "sha256": record.file_hash(args.tolerances),
                                                               "samples": len(problem.samples) - 1,
                                                               "seed": args.seed},
                       "aggregate": "worst" if problem.quantile is None else f"quantile {problem.quantile:g}",
                       "amplitude_deg": problem.amplitude_deg, "frequencies_rad_s": list(problem.frequencies_rad_s),
                       "requirements": {"gain_margin_db": problem.requirements.gain_margin_db,
                                        "phase_margin_deg": problem.requirements.phase_margin_deg,
                                        "delay_margin_s": problem.requirements.delay_margin_s,
                                        "stable_sampled_loop": True},
                       "added": [[x.name, x.value] for x in problem.space.added]},
            "name": name,
            "parameters": record.space_dict(problem, tuned),
            "search": record.search_dict(result, s),
            "linearized": {"start": record.assessment_dict(problem, start),
                           "tuned": record.assessment_dict(problem, result.assessment)},
            "verification": record.verification_dict(verification),
            "wall_time_s": wall,
            "files": {"overlay": FILES[0], "record": FILES[1], "figure": FILES[2], "report": FILES[3]}}


def _figure(problem, setup, result, verification, name):
    channel = problem.specs[0].channel
    grid = problem.frequencies_rad_s
    curves = []
    for label, preset_values in (("start", None), ("tuned", result.unit)):
        sim = verification.designs[label][0]
        u = problem.space.start_unit if preset_values is None else preset_values
        base, plant = plant_of(problem, ())
        candidate = dataclasses.replace(base, preset=candidate_preset(problem, problem.space.settings(u)))
        lin = balanced_channels(candidate, plant, grid, problem.amplitude_deg)[channel]
        shown = f"start {problem.preset}" if label == "start" else f"tuned {name}"
        if sim.response is not None:
            curves.append((f"{shown}, simulated", response_of(grid, sim.response, channel, "simulated"), True, label))
        curves.append((f"{shown}, linearized (balanced)", response_of(grid, lin, channel, "linearized"), False, label))
    return tune_figure(problem.specs, curves, f"{channel} at {problem.amplitude_deg:g} deg, nominal plant: start {problem.preset} and tuned {name}")
