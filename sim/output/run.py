"""The run record: one in-memory description of a finished run, from which every output renders.

A `RunRecord` holds what was run (inputs with file hashes, the resolved job), how it went (a status
with warnings and failures), the results (frequency responses or a time series) and what was
recorded.  `to_json` gives run.json (the results themselves go to the CSV files beside it);
`from_folder` reads a run folder back into the same record, strictly: every field is checked and a
bad one is reported as one line naming the file, the key and what arrived.  run.json's layout is
this module's dataclasses, `SCHEMA_VERSION` marks it.
"""

from __future__ import annotations

import hashlib
import json
import platform
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import SWEEP_SOURCES, FrequencyResponse
from engine_gimbal.sim.frequency.tables import read_frf_table
from engine_gimbal.sim.sizing.budget import Capability, EngineFigures, SizingBasis
from engine_gimbal.sim.timedomain.cosim import TimeSeries
from engine_gimbal.sim.timedomain.measures import Envelope
from engine_gimbal.sim.timedomain.tables import read_timeseries

SCHEMA_VERSION = 2  # 2: amplitude families and schedules, the harmonic balance, the small_signal source
RUN_JSON, SWEEP_CSV, SCENARIO_CSV = "run.json", "frequency_response.csv", "timeseries.csv"
KINDS = ("sweep", "scenario")
SYNTHETIC = "synthetic: produced by the simulator, not measured"


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def versions() -> dict:
    """Versions of the software that made a run."""
    import mujoco
    import numpy as np
    import scipy

    import engine_gimbal

    return {"engine_gimbal": engine_gimbal.__version__, "python": platform.python_version(),
            "mujoco": mujoco.__version__, "numpy": np.__version__, "scipy": scipy.__version__}


@dataclass(frozen=True)
class FileRef:
    """A file a run read: its path as given and the SHA-256 of its bytes at the time."""

    path: str
    sha256: str

    @classmethod
    def of(cls, path: str | Path) -> FileRef:
        return cls(str(path), file_sha256(path))


@dataclass(frozen=True)
class Inputs:
    """What the run was made from: the files (defaults, an overlay), the preset, the values set above the
    defaults (name -> layer), the resolved value of every registered parameter with a hash of that set,
    the model values changed from the model file's (then the file's calibration table does not apply)
    and the co-simulation engine (the same numbers either way; recorded so a run can be redone as it was)."""

    model: FileRef
    config: FileRef
    preset: str
    parameters: dict = field(default_factory=dict)
    parameters_sha256: str | None = None
    overlay: FileRef | None = None
    overrides: dict = field(default_factory=dict)
    modified_model: tuple[str, ...] = ()
    engine: str = "compiled"  # the co-simulation that ran it: "compiled" (the kernel) or "reference" (numpy)


@dataclass(frozen=True)
class StudyRef:
    """The study a run belongs to (its folder holds one run folder per sample) and the sample's index."""

    study: str
    sample: int


@dataclass(frozen=True)
class Failure:
    """Where and when a run went wrong: the instance ("67 rad/s", "the scenario"), the time into it (s)
    and why."""

    instance: str
    time_s: float | None
    reason: str


@dataclass
class RunStatus:
    """How a run went: "ok" unless a failure is listed; warnings do not fail it."""

    warnings: list[str] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)

    @property
    def state(self) -> str:
        return "failed" if self.failures else "ok"


@dataclass(frozen=True)
class SweepInfo:
    """The resolved sweep: grid (rad/s), command amplitudes (deg: the family's values, or with a schedule
    the amplitude at each grid frequency), settling rule and cost."""

    frequencies_rad_s: tuple[float, ...]
    amplitudes_deg: tuple[float, ...]
    measure_periods: int
    settle_periods: int
    settle_s: float
    channels_valid: dict
    direct: bool  # the current-injection twin ran
    direct_reason: str
    wall_time_s: float
    simulated_time_s: float
    instance_steps: int
    envelope: dict = field(default_factory=dict)  # timedomain.measures.Envelope: the limits judged against
    limits: tuple = ()  # per instance: {"omega_rad_s", "amplitude_deg", the limit times (s), "max_abs_current_a",
    # "measure_s"} over its measuring window (frequency.sweep.window_limits); None for an instance that failed
    amplitude_schedule: tuple | None = None  # (omega_rad_s, amplitude_deg) rows of the schedule, if the sweep had one
    balance: tuple = ()  # per instance: the harmonic balance of its linearized twin (linear.balance.Balance.as_dict
    # and "amplitude_deg")

    def saturated(self, key: str = "valve_current_beyond_rated_s") -> tuple[float, ...]:
        """The frequencies (rad/s) at which `key` (one of measures.LIMIT_KEYS) was reached while measured."""
        return tuple(e["omega_rad_s"] for e in self.limits if e is not None and e[key] > 0.0)


@dataclass(frozen=True)
class ScenarioInfo:
    """The scenario run: what it was and its headline figures (SI, angles in deg; see scenarios)."""

    name: str
    description: str
    duration_s: float
    amplitude_deg: float
    frequency_rad_s: float | None  # sine scenarios only
    samples: int
    summary: dict
    envelope: dict = field(default_factory=dict)  # timedomain.measures.Envelope: the limits judged against


@dataclass(frozen=True)
class RecordingInfo:
    """The run's Rerun recording: where (None if it was not written), what it shows and its state."""

    path: str | None
    shows: str
    state: str  # "written", "failed: ...", "interrupted"
    magnify: float
    omega_rad_s: float | None = None  # sweeps: the traced instance
    settle_s: float | None = None
    measure_s: float | None = None


@dataclass
class RunRecord:
    """A run: inputs, status, the resolved job (sweep or scenario) and its results (not in run.json)."""

    kind: str
    inputs: Inputs
    status: RunStatus
    sweep: SweepInfo | None = None
    scenario: ScenarioInfo | None = None
    recording: RecordingInfo | None = None
    study: StudyRef | None = None
    versions: dict = field(default_factory=dict)
    data: str = SYNTHETIC
    schema_version: int = SCHEMA_VERSION
    sizing: SizingBasis | None = None  # the actuator's capability and the engine's figures (gimbal sizing)
    responses: tuple[FrequencyResponse, ...] = ()  # sweeps: every channel and source (the CSV)
    series: TimeSeries | None = None  # scenarios: one instance (the CSV)

    @property
    def synthetic(self) -> bool:
        return self.data.lower().startswith("synthetic")

    @property
    def invalid_channels(self) -> tuple[str, ...]:
        """The channels run.json flags not valid for this run's preset (sweeps; none for scenarios)."""
        return () if self.sweep is None else tuple(ch for ch, ok in self.sweep.channels_valid.items() if ok is False)

    def valid_responses(self) -> tuple[FrequencyResponse, ...]:
        """The responses of the channels valid for this run: what plots, reports and recordings show."""
        invalid = self.invalid_channels
        return tuple(r for r in self.responses if r.channel not in invalid)

    @property
    def amplitude_deg(self) -> float:
        """The command amplitude (deg); the first of a sweep's amplitudes."""
        return self.sweep.amplitudes_deg[0] if self.kind == "sweep" else self.scenario.amplitude_deg

    @property
    def amplitude_text(self) -> str:
        """The command amplitude in words: '0.5 deg', '0.05, 0.5, 2 deg' or 'scheduled 0.05-2 deg'."""
        if self.kind != "sweep":
            return f"{self.scenario.amplitude_deg:g} deg"
        a = self.sweep.amplitudes_deg
        if self.sweep.amplitude_schedule is not None:
            return f"scheduled {min(a):g}-{max(a):g} deg" if len(set(a)) > 1 else f"{a[0]:g} deg"
        return ", ".join(f"{x:g}" for x in a) + " deg"

    def to_json(self) -> dict:
        """run.json's content (the results stay out: they are the CSV)."""
        out = {"kind": self.kind, "schema_version": self.schema_version, "data": self.data,
               "status": {"state": self.status.state, "warnings": list(self.status.warnings),
                          "failures": [asdict(f) for f in self.status.failures]},
               "inputs": asdict(self.inputs)}
        out[self.kind] = asdict(self.sweep if self.kind == "sweep" else self.scenario)
        out["recording"] = None if self.recording is None else asdict(self.recording)
        out["study"] = None if self.study is None else asdict(self.study)
        out["sizing"] = None if self.sizing is None else self.sizing.as_dict()
        out["versions"] = dict(self.versions)
        return out

    def to_text(self) -> str:
        return json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n"  # strict JSON: no NaN

    @classmethod
    def from_json(cls, obj: Any, where: str = RUN_JSON) -> RunRecord:
        """A record (without results) from run.json's content; InputError naming the first bad field."""
        r = _Reader(where)
        top = r.table(obj, "")
        kind = r.choice(top, "kind", KINDS)
        version = r.get(top, "schema_version", int)
        if version != SCHEMA_VERSION:
            raise InputError(f"{where}: expected schema_version {SCHEMA_VERSION}, got {version!r} (written by another "
                             f"version of gimbal)")
        st = r.table(r.get(top, "status", dict), "status")
        failures = [Failure(r.get(f, "instance", str, "status.failures[]"), r.get(f, "time_s", float, "status.failures[]",
                                                                             optional=True),
                            r.get(f, "reason", str, "status.failures[]"))
                    for f in r.get(st, "failures", list, "status")]
        status = RunStatus([str(w) for w in r.get(st, "warnings", list, "status")], failures)
        inp = r.table(r.get(top, "inputs", dict), "inputs")

        def ref(key, optional=False):
            f = r.get(inp, key, dict, "inputs", optional=optional)
            return None if f is None else FileRef(r.get(f, "path", str, f"inputs.{key}"),
                                                  r.get(f, "sha256", str, f"inputs.{key}"))

        inputs = Inputs(ref("model"), ref("config"), r.get(inp, "preset", str, "inputs"),
                        r.get(inp, "parameters", dict, "inputs"),
                        r.get(inp, "parameters_sha256", str, "inputs", optional=True), ref("overlay", optional=True),
                        r.get(inp, "overrides", dict, "inputs"),
                        tuple(str(n) for n in r.get(inp, "modified_model", list, "inputs")),
                        r.get(inp, "engine", str, "inputs", optional=True) or "reference")  # runs before the kernel
        body = r.get(top, kind, dict)
        sweep = scenario = None
        if kind == "sweep":
            sweep = SweepInfo(tuple(r.numbers(body, "frequencies_rad_s", "sweep")),
                              tuple(r.numbers(body, "amplitudes_deg", "sweep")),
                              r.get(body, "measure_periods", int, "sweep"), r.get(body, "settle_periods", int, "sweep"),
                              r.get(body, "settle_s", float, "sweep"), r.get(body, "channels_valid", dict, "sweep"),
                              r.get(body, "direct", bool, "sweep"), r.get(body, "direct_reason", str, "sweep"),
                              r.get(body, "wall_time_s", float, "sweep"), r.get(body, "simulated_time_s", float, "sweep"),
                              r.get(body, "instance_steps", int, "sweep"), r.envelope(body, "sweep"),
                              tuple(r.number_table(e, f"sweep.limits[{k}]", nulls=True, optional=True)
                                                    for k, e in enumerate(r.get(body, "limits", list, "sweep"))),
                              r.schedule(body), tuple(r.number_table(e, f"sweep.balance[{k}]", nulls=True)
                                                      for k, e in enumerate(r.get(body, "balance", list, "sweep"))))
        else:
            scenario = ScenarioInfo(r.get(body, "name", str, "scenario"), r.get(body, "description", str, "scenario"),
                                    r.get(body, "duration_s", float, "scenario"),
                                    r.get(body, "amplitude_deg", float, "scenario"),
                                    r.get(body, "frequency_rad_s", float, "scenario", optional=True),
                                    r.get(body, "samples", int, "scenario"),
                                    r.number_table(r.get(body, "summary", dict, "scenario"), "scenario.summary", nulls=True),
                                    r.envelope(body, "scenario"))
        rec = r.get(top, "recording", dict, optional=True)
        recording = None if rec is None else RecordingInfo(
            r.get(rec, "path", str, "recording", optional=True), r.get(rec, "shows", str, "recording"),
            r.get(rec, "state", str, "recording"), r.get(rec, "magnify", float, "recording"),
            *(r.get(rec, k, float, "recording", optional=True) for k in ("omega_rad_s", "settle_s", "measure_s")))
        study = r.get(top, "study", dict, optional=True)
        study = None if study is None else StudyRef(r.get(study, "study", str, "study"), r.get(study, "sample", int, "study"))
        return cls(kind, inputs, status, sweep, scenario, recording, study, r.get(top, "versions", dict),
                   r.get(top, "data", str), version, r.sizing(top))

    @classmethod
    def from_folder(cls, folder: str | Path) -> RunRecord:
        """Read a run folder (run.json and its CSV) back into a record; InputError on anything amiss."""
        folder = Path(folder)
        what = "a run folder of gimbal sweep or gimbal simulate"
        if not folder.exists():
            raise InputError(f"RUN_DIR: expected {what}, got {folder}, which does not exist")
        if not folder.is_dir():
            raise InputError(f"RUN_DIR: expected {what}, got {folder}, which is a file")
        path = folder / RUN_JSON
        if not path.is_file():
            raise InputError(f"{folder}: expected {RUN_JSON} (written by gimbal sweep or gimbal simulate), found none")
        try:
            obj = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read {path}: {exc}") from None
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: expected JSON, got a syntax error at line {exc.lineno} column {exc.colno} "
                             f"({exc.msg})") from None
        record = cls.from_json(obj, str(path))
        if record.kind == "sweep":
            record.responses = tuple(_read_sweep_csv(folder / SWEEP_CSV, record))
        else:
            record.series = read_timeseries(folder / SCENARIO_CSV)
        return record


def _read_sweep_csv(path: Path, record: RunRecord) -> list[FrequencyResponse]:
    if not path.is_file():
        raise InputError(f"{path.parent}: expected {path.name} for a sweep run, found none")
    if not path.read_bytes().endswith(b"\n"):
        raise InputError(f"{path}: expected a complete table ending in a newline, got a truncated file")
    responses = read_frf_table(path, min_frequencies=1)  # a one-frequency sweep is a sweep
    if responses[0].channel is None:
        raise InputError(f"{path}: expected the sweep format (omega_rad_s,channel,source,amplitude_db,"
                         f"phase_deg), got the plain format without channel and source")
    if responses[0].amplitude_deg is None:
        raise InputError(f"{path}: expected the sweep format with its amplitude_deg column, got the earlier format "
                         f"without it (written by another version of gimbal)")
    present = {(r.channel, r.source) for r in responses}
    missing = [f"{ch}/{src}" for ch in record.sweep.channels_valid for src in SWEEP_SOURCES if (ch, src) not in present]
    if missing:
        raise InputError(f"{path}: expected every channel of {RUN_JSON} simulated, linearized and small_signal, got "
                         f"none for {', '.join(missing)} (a truncated or foreign table)")
    if record.sweep.amplitude_schedule is None:
        curves = {r.fixed_amplitude_deg for r in responses}
        if curves != set(record.sweep.amplitudes_deg):
            raise InputError(f"{path}: expected the amplitudes of {RUN_JSON} "
                             f"({', '.join(f'{a:g}' for a in record.sweep.amplitudes_deg)} deg), got "
                             f"{', '.join('scheduled' if a is None else f'{a:g}' for a in curves)}")
    return responses


class _Reader:
    """Strict access to run.json's content: every miss names the file, the dotted key and what arrived."""

    _KINDS = {str: "a string", int: "an integer", float: "a number", bool: "true or false", dict: "an object",
              list: "a list"}

    def __init__(self, where: str):
        self.where = where

    def table(self, obj, at: str) -> dict:
        if not isinstance(obj, dict):
            raise InputError(f"{self.where}: expected a JSON object{' at ' + at if at else ''}, got a JSON "
                             f"{type(obj).__name__}")
        return obj

    def get(self, obj: dict, key: str, kind: type, at: str = "", optional: bool = False):
        name = f"{at}.{key}" if at else key
        if key not in obj or obj[key] is None:
            if optional:
                return None
            raise InputError(f"{self.where}: expected key {name!r} ({self._KINDS[kind]}), got none")
        value = obj[key]
        ok = isinstance(value, bool) if kind is bool else (
            isinstance(value, (int, float)) and not isinstance(value, bool) if kind is float else
            isinstance(value, int) and not isinstance(value, bool) if kind is int else isinstance(value, kind))
        if not ok:
            raise InputError(f"{self.where}: expected {name!r} to be {self._KINDS[kind]}, got {json.dumps(value)[:60]}")
        return float(value) if kind is float else value

    def choice(self, obj: dict, key: str, choices: tuple[str, ...]) -> str:
        value = obj.get(key)
        if value not in choices:
            got = f"no {key!r} key" if key not in obj else repr(value)
            raise InputError(f"{self.where}: expected \"{key}\" {' or '.join(map(repr, choices))}, got {got}")
        return value

    def number_table(self, obj, at: str, nulls: bool = False, optional: bool = False) -> dict | None:
        """An object whose values are all numbers (or null where `nulls`); None for a null object when
        `optional`."""
        if obj is None and optional:
            return None
        self.table(obj, at)
        for k, v in obj.items():
            if not (v is None and nulls) and (isinstance(v, bool) or not isinstance(v, (int, float))):
                raise InputError(f"{self.where}: expected {at}.{k} to be a number{' or null' if nulls else ''}, got "
                                 f"{json.dumps(v)[:60]}")
        return dict(obj)

    def envelope(self, body: dict, at: str) -> dict:
        """The run's Envelope: every field of timedomain.measures.Envelope as a number, or {} (none recorded)."""
        env = self.number_table(self.get(body, "envelope", dict, at), f"{at}.envelope")
        names = [f.name for f in fields(Envelope)]
        if env and sorted(env) != sorted(names):
            raise InputError(f"{self.where}: expected {at}.envelope to hold {', '.join(names)}, got "
                             f"{', '.join(env) or 'nothing'}")
        return env

    def sizing(self, top: dict) -> SizingBasis | None:
        """The run's sizing basis (sizing.budget.SizingBasis), or None if it has none."""
        obj = self.get(top, "sizing", dict, optional=True)
        if obj is None:
            return None
        parts = {k: self.number_table(self.get(obj, k, dict, "sizing"), f"sizing.{k}") for k in ("capability", "engine")}
        for key, cls in (("capability", Capability), ("engine", EngineFigures)):
            names = sorted(f.name for f in fields(cls))
            if sorted(parts[key]) != names:
                raise InputError(f"{self.where}: expected sizing.{key} to hold {', '.join(names)}, got "
                                 f"{', '.join(sorted(parts[key])) or 'nothing'}")
        return SizingBasis.from_dict(parts)

    def schedule(self, body: dict) -> tuple | None:
        """sweep.amplitude_schedule: null, or a list of [omega_rad_s, amplitude_deg] pairs of numbers."""
        rows = self.get(body, "amplitude_schedule", list, "sweep", optional=True)
        if rows is None:
            return None
        if not rows or not all(isinstance(p, list) and len(p) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in p) for p in rows):
            raise InputError(f"{self.where}: expected sweep.amplitude_schedule to be null or a list of "
                             f"[omega_rad_s, amplitude_deg] pairs, got {json.dumps(rows)[:60]}")
        return tuple((float(w), float(a)) for w, a in rows)

    def numbers(self, obj: dict, key: str, at: str) -> list[float]:
        values = self.get(obj, key, list, at)
        if not values or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            raise InputError(f"{self.where}: expected {at}.{key!r} to be a non-empty list of numbers, got "
                             f"{json.dumps(values)[:60]}")
        return [float(v) for v in values]
