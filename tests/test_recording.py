"""Rerun recordings (--rrd): written strictly, read back with rerun.chunk.RrdReader, values checked
against the simulation's own arrays, and accepted by `rerun rrd verify`."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_runner import run_gimbal

from engine_gimbal.sim.frequency.tables import read_frf_table

RERUN = Path(sys.executable).with_name("rerun")  # the viewer/CLI binary rerun-sdk installs next to python
STRICT = {"GIMBAL_RRD_STRICT": "1"}  # a logging failure fails the run, not just warns
SCENE_BODIES = ("thrust_frame", "cylinder", "rod", "engine_head", "nozzle", "turbopump")
MAGNIFY = 10.0


def _gimbal(*args):
    """`gimbal ARGS...` in-process with strict recording."""
    return run_gimbal(*args, setenv=STRICT)


def _read(path: Path) -> dict:
    """entity path -> list of pyarrow record batches, from the recording file."""
    from rerun.chunk import RrdReader

    out = {}
    for chunk in RrdReader(str(path)).stream().collect().stream():
        out.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
    return out


def _column(batches, name: str, time: str | None = None):
    """(times, values) of one component column over all batches of an entity, sorted by `time`:
    times in s (a duration timeline is integer ns) or as logged (a sequence), values one row each."""
    import pyarrow as pa

    times, values = [], []
    for b in batches:
        if name not in b.schema.names:
            continue
        col = flat = b.column(name)
        while pa.types.is_list(flat.type) or pa.types.is_fixed_size_list(flat.type):
            flat = flat.flatten()  # one value per row: list<...> down to the numbers
        values.append(np.asarray(flat.to_numpy(zero_copy_only=False), float).reshape(len(col), -1))
        if time:
            t = b.column(time)
            times.append(t.cast(pa.int64()).to_numpy() * (1e-9 if pa.types.is_duration(t.type) else 1.0))
    v = np.concatenate(values)
    if not time:
        return None, v
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def _scalars(batches, time="sim_time"):
    t, v = _column(batches, "Scalars:scalars", time)
    return t, v[:, 0]


@pytest.fixture(scope="module")
def step_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("rrd_step")
    r = _gimbal("simulate", "--scenario", "step", "--duration-s", "0.4", "--out", str(d / "run"),
                "--rrd", str(d / "step.rrd"), "--magnify", str(MAGNIFY))
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stderr
    with (d / "run" / "timeseries.csv").open() as f:
        rows = list(csv.reader(f))
    csv_cols = {name: np.array([float(row[k]) for row in rows[1:]]) for k, name in enumerate(rows[0])}
    return d / "step.rrd", _read(d / "step.rrd"), csv_cols


@pytest.fixture(scope="module")
def sweep_run(tmp_path_factory):
    """The recording, the run's CSV rows and the run's own SweepResult (kept by a spy on the sweep the
    command calls)."""
    from engine_gimbal.sim.cli import sweep as cli_sweep

    d = tmp_path_factory.mktemp("rrd_sweep")
    results = []

    def keep(*args, **kwargs):
        results.append(real(*args, **kwargs))
        return results[-1]

    real = cli_sweep.run_sweep
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli_sweep, "run_sweep", keep)
        r = _gimbal("sweep", "--frequencies", "20,70", "--controller", "uncompensated", "--amplitude-deg", "0.1",
                    "--out", str(d / "run"), "--rrd", str(d / "sweep.rrd"), "--rrd-omega", "70")
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stderr
    (result,) = results
    return d / "sweep.rrd", _read(d / "sweep.rrd"), read_frf_table(d / "run" / "frequency_response.csv"), result


def test_step_recording_has_the_block_diagram_paths(step_run):
    _, rec, _ = step_run
    expected = {"/command/x_c", "/actuator/x_p", "/load/x_l1", "/load/gimbal_angle", "/valve/current",
                "/valve/spool", "/hydraulics/p_a", "/hydraulics/p_b", "/hydraulics/p_supply", "/actuator/rod_force",
                "/control/notch/out", "/control/pid/p_term", "/control/pid/i_term", "/control/pid/d_term",
                "/control/feedforward/out", "/control/gates/supply", "/control/gates/stroke", "/control/gates/error",
                "/run"}
    expected |= {f"/{root}/{b}" for root in ("engine", "engine_magnified") for b in SCENE_BODIES}
    expected |= {"/engine/tendons/rod_end", "/engine/tendons/ducts"}
    assert expected <= set(rec), sorted(expected - set(rec))


@pytest.mark.parametrize("entity, column", [
    ("/command/x_c", "x_c_m"), ("/actuator/x_p", "x_p_m"), ("/hydraulics/p_a", "p_a_pa"),
    ("/hydraulics/p_b", "p_b_pa"), ("/valve/current", "current_a"), ("/actuator/rod_force", "rod_force_n"),
    ("/control/notch/out", "notch_out_m"), ("/control/pid/i_term", "i_term_m"), ("/control/gates/error", "gate_error"),
])
def test_step_recording_values_equal_the_simulation(step_run, entity, column):
    """Values bit-for-bit (the CSV carries full precision, the recording float64); times to 1 ns, the
    resolution of a Rerun duration timeline (integer nanoseconds)."""
    _, rec, cols = step_run
    t, v = _scalars(rec[entity])
    np.testing.assert_allclose(t, cols["time_s"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(v, cols[column])


def test_scene_poses_reproduce_the_recorded_gimbal_angle(step_run):
    """The nozzle (the measured body) of the 3-D scene turns by the gimbal angle the loop recorded: the
    scene is posed from the same qpos, through MuJoCo's kinematics."""
    _, rec, cols = step_run
    _, q = _column(rec["/engine/nozzle"], "Transform3D:quaternion", "sim_time")  # x, y, z, w; about y only
    pitch = 2 * np.arctan2(q[:, 1], q[:, 3])
    # Rerun stores quaternions as float32: 6e-8 per component, so about 2e-7 rad on the angle
    np.testing.assert_allclose(pitch, np.radians(cols["gimbal_angle_deg"]), rtol=0, atol=2e-7)
    assert np.max(np.abs(q[:, [0, 2]])) < 1e-7  # no roll or yaw


def test_magnified_scene_scales_only_the_structural_deflection(step_run):
    """engine_magnified: the gimbal-carried head moves exactly as in the true scene; the nozzle's
    deflection relative to the head (its compliant mount), measured from the first sample, is MAGNIFY x."""
    _, rec, _ = step_run

    def pitch(entity):
        _, q = _column(rec[entity], "Transform3D:quaternion", "sim_time")
        return 2 * np.arctan2(q[:, 1], q[:, 3])

    head, head_m = pitch("/engine/engine_head"), pitch("/engine_magnified/engine_head")
    np.testing.assert_array_equal(head_m, head)  # same qpos, same kinematics, same float32
    defl = pitch("/engine/nozzle") - head
    defl_m = pitch("/engine_magnified/nozzle") - head_m
    assert np.max(np.abs(defl - defl[0])) > 5e-4  # the 1 deg step bends the mount by about 0.05 deg (8.5e-4 rad)
    # float32 quaternions (2e-7 rad each) and MAGNIFY x that on the true deflection: 3e-6 rad
    np.testing.assert_allclose(defl_m - defl_m[0], MAGNIFY * (defl - defl[0]), rtol=0, atol=3e-6)


def test_sweep_recording_bode_values_equal_the_csv(sweep_run):
    _, rec, rows, _ = sweep_run
    for r in rows:
        for quantity, values in (("amplitude_db", r.amplitude_db), ("phase_deg", r.phase_deg)):
            entity = f"/bode/0.1deg/{r.channel}/{quantity}/{r.source}"
            assert entity in rec, entity
            omega_m, v = _scalars(rec[entity], time="omega_mrad_s")
            np.testing.assert_array_equal(omega_m, np.round(1000 * r.omega_rad_s))
            np.testing.assert_array_equal(v, values)  # the CSV holds full precision (repr), the recording float64
    assert {"/bode_log/0.1deg/amplitude/x_l1/simulated", "/bode_log/0.1deg/phase/x_l1/linearized",
            "/bode_log/0.1deg/phase/x_l1/small_signal", "/bode_log/0.1deg/amplitude/grid"} <= set(rec)


def test_sweep_recording_traces_the_asked_instance(sweep_run):
    """The time series of the 70 rad/s instance: x_c is the sweep's sine command at 70 rad/s."""
    _, rec, _, _ = sweep_run
    t, x_c = _scalars(rec["/command/x_c"])
    late = t > 2 * (2 * np.pi / 70)  # after the one-period ramp
    tt, xx = t[late], x_c[late]
    basis = np.column_stack([np.sin(70 * tt), np.cos(70 * tt)])
    coef, *_ = np.linalg.lstsq(basis, xx, rcond=None)
    assert np.max(np.abs(basis @ coef - xx)) < 1e-6 * np.max(np.abs(xx))  # a pure 70 rad/s sine
    assert {"/engine/nozzle", "/hydraulics/p_a", "/run"} <= set(rec)


def test_sweep_recording_values_equal_the_simulation(sweep_run):
    """The run's own simulation result: the traced instance's signals and the Bode values in the
    recording are its arrays, exactly."""
    from engine_gimbal.sim.output.records import sweep_rows

    _, rec, _, result = sweep_run
    job = result.context.job
    assert (job.model, job.preset, job.frequencies_rad_s, job.amplitude_deg) == (None, "uncompensated", (20.0, 70.0), 0.1)
    assert result.trace.omega_rad_s == 70.0
    ts = result.trace.series
    for entity, signal in (("/hydraulics/p_a", "p_a"), ("/actuator/x_p", "x_p"), ("/load/x_l1", "x_l1"),
                           ("/valve/spool", "spool")):
        t, v = _scalars(rec[entity])
        np.testing.assert_allclose(t, ts.time, rtol=0, atol=1e-9)  # ns timeline
        np.testing.assert_array_equal(v, ts[signal][:, 0])
    for r in sweep_rows(result):
        np.testing.assert_array_equal(_scalars(rec[f"/bode/0.1deg/{r.channel}/amplitude_db/{r.source}"],
                                               "omega_mrad_s")[1],
                                      r.amplitude_db)


def _blueprint_views(path: Path) -> list[tuple[str, str, list[str]]]:
    """(view class, origin, content queries) of every view in the recording's blueprint."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    views: dict = {}
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        batch, entity = chunk.to_record_batch(), str(chunk.entity_path)
        view = entity.split("/ViewContents")[0]
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            views.setdefault(view, {})["class"] = batch.column("ViewBlueprint:class_identifier").to_pylist()[0][0]
            views[view]["origin"] = batch.column("ViewBlueprint:space_origin").to_pylist()[0][0]
        if "ViewContents:query" in batch.schema.names:
            views.setdefault(view, {})["query"] = batch.column("ViewContents:query").to_pylist()[0]
    return [(v["class"], v["origin"], v.get("query", [])) for v in views.values()]


@pytest.mark.parametrize("which", ["step", "sweep"])
def test_blueprint_views_show_logged_entities(step_run, sweep_run, which):
    """Every view of the saved layout points at something in the recording: no empty panel."""
    path, rec = (step_run if which == "step" else sweep_run)[:2]
    views = _blueprint_views(path)
    kinds = {k for k, _, _ in views}
    assert {"3D", "TimeSeries", "TextDocument"} <= kinds and (which == "step" or "2D" in kinds)
    for kind, origin, queries in views:
        root = "/" + origin.strip("/")
        assert any(e == root or e.startswith(root.rstrip("/") + "/") for e in rec), (kind, origin)
        for q in queries:
            if q.startswith("+ ") and "*" not in q:
                assert q[2:] in rec, (kind, q)
            elif q.startswith("+ "):  # a pattern such as /bode/*/amplitude_db/**
                parts = q[2:].split("/")
                assert any(len(e.split("/")) >= len(parts) - 1 and all(
                    p in ("*", "**") or p == ep for p, ep in zip(parts, e.split("/"))) for e in rec), (kind, q)
    shown = {q[2:] for _, _, queries in views for q in queries if q.startswith("+ /") and "*" not in q}
    assert {"/actuator/rod_force", "/hydraulics/p_a", "/load/gimbal_angle", "/control/notch/out"} <= shown


def test_rerun_verifies_both_files(step_run, sweep_run):
    for path in (step_run[0], sweep_run[0]):
        r = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
    assert not list(step_run[0].parent.glob(".*.partial"))  # no temporary left behind


def test_a_logging_failure_warns_and_the_recording_is_still_written(tmp_path, capfd, setup6):
    """Not strict: a part that cannot be logged (here a scene whose qpos has the wrong width) is
    reported in one warning line; the signals are still recorded and the file verifies."""
    from engine_gimbal.sim.output.recording import write_recording
    from engine_gimbal.sim.timedomain.cosim import TimeSeries

    t = np.arange(5) * 1e-3
    ts = TimeSeries(t, {"x_p": np.ones((5, 1)), "p_a": np.full((5, 1), 1e7)}, qpos=np.zeros((5, 2)))
    path = write_recording(tmp_path / "r.rrd", series=ts, model=setup6.plant.model, magnify=0, strict=False)
    err = capfd.readouterr().err
    assert path == tmp_path / "r.rrd" and path.is_file()
    warnings = [ln for ln in err.splitlines() if ln.startswith("warning: --rrd:")]
    assert len(warnings) == 1 and "3-D scene" in warnings[0]
    rec = _read(path)
    np.testing.assert_array_equal(_scalars(rec["/hydraulics/p_a"])[1], 1e7)
    with pytest.raises(ValueError):  # strict: the scene's qpos width mismatch itself
        write_recording(tmp_path / "s.rrd", series=ts, model=setup6.plant.model, magnify=0, strict=True)
    assert not (tmp_path / "s.rrd").exists() and not list(tmp_path.glob(".*.partial"))


def test_an_interrupted_recording_leaves_no_file(tmp_path):
    from engine_gimbal.sim.output.recording import write_recording

    class Interrupting:
        time = np.arange(3) * 1e-3
        qpos = None

        @property
        def signals(self):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_recording(tmp_path / "i.rrd", series=Interrupting(), strict=False)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, what", [
    (("simulate", "--scenario", "step", "--rrd", "blocker/x.rrd"), "is a file"),
    (("simulate", "--scenario", "step", "--rrd", "out.txt"), ".rrd"),
    (("simulate", "--scenario", "step", "--rrd", "x.rrd", "--magnify", "-1"), "--magnify"),
    (("simulate", "--scenario", "step", "--rrd", "x.rrd", "--magnify", "nan"), "--magnify"),
    (("simulate", "--scenario", "step", "--rrd", "x.rrd", "--magnify", "1e6"), "--magnify"),
    (("simulate", "--scenario", "step", "--magnify", "5"), "together with --rrd"),
    (("sweep", "--frequencies", "20,70", "--rrd-omega", "70"), "together with --rrd"),
    (("sweep", "--frequencies", "20,70", "--rrd", "x.rrd", "--rrd-omega", "50"), "--rrd-omega"),
    (("sweep", "--frequencies", "20,20.0004", "--rrd", "x.rrd"), "0.001 rad/s apart"),
    (("sweep", "--frequencies", "20,70", "--rrd", "run"), ".rrd"),
])
def test_recording_bad_input(tmp_path, args, what):
    (tmp_path / "blocker").write_text("a file, not a folder")
    args = tuple(str(tmp_path / a) if a in ("x.rrd", "out.txt", "blocker/x.rrd") else a for a in args)
    r = _gimbal(*args, "--out", str(tmp_path / "run"))
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and what in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocker"]  # no run folder, no recording


def test_recording_may_go_into_the_run_folder(tmp_path):
    """--rrd inside --out: the folder is made by the run, then the recording is added to it, and
    run.json names it by its absolute path."""
    out = tmp_path / "run"
    r = _gimbal("simulate", "--scenario", "step", "--duration-s", "0.05", "--out", str(out),
                "--rrd", str(out / "step.rrd"), "--magnify", "0")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["run.json", "step.rrd", "timeseries.csv", "timeseries.png"]
    info = json.loads((out / "run.json").read_text())
    assert info["recording"]["path"] == str((out / "step.rrd").resolve())
    assert (info["recording"]["magnify"], info["recording"]["state"]) == (0.0, "written")
    assert "/engine_magnified/nozzle" not in _read(out / "step.rrd")  # --magnify 0: no magnified view
