"""The `gimbal` command line.  Exit codes: 0 success, 1 a check failed, 2 bad input."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def _fmt_modes(modes) -> str:
    return ", ".join(f"{m.omega_rad_s:.2f} rad/s / {m.zeta:.4f}" for m in modes) or "-"


def cmd_linearize(args) -> int:
    from sim.io import dumps
    from sim.linearize import plant_modes, plant_state_space
    from sim.plant import hydraulic_natural_frequency, load_setup, total_inertia

    setup = load_setup(args.model, args.config)
    pm = plant_modes(plant_state_space(setup.plant, setup.hydraulics))
    result = {
        "model": str(setup.plant.source),
        "structural_poles": [m.as_dict() for m in pm.structural_poles],
        "structural_zeros": [m.as_dict() for m in pm.structural_zeros],
        "composite_poles": [m.as_dict() for m in pm.composite_poles],
        "real_poles": [m.as_dict() for m in pm.real_poles],
        "total_inertia_kg_m2": total_inertia(setup.plant),
        "arm_m": setup.plant.arm,
        "hydraulic_natural_frequency_rad_s": hydraulic_natural_frequency(setup.plant, setup.hydraulics),
    }
    if args.json:
        sys.stdout.write(dumps(result))
        return EXIT_OK
    print(f"model                      {result['model']}")
    print(f"total inertia about gimbal {result['total_inertia_kg_m2']:.2f} kg m^2   arm R {result['arm_m']:.3f} m")
    print(f"sqrt(K_h/M)                {result['hydraulic_natural_frequency_rad_s']:.2f} rad/s")
    print("poles and zeros (omega rad/s / zeta), 0-400 rad/s:")
    print(f"  X_L1/X_p poles           {_fmt_modes(pm.structural_poles)}")
    print(f"  X_L1/X_p zeros           {_fmt_modes(pm.structural_zeros)}")
    print(f"  X_p/current poles        {_fmt_modes(pm.composite_poles)}")
    print(f"  real poles (rad/s)       {', '.join(f'{m.omega_rad_s:.4g}' for m in pm.real_poles) or '-'}")
    return EXIT_OK


def cmd_calibrate(args) -> int:
    from sim.calibrate import FREQ_TOLERANCE, ZETA_TOLERANCE, calibrate, comparison_table, within_tolerance, write_model
    from sim.config import load_config

    config = load_config(args.config)
    orders = (6, 4) if args.order == "both" else (int(args.order),)
    ok = True
    for order in orders:
        print(f"calibrating the {order}th-order model (least squares, deterministic)...", file=sys.stderr, flush=True)
        design = calibrate(order, config.hydraulics, verbose=0)
        rows = comparison_table(design, config.hydraulics)
        print(f"{order}th-order model: target against achieved (frequency tolerance {FREQ_TOLERANCE:.0%}, damping {ZETA_TOLERANCE:.0%} relative)")
        print(f"  {'quantity':<18} {'omega target':>12} {'achieved':>9} {'zeta target':>12} {'achieved':>9}")
        for name, wt, wa, zt, za in rows:
            flag = "" if within_tolerance(wt, wa, zt, za) else "   <-- outside tolerance"
            print(f"  {name:<18} {wt:12.2f} {wa:9.2f} {zt:12.3f} {za:9.3f}{flag}")
        ok &= all(within_tolerance(*r[1:]) for r in rows)
        if args.write:
            path = write_model(design, config.hydraulics)
            print(f"  wrote {path}")
    return EXIT_OK if ok else EXIT_CHECK_FAILED


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="gimbal", description="Engine-gimbal thrust-vector-control actuator simulator (SI units inside).",
                epilog="Exit codes: 0 success, 1 a check failed, 2 bad input.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    common = _Parser(add_help=False)
    common.add_argument("--config", type=Path, default=None, help="TOML configuration (default: configs/default.toml)")

    lin = sub.add_parser("linearize", parents=[common], help="poles and zeros of the linearized plant",
                         description="Linearize MuJoCo plus the hydraulic ODE at rest (mid-stroke) and print the "
                                     "structural poles and zeros of X_L1/X_p and the poles of X_p/valve current.")
    lin.add_argument("--model", type=Path, default=None, help="MJCF model (default: models/engine_gimbal.xml)")
    lin.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    lin.set_defaults(func=cmd_linearize)

    cal = sub.add_parser("calibrate", parents=[common], help="fit the model to the identified resonances (Tables 3, 4)",
                         description="Fit structure, damping and oil column so that the linearized plant reproduces "
                                     "Table 4 (6th order) or Table 3 (4th order); print target against achieved.")
    cal.add_argument("--order", choices=("4", "6", "both"), default="both", help="which model (default: both)")
    cal.add_argument("--write", action="store_true", help="write models/engine_gimbal.xml / engine_gimbal_4th.xml")
    cal.set_defaults(func=cmd_calibrate)
    return p


def main(argv: list[str] | None = None) -> int:
    from sim.errors import InputError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"gimbal {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as exc:  # domain errors of hydraulics/ and control/ are ValueErrors too
        print(f"gimbal {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"gimbal {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
