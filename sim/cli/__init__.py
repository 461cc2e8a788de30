"""The `gimbal` command line: one module per subcommand, each `add_parser(sub)` and `run(args)`.

Exit codes (sim.errors.ExitCode): 0 success, 1 a check failed, 2 bad input (one line on stderr, nothing
written), 130 interrupted.  Orchestration lives in the layers below; these modules parse, check the
options before any work, call them and print.
"""

from __future__ import annotations

import os
import sys

from engine_gimbal.sim.cli.options import OneLineParser, shipped_presets
from engine_gimbal.sim.errors import ExitCode, exit_code


def build_parser() -> OneLineParser:
    import engine_gimbal
    from engine_gimbal.sim.cli import (
        calibrate,
        check,
        compare,
        export,
        fit,
        frf,
        identify,
        linearize,
        margins,
        parameters,
        report,
        robust,
        simulate,
        sizing,
        sweep,
        tune,
    )

    p = OneLineParser(prog="gimbal",
                      description="Engine-gimbal thrust-vector-control actuator simulator (SI units inside).",
                      epilog="Exit codes: 0 success, 1 a check failed, 2 bad input, 130 interrupted.")
    p.add_argument("--version", action="version", version=f"gimbal {engine_gimbal.__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    presets = shipped_presets()
    linearize.add_parser(sub)
    calibrate.add_parser(sub)
    sweep.add_parser(sub, presets)
    simulate.add_parser(sub, presets)
    compare.add_parser(sub)
    identify.add_parser(sub)
    report.add_parser(sub)
    parameters.add_parser(sub)
    sizing.add_parser(sub)
    margins.add_parser(sub, presets)
    check.add_parser(sub)
    export.add_parser(sub, presets)
    frf.add_parser(sub)
    fit.add_parser(sub, presets)
    robust.add_parser(sub, presets)
    tune.add_parser(sub, presets)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except BrokenPipeError:  # the reader of stdout went away (`gimbal parameters | head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return int(ExitCode.OK)
    except (Exception, KeyboardInterrupt) as exc:
        code = exit_code(exc)
        if code is None:
            raise  # a bug: let the traceback show
        print(f"gimbal {args.command}: {'interrupted' if isinstance(exc, KeyboardInterrupt) else f'error: {exc}'}",
              file=sys.stderr)
        return int(code)
