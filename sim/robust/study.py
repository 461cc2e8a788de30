"""A robustness study as a run folder that survives interruption: one row per sample, written as samples
finish, and the study resumed where it stopped.

The folder (`--out`):

    study.json    what the study is (inputs: base run, tolerances resolved, design, method, grid,
                  specification and its hash) and its state (running / complete), written first
    samples.csv   one row per sample: sample, replicate, role, the parameter values (SI), the figures
                  (evaluate.FIGURES), the linearized modes, the followed response on the grid, error;
                  appended (flushed, fsynced) as jobs finish, rewritten sorted by sample when complete
    verify.csv    --verify K: the K worst samples simulated, the same columns
    summary.json, bands.png (and a recording): written when the table is complete (study.outputs)

Rerunning the same command on the same folder reads its table, checks that its study.json describes
the very same study (same seed, same samples: anything else is refused), drops a row cut short by a
kill, and runs only the samples without a row: the finished table equals an uninterrupted run's.  A
sample that raised is a row with its error (and no figures), not a reason to stop.  Ctrl-C stops the
study (exit 130) with every finished row kept.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.executor import Executor
from engine_gimbal.sim.io import write_atomic
from engine_gimbal.sim.robust.design import Design
from engine_gimbal.sim.robust.evaluate import FIGURES, Evaluation, SampleJob, StudyBase
from engine_gimbal.sim.robust.tolerances import Tolerances

STUDY_JSON, TABLE, VERIFY_TABLE = "study.json", "samples.csv", "verify.csv"
SCHEMA = 1
CHUNK = {"linear": 8, "balanced": 1, "simulate": 2}  # samples per job (the simulated ones share one kernel batch)
ORIGIN = "study"  # the layer name of a sample's values (config.Setting.origin)


@dataclass(frozen=True)
class ModeCounts:
    """How many of each mode the table has columns for (the nominal plant's)."""

    composite: int
    structural_poles: int
    structural_zeros: int


@dataclass(frozen=True)
class Study:
    """A study: the base run, the tolerances, the samples, the route and the columns of its table."""

    base: StudyBase
    tolerances: Tolerances
    design: Design
    method: str
    modes: ModeCounts

    def settings(self, k: int) -> tuple[Setting, ...]:
        """Sample k's values as settings above the base run's."""
        return tuple(t.setting(v, ORIGIN) for t, v in zip(self.tolerances.parameters, self.design.values[k]))

    @property
    def mode_columns(self) -> list[str]:
        cols = []
        for kind, n in (("composite", self.modes.composite), ("structural_pole", self.modes.structural_poles),
                        ("structural_zero", self.modes.structural_zeros)):
            for i in range(1, n + 1):
                cols += [f"{kind}_{i}_rad_s", f"{kind}_{i}_zeta"]
        return cols

    @property
    def response_columns(self) -> list[str]:
        ch = self.base.channel
        return ([f"{ch}_db_at_{w:g}" for w in self.base.frequencies_rad_s]
                + [f"{ch}_deg_at_{w:g}" for w in self.base.frequencies_rad_s])

    @property
    def columns(self) -> list[str]:
        return (["sample", "replicate", "role", *self.design.names, *FIGURES, *self.mode_columns,
                 *self.response_columns, "error"])

    def inputs(self, spec_path: str | None) -> dict:
        """What identifies the study (study.json's "inputs"; a resumed study must match it exactly)."""
        b = self.base
        spec = None
        if spec_path is not None:
            spec = {"path": str(spec_path), "sha256": hashlib.sha256(Path(spec_path).read_bytes()).hexdigest()}
        return _plain({"schema": SCHEMA, "model": b.model, "config": b.config, "preset": b.preset,
                       "sets": [[s.name, s.value, s.origin] for s in b.sets],
                       "frequencies_rad_s": list(b.frequencies_rad_s), "amplitude_deg": b.amplitude_deg,
                       "channel": b.channel, "spec": spec, "method": self.method,
                       "tolerances": self.tolerances.as_dict(),
                       "design": {"kind": self.design.kind, "samples": len(self.design), "seed": self.design.seed,
                                  "replicates": self.design.replicates,
                                  "sha256": hashlib.sha256(self.design.values.tobytes()).hexdigest()},
                       "columns": self.columns})

    def row(self, k: int, e: Evaluation) -> dict:
        """Sample k's table row (strings) from its evaluation."""
        d = self.design
        out = {"sample": str(k), "replicate": str(int(d.replicate[k])), "role": d.role[k]}
        out.update({n: _num(v) for n, v in zip(d.names, d.values[k])})
        out.update({f: _num(e.figures.get(f, math.nan)) for f in FIGURES})
        modes = e.modes
        for kind, n, have in (("composite", self.modes.composite, modes.composite if modes else ()),
                              ("structural_pole", self.modes.structural_poles, modes.structural_poles if modes else ()),
                              ("structural_zero", self.modes.structural_zeros, modes.structural_zeros if modes else ())):
            for i in range(1, n + 1):
                w, z = have[i - 1] if i <= len(have) else (math.nan, math.nan)
                out[f"{kind}_{i}_rad_s"], out[f"{kind}_{i}_zeta"] = _num(w), _num(z)
        grid = self.base.frequencies_rad_s
        if e.response is not None:
            amp = 20 * np.log10(np.abs(e.response))
            phase = np.unwrap(np.degrees(np.angle(e.response)), period=360.0)
        else:
            amp = phase = np.full(len(grid), math.nan)
        cols = self.response_columns
        out.update({c: _num(v) for c, v in zip(cols, np.concatenate([amp, phase]))})
        out["error"] = e.error or ""
        return out


def _plain(obj):
    """JSON-normal form (what json.loads(json.dumps(obj)) gives), for comparing with a stored study."""
    return json.loads(json.dumps(obj))


def _num(x) -> str:
    """A number as its shortest exact text ('' for NaN)."""
    x = float(x)
    return "" if math.isnan(x) else repr(x)


def number(text: str) -> float:
    return math.nan if text == "" else float(text)


# ---- the run folder ---------------------------------------------------------------------------------


def open_folder(folder: Path, inputs: dict) -> bool:
    """Make `folder` the study's (new, empty, or holding this very study); True when resuming.
    InputError when it holds something else or another study (naming what differs)."""
    meta = folder / STUDY_JSON
    if meta.is_file():
        try:
            stored = json.loads(meta.read_text())["inputs"]
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(f"--out: {meta} is not a study record ({exc})") from None
        if stored != inputs:
            key = next((k for k in sorted(set(stored) | set(inputs)) if stored.get(k) != inputs.get(k)), "?")
            raise InputError(f"--out: expected the same study to resume (same tolerances, samples, seed, route, "
                             f"grid and specification), got {folder} holding another ({key!r} differs); choose "
                             f"a new --out")
        return True
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise InputError(f"--out: expected a new or empty folder or a study to resume, got {folder}, which "
                         f"{'is a file' if not folder.is_dir() else 'has other files in it'}")
    folder.mkdir(parents=True, exist_ok=True)
    write_state(folder, inputs, "running")
    return False


def write_state(folder: Path, inputs: dict, state: str, **extra) -> None:
    write_atomic(folder / STUDY_JSON, json.dumps({"kind": "robust", "state": state, "inputs": inputs, **extra},
                                                 indent=2) + "\n")


def read_table(path: Path, columns: list[str]) -> dict[int, dict]:
    """The complete rows of a study table, by sample; a last line cut short (a kill mid-write) is cut off
    the file.  InputError if its header is not `columns`."""
    if not path.exists():
        return {}
    data = path.read_bytes()
    keep = data[:data.rfind(b"\n") + 1]  # a line without its newline was being written when the study died
    if len(keep) != len(data):
        with open(path, "r+b") as f:
            f.truncate(len(keep))
    rows = list(csv.reader(io.StringIO(keep.decode())))
    if not rows:
        return {}
    if rows[0] != columns:
        raise InputError(f"--out: {path} has other columns than this study's; expected its own table")
    out = {}
    for r in rows[1:]:
        if len(r) == len(columns):
            row = dict(zip(columns, r))
            out[int(row["sample"])] = row
    return out


def _line(values: list[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


class TableWriter:
    """Appends rows to a study table, each line flushed and fsynced before the next sample counts as done."""

    def __init__(self, path: Path, columns: list[str]):
        self.columns = columns
        new = not path.exists() or path.stat().st_size == 0
        self.file = open(path, "a", newline="")
        if new:
            self._write(_line(columns))

    def _write(self, text: str) -> None:
        self.file.write(text)
        self.file.flush()
        os.fsync(self.file.fileno())

    def append(self, row: dict) -> None:
        self._write(_line([row[c] for c in self.columns]))

    def close(self) -> None:
        self.file.close()


def finish_table(path: Path, columns: list[str], rows: dict[int, dict]) -> None:
    """The complete table rewritten sorted by sample (atomically)."""
    write_atomic(path, "".join(_line(v) for v in [columns] + [[rows[k][c] for c in columns] for k in sorted(rows)]))


# ---- running the samples ----------------------------------------------------------------------------

Progress = Callable[[int, int, int, int], None]  # (done, running, failed, total)


def run_samples(study: Study, method: str, samples: list[int], path: Path, executor: Executor,
                progress: Progress | None = None) -> dict[int, dict]:
    """Every sample of `samples` evaluated by `method` into the table at `path` (those already in it
    skipped); returns the complete rows by sample."""
    columns = study.columns
    rows = read_table(path, columns)
    for k, row in rows.items():
        expected = study.row(k, Evaluation.failed(""))
        if any(row[n] != expected[n] for n in ("replicate", "role", *study.design.names)):
            raise InputError(f"--out: {path} row of sample {k} holds other parameter values than this study's")
    todo = [k for k in samples if k not in rows]
    total = len(samples)
    failed = sum(1 for k in samples if k in rows and rows[k]["error"])
    chunk = max(1, min(CHUNK[method], math.ceil(len(todo) / max(2 * executor.workers, 1))))
    jobs = [SampleJob(study.base, method, tuple((k, study.settings(k)) for k in todo[i:i + chunk]))
            for i in range(0, len(todo), chunk)]
    writer = TableWriter(path, columns)
    done = total - len(todo)
    left = len(todo)

    def show():
        if progress is not None:
            progress(done, min(executor.workers * chunk, left), failed, total)

    try:
        show()
        for outcome in executor.stream(jobs):
            job = jobs[outcome.index]
            results = (outcome.result if outcome.error is None
                       else [(k, Evaluation.failed(outcome.error)) for k, _ in job.samples])
            for k, e in results:
                row = study.row(k, e)
                writer.append(row)
                rows[k] = row
                done, left = done + 1, left - 1
                failed += 1 if e.error else 0
            show()
    finally:
        writer.close()
    return {k: rows[k] for k in samples}


def study_arrays(study: Study, rows: dict[int, dict]) -> dict:
    """The table's columns as arrays over the design's samples (NaN where a row has none)."""
    n = len(study.design)
    out = {}
    for c in (*FIGURES, *study.mode_columns, *study.response_columns):
        out[c] = np.array([number(rows[k][c]) if k in rows else math.nan for k in range(n)])
    out["error"] = [rows[k]["error"] if k in rows else "" for k in range(n)]
    return out


def worst_samples(study: Study, rows: dict[int, dict], k: int) -> list[int]:
    """The k samples (not the nominal) of lowest objective (specification score, else lowest gain margin)
    that evaluated, worst first."""
    key = "spec_score" if study.base.spec is not None else "gain_margin_db"
    scored = [(number(r[key]), s) for s, r in rows.items() if study.design.role[s] != "nominal"
              and math.isfinite(number(r[key]))]
    return [s for _, s in sorted(scored)[:k]]


def elapsed_since(t0: float) -> float:
    return time.perf_counter() - t0
