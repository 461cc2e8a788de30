"""`gimbal export`: the linear plant (state space, continuous and sampled) and the controller's
coefficients, as files other tools and the firmware read."""

from __future__ import annotations

import sys
from pathlib import Path

from engine_gimbal.control.export import c_header, controller_coefficients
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
from engine_gimbal.sim.io import dumps, staged_folder, write_atomic
from engine_gimbal.sim.linear.export import model_arrays, write_mat, write_npz
from engine_gimbal.sim.linear.linearize import plant_state_space
from engine_gimbal.sim.linear.operating import operating_point
from engine_gimbal.sim.plant.setup import load_setup

FILES = ("plant.npz", "plant.mat", "controller.json", "controller.h")


def add_parser(sub, presets):
    p = sub.add_parser(
        "export", help="write the linear plant (.npz, .mat) and the controller's coefficients (JSON, C header)",
        description="Export the linearized plant -- continuous A, B, C, D and the sampled model at the control period "
                    "with the computation delay, with input, output and state names and units -- as plant.npz and "
                    "plant.mat (MATLAB / python-control), and the controller preset's discrete coefficients (notch "
                    "biquads, PID and feedforward gains and filters, DPF) as controller.json and controller.h, into a "
                    "new folder. Exit 0, 2 on bad input.")
    add_config(p)
    add_aliases(p)
    add_model(p)
    add_controller(p, presets)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--rod-position-m", type=float, default=None, metavar="X",
                       help="linearize with the rod at X m from mid-stroke (default: mid-stroke)")
    where.add_argument("--gimbal-angle-deg", type=float, default=None, metavar="A",
                       help="linearize where the gimbal rests at A deg (default: mid-stroke)")
    p.add_argument("--hinge-moment-nm", type=float, default=None, metavar="M",
                   help="a held external moment about the gimbal axis, N m (default: none)")
    p.add_argument("--actual-supply-pa", type=float, default=None, metavar="PA",
                   help="the supply pressure the valve sees at the operating point, Pa, while the controller keeps "
                        "the current scaling of the nominal supply (--supply-pa sets the nominal one, to which the "
                        "scaling is matched; default: the nominal supply)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help=f"output folder, new or empty, for {', '.join(FILES)} (default: runs/export-<date>-<time>)")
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
    point = operating_point(args.rod_position_m, args.gimbal_angle_deg, args.hinge_moment_nm, "the operating point",
                            args.actual_supply_pa)
    out = run_folder(args.out, "export")
    try:
        ss = plant_state_space(setup.plant, setup.hydraulics, point=point)
    except ValueError as exc:
        raise InputError(f"operating point ({point.describe()}): {exc}") from None
    h, delay = setup.config.simulation.control_period, setup.config.control_delay
    about = (f"gimbal export: {Path(setup.plant.source).name}, {point.describe()}, supply "
             f"{setup.hydraulics.supply_pressure:g} Pa, thrust {setup.config.load.thrust:g} N (synthetic: a linearization "
             f"of the simulator's model)")
    arrays = model_arrays(ss, setup.plant.model, h, delay, about)
    coefficients = controller_coefficients(setup.preset, h)
    extra = {"current_per_metre_a_per_m": setup.current_per_metre, "delay_s": delay}
    with staged_folder(out) as stage:
        write_npz(stage / FILES[0], arrays)
        write_mat(stage / FILES[1], arrays)
        write_atomic(stage / FILES[2], dumps({**coefficients, **extra, "about": about}))
        write_atomic(stage / FILES[3], c_header(coefficients, extra, about))
    print(f"wrote {out}/{', '.join(FILES)}  ({len(ss.state_names)} states, sampled at {h:g} s with {delay:g} s delay; "
          f"preset {setup.preset.name})")
    return ExitCode.OK
