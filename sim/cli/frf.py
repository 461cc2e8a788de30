"""`gimbal frf --timeseries FILE`: a measured stepped-sine record through the sweep's own estimator,
written in the sweep's CSV format (for compare, identify, check and margins)."""

from __future__ import annotations

from pathlib import Path

from engine_gimbal.sim.errors import ExitCode, InputError
from engine_gimbal.sim.frequency.response import SOURCES
from engine_gimbal.sim.frequency.rig import MEASURE_PERIODS, read_record, record_responses
from engine_gimbal.sim.frequency.tables import write_sweep_csv
from engine_gimbal.sim.io import check_target


def add_parser(sub):
    p = sub.add_parser(
        "frf", help="frequency response of a measured stepped-sine time series (the sweep's estimator)",
        description="Fit each segment of a stepped-sine record (CSV columns time_s, omega_rad_s, command and one or "
                    "more response columns; one contiguous segment per frequency) over its last whole periods with "
                    "the sweep's sine fit (sin, cos, constant, trend), and write response/command per response "
                    "column in the sweep's CSV format. Exit 0, 2 on bad input.")
    p.add_argument("--timeseries", type=Path, required=True, metavar="CSV", help="the stepped-sine record")
    p.add_argument("--out", type=Path, default=None, metavar="CSV",
                   help="the frequency-response CSV to write, replaced if present (default: <record>_frf.csv beside "
                        "the record)")
    p.add_argument("--measure-periods", type=int, default=MEASURE_PERIODS, metavar="N",
                   help=f"whole periods fitted at the end of each segment (default {MEASURE_PERIODS}, the sweep's)")
    p.add_argument("--source", default="measured", choices=SOURCES,
                   help="the source label written in the CSV (default: measured)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    out = args.out if args.out is not None else args.timeseries.with_name(f"{args.timeseries.stem}_frf.csv")
    if out.resolve() == args.timeseries.resolve():
        raise InputError(f"--out: expected a file apart from the record, got the record itself {out}")
    if out.is_dir():
        raise InputError(f"--out: expected a file path, got {out}, which is a folder")
    check_target(out, "--out")
    record = read_record(args.timeseries)
    responses = record_responses(record, args.measure_periods, args.source, str(args.timeseries))
    write_sweep_csv(out, responses)
    print(f"wrote {out}  ({len(record.segments)} frequencies, channels {', '.join(record.responses)})")
    return ExitCode.OK
