"""Options several subcommands share, and the checks on them that run before any work."""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from engine_gimbal import resources
from engine_gimbal.sim import params
from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.errors import ExitCode, InputError
from engine_gimbal.sim.executor import machine_workers
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES
from engine_gimbal.sim.io import check_target
from engine_gimbal.sim.output.recording.scene import DEFAULT_MAGNIFY, MAX_MAGNIFY
from engine_gimbal.sim.timedomain.batch import DEFAULT_ENGINE, ENGINES


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2."""

    def error(self, message: str):
        self.exit(ExitCode.BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def shipped_presets() -> tuple[str, ...]:
    """The controller presets of the shipped configuration (for help texts; read, not validated)."""
    return tuple(tomllib.loads(resources.default_config().read_text())["control"]["presets"])


def add_config(parser, sets: bool = True) -> None:
    """--config (an overlay of the shipped defaults); with `sets` also --set and --show-config."""
    parser.add_argument("--config", type=Path, default=None, metavar="FILE",
                        help="TOML overlay of the shipped configs/default.toml: only the keys it changes, and an "
                             "optional [model] table of model values (default: none)")
    if not sets:
        return
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="sets",
                        help="set one registered parameter (SI units; `gimbal parameters` lists them), above "
                             "--config; repeatable, later ones win (default: none)")
    parser.add_argument("--show-config", action="store_true",
                        help="print every resolved parameter with the layer that set it and exit (default: off)")


# flag -> (dest, parameter, SI per flag unit): --set aliases, the edge's unit converted once here
ALIASES = {"--supply-pa": ("supply_pa", "hydraulics.supply_pressure_pa", 1.0),
           "--thrust-kn": ("thrust_kn", "load.thrust_n", 1e3)}


def add_aliases(parser) -> None:
    """The convenience flags that stand for --set values (ALIASES)."""
    parser.add_argument("--supply-pa", type=float, default=None, metavar="PA",
                        help="supply pressure, Pa: an alias of --set hydraulics.supply_pressure_pa=PA "
                             "(default: the configuration's)")
    parser.add_argument("--thrust-kn", type=float, default=None, metavar="KN",
                        help="fire the engine: follower thrust along the chamber axis, kN (the paper's engine: "
                             "1200); an alias of --set load.thrust_n=1000*KN (default: the configuration's, 0 = "
                             "the unfired test stand)")


def settings(args, aliases: dict | None = None) -> tuple[Setting, ...]:
    """The --set values and the alias flags that stand for them ({flag: (dest, parameter name, SI per
    unit of the flag)}), in command-line order for --set, aliases last."""
    out = [Setting.parse(text) for text in getattr(args, "sets", [])]
    for flag, (dest, name, scale) in (aliases or {}).items():
        value = getattr(args, dest, None)
        if value is not None:
            out.append(Setting(name, params.checked(name, value * scale, flag), flag))
    return tuple(out)


def show_config(setup) -> str:
    """The resolved parameter table: the layers, then name, value, unit, layer and plausible range."""
    ps = setup.parameters
    lines = ["layers, lowest first: " + " < ".join(ps.layers), ""]
    width = max(len(n) for n in ps.values)
    lines.append(f"{'parameter':<{width}}  {'value':>13}  {'unit':<10}  {'layer':<22}  plausible")
    for name in sorted(ps.values):
        p = params.parameter(name)
        value = ps.values[name]
        flag = "" if params.implausible(name, value) is None else "  <-- outside"
        rng = "-" if p.plausible is None else f"{p.plausible[0]:.4g} .. {p.plausible[1]:.4g}"
        lines.append(f"{name:<{width}}  {value:>13.6g}  {p.unit:<10}  {ps.origins[name]:<22}  {rng}{flag}")
    if ps.modified_model:
        lines += ["", "modified model: " + ", ".join(ps.modified_model)
                  + " (the model file's calibration table does not describe this run)"]
    return "\n".join(lines) + "\n"


def add_model(parser) -> None:
    parser.add_argument("--model", type=Path, default=None, help="MJCF model (default: the shipped models/engine_gimbal.xml)")


def add_controller(parser, presets) -> None:
    parser.add_argument("--controller", default=None, metavar="PRESET",
                        help=f"controller preset, one of {', '.join(presets)} (default: the config's [control] preset)")


def add_engine(parser, workers: bool) -> None:
    """--engine (compiled or reference); with `workers` also --workers."""
    parser.add_argument("--engine", choices=ENGINES, default=DEFAULT_ENGINE,
                        help="the co-simulation: compiled (the numba kernel, MuJoCo's own speed) or reference (the "
                             "numpy loop, the oracle the kernel is tested against); the numbers are the same "
                             f"(default {DEFAULT_ENGINE})")
    if workers:
        parser.add_argument("--workers", type=int, default=None, metavar="N",
                            help="run the instances on N workers: threads for the compiled engine, processes for "
                                 "the reference one; the numbers do not depend on N (default: the machine's cores, "
                                 f"{machine_workers()} here)")


def workers_of(args) -> int | None:
    """--workers, checked: None (the machine's cores) or at least 1."""
    n = getattr(args, "workers", None)
    if n is not None and n < 1:
        raise InputError(f"--workers: expected at least 1, got {n}")
    return n


def add_recording(parser, what: str) -> None:
    parser.add_argument("--rrd", type=Path, default=None,
                        help=f"also write an offline Rerun recording to this .rrd file, replaced if it exists; it "
                             f"records {what}. Its folder must exist (or be --out); a logging failure warns and the "
                             "run goes on (default: none)")
    parser.add_argument("--magnify", type=float, default=None,
                        help=f"with --rrd: factor on the compliant mounts' deflection in the recording's magnified 3-D "
                             f"view, 0 to {MAX_MAGNIFY:g}; 0 leaves that view out (default {DEFAULT_MAGNIFY:g})")


def run_folder(out: Path | None, kind: str) -> Path:
    """The output folder of a run: `out`, which must be new or empty, or runs/<kind>-<date>-<time>;
    checked before any work (the folder itself is made when the run is done, see io.staged_folder)."""
    folder = Path(out) if out else Path("runs") / time.strftime(f"{kind}-%Y%m%d-%H%M%S")
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise InputError(f"--out: expected a new or empty folder, got {folder}, which "
                         f"{'is a file' if not folder.is_dir() else 'has files in it'}")
    return check_target(folder, "--out")


def rrd_target(args, out: Path) -> Path | None:
    """The --rrd target, absolute, checked before any work (None without --rrd): a .rrd file we may
    create, inside the run folder `out` (made by the run) or anywhere writable."""
    if args.rrd is None:
        given = [o for o, v in (("--magnify", args.magnify), ("--rrd-omega", getattr(args, "rrd_omega", None)))
                 if v is not None]
        if given:
            raise InputError(f"{given[0]}: expected together with --rrd FILE, got it without")
        return None
    factor = DEFAULT_MAGNIFY if args.magnify is None else args.magnify
    if not (np.isfinite(factor) and 0 <= factor <= MAX_MAGNIFY):
        raise InputError(f"--magnify: expected a factor from 0 (no magnified view) to {MAX_MAGNIFY:g}, got {factor!r}")
    args.magnify = factor
    path = Path(args.rrd)
    if path.suffix != ".rrd":
        raise InputError(f"--rrd: expected a file name ending in .rrd, got {str(path)!r}")
    if path.is_dir():
        raise InputError(f"--rrd: expected a file, got the folder {path}")
    path = path.resolve()
    if path == Path(out).resolve():
        raise InputError(f"--rrd: expected a file apart from the --out folder, got the same path {path}")
    if path.parent != Path(out).resolve():
        if not path.parent.exists():
            raise InputError(f"--rrd: expected a file in an existing folder (a recording makes no folders), got "
                             f"{args.rrd}, whose folder {path.parent} does not exist")
        check_target(path, "--rrd")
    return path


def finish(command: str, record) -> int:
    """Print the run's warnings (one line each) and, if it failed, one line naming the first failure;
    the exit code: 0, or 1 for a failed run (its folder is written, marked failed in run.json)."""
    for w in record.status.warnings:
        print(f"warning: {w}", file=sys.stderr)
    if record.status.state != "failed":
        return ExitCode.OK
    f = record.status.failures
    first = f[0]
    more = f" (and {len(f) - 1} more; run.json lists them)" if len(f) > 1 else ""
    when = "" if first.time_s is None else f" at {first.time_s:.4g} s"
    print(f"gimbal {command}: failed: {first.instance}{when}: {first.reason}{more}; the run folder is written, "
          f"marked failed", file=sys.stderr)
    return ExitCode.CHECK_FAILED


def eta_text(elapsed_s: float, fraction: float) -> str:
    """The time left at this pace, for a progress line: "ETA 12 s", "ETA 3 min 05 s", "ETA --" before any
    progress, "done in 41 s" at the end."""
    if fraction >= 1.0:
        return f"done in {_duration(elapsed_s)}"
    if fraction <= 0.0 or elapsed_s <= 0.0:
        return "ETA --"
    return f"ETA {_duration(elapsed_s * (1.0 - fraction) / fraction)}"


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, rest = divmod(int(round(seconds)), 60)
    return f"{minutes} min {rest:02d} s"


def progress_bar(label: str, clock=time.monotonic):
    """A progress callback drawing a bar with the time left (from the pace so far) on stderr when it is a
    terminal; silent otherwise."""
    if not sys.stderr.isatty():
        return None
    start = clock()

    def show(fraction: float) -> None:
        n = int(30 * fraction)
        sys.stderr.write(f"\r{label} [{'#' * n}{'.' * (30 - n)}] {100 * fraction:5.1f} %  "
                         f"{eta_text(clock() - start, fraction):<16}")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def frequency_grid(text: str | None) -> tuple[float, ...]:
    """--frequencies LIST: comma-separated rad/s, at least two, increasing, > 0 (default: the sweep's grid)."""
    if text is None:
        return DEFAULT_FREQUENCIES
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise InputError(f"--frequencies: expected comma-separated numbers in rad/s, got {text!r}") from None
    if len(values) < 2 or any(b <= a for a, b in zip(values, values[1:])) or values[0] <= 0:
        raise InputError(f"--frequencies: expected at least two increasing frequencies > 0 rad/s, got {text!r}")
    return values
