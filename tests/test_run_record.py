"""The run record: run.json and the CSV render from it and read back into it; a run resolves once.

The round trip uses a record built here (synthetic values, every field set) so it checks the schema
itself; the call count uses a real `gimbal sweep --rrd` in this process.
"""

import json
import sys
from dataclasses import replace

import numpy as np
import pytest

from engine_gimbal.sim import signals
from engine_gimbal.sim.cli import main
from engine_gimbal.sim.config import load_config
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.output.folder import write_run_folder
from engine_gimbal.sim.output.run import (
    SCHEMA_VERSION,
    Failure,
    FileRef,
    Inputs,
    RecordingInfo,
    RunRecord,
    RunStatus,
    ScenarioInfo,
    StudyRef,
    SweepInfo,
)
from engine_gimbal.sim.plant.setup import load_setup
from engine_gimbal.sim.timedomain.cosim import TimeSeries

W = np.array([10.0, 20.0, 67.0, 160.0])


def _inputs():
    return Inputs(FileRef("m.xml", "a" * 64), FileRef("c.toml", "b" * 64), "paper", {"hydraulics.bulk_modulus_pa": 1e9},
                  "c" * 64)


def _sweep_record():
    rows = tuple(FrequencyResponse(W, -0.1 * W + k, -W + 3 * k, ch, src, 0.5)
                 for k, (ch, src) in enumerate((ch, src) for ch in ("x_p", "open_loop")
                                               for src in ("simulated", "linearized", "small_signal")))
    info = SweepInfo(tuple(W), (0.5,), 4, 2, 1.25, {"x_p": True, "open_loop": False}, True, "asked for", 3.5, 16.7,
                     166748)
    status = RunStatus(["a warning"], [Failure("67 rad/s", 0.123, "MuJoCo: simulation unstable")])
    rec = RecordingInfo("/tmp/x.rrd", "the 67 rad/s instance", "written", 10.0, 67.0, 1.2, 0.37)
    return RunRecord("sweep", _inputs(), status, sweep=info, recording=rec, study=StudyRef("mc-1", 7),
                     versions={"mujoco": "4.0.1"}, responses=rows)


def _scenario_record():
    n = 50
    rng = np.random.default_rng(3)
    ts = TimeSeries(np.arange(n) * 1e-3, {s.name: rng.normal(size=(n, 1)) for s in signals.SIGNALS})
    info = ScenarioInfo("step", "a step", 0.05, 1.0, None, n, {"rod_settling_time_2pct_s": None, "peak_gimbal_angle_deg": 1.1})
    return RunRecord("scenario", _inputs(), RunStatus(), scenario=info, versions={"numpy": "2"}, series=ts)


@pytest.mark.parametrize("make", [_sweep_record, _scenario_record], ids=["sweep", "scenario"])
def test_folder_round_trip(make, tmp_path):
    record = make()
    write_run_folder(record, tmp_path / "run", {})
    back = RunRecord.from_folder(tmp_path / "run")
    assert back.to_json() == record.to_json()
    assert json.loads((tmp_path / "run" / "run.json").read_text())["schema_version"] == SCHEMA_VERSION
    if record.kind == "sweep":
        assert [(r.channel, r.source) for r in back.responses] == [(r.channel, r.source) for r in record.responses]
        for a, b in zip(back.responses, record.responses):
            np.testing.assert_array_equal(a.omega_rad_s, b.omega_rad_s)  # written at full precision
            np.testing.assert_array_equal(a.amplitude_db, b.amplitude_db)
            np.testing.assert_array_equal(a.phase_deg, b.phase_deg)
    else:
        np.testing.assert_array_equal(back.series.time, record.series.time)
        for s in signals.csv_signals():
            # exact except the degree column, whose scale 180/pi rounds once each way
            np.testing.assert_allclose(back.series[s.name], record.series[s.name], rtol=4e-16, atol=0)


def test_a_bad_field_is_one_line_naming_the_key(tmp_path):
    write_run_folder(_sweep_record(), tmp_path / "run", {})
    path = tmp_path / "run" / "run.json"
    obj = json.loads(path.read_text())
    obj["sweep"]["instance_steps"] = 1.5
    path.write_text(json.dumps(obj))
    with pytest.raises(InputError, match=r"'sweep.instance_steps' to be an integer, got 1.5"):
        RunRecord.from_folder(tmp_path / "run")
    obj["schema_version"] = 99
    path.write_text(json.dumps(obj))
    with pytest.raises(InputError, match=f"expected schema_version {SCHEMA_VERSION}, got 99"):
        RunRecord.from_folder(tmp_path / "run")


def test_status_is_failed_when_a_failure_is_listed():
    assert RunStatus().state == "ok" and RunStatus(["w"]).state == "ok"
    assert RunStatus([], [Failure("x", None, "y")]).state == "failed"
    assert replace(_sweep_record(), status=RunStatus()).to_json()["status"]["state"] == "ok"


def test_a_sweep_resolves_once(tmp_path, monkeypatch):
    """One `gimbal sweep --rrd` calls load_config, load_setup and linear_plant once each (counted
    through the interpreter's profile hook, so every reference to them counts, however imported)."""
    watched = {f.__code__: f.__name__ for f in (load_config, load_setup, linear_plant)}
    counts = dict.fromkeys(watched.values(), 0)

    def profile(frame, event, arg):
        if event == "call" and frame.f_code in watched:
            counts[watched[frame.f_code]] += 1

    monkeypatch.setenv("GIMBAL_RRD_STRICT", "1")
    sys.setprofile(profile)
    try:
        code = main(["sweep", "--frequencies", "60,70", "--out", str(tmp_path / "run"), "--rrd", str(tmp_path / "s.rrd")])
    finally:
        sys.setprofile(None)
    assert code == 0
    assert counts == {"load_config": 1, "load_setup": 1, "linear_plant": 1}
    record = RunRecord.from_folder(tmp_path / "run")
    assert record.recording.state == "written" and record.recording.omega_rad_s == 70.0
