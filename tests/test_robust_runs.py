"""Robustness studies end to end, the slow way: a real `gimbal robust` process killed halfway (SIGINT and
SIGKILL) and rerun, a study on a two-worker Dask LocalCluster against the local run, and structural
samples reaching the simulated plant.  Data here is synthetic (made by the simulator)."""

import json
import math
import signal
import subprocess
import sys
import time

import mujoco
import numpy as np
import pytest
from cli_runner import REPO
from cli_runner import run_gimbal as gimbal

pytestmark = pytest.mark.slow  # real processes, a cluster and simulated sweeps: tens of seconds each

TOLERANCES = REPO / "configs" / "tolerances" / "paper_actuator.toml"
SPEC = REPO / "configs" / "specs" / "paper_actuator_illustrative.toml"
MOUNT = "model.joint.nozzle_mount.stiffness"


def _rows(path):
    return path.read_text().count("\n") - 1  # data rows of a table (the header's line left out)


def _study(out, *extra):
    return ["robust", "--tolerances", str(TOLERANCES), "--spec", str(SPEC), "--samples", "256", "--replicates", "8",
            "--workers", "2", "--out", str(out), *extra]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust") / "full"
    r = gimbal(*_study(out))
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_a_killed_study_resumes_to_the_same_table(tmp_path, uninterrupted, sig):
    """The study is killed once its table holds some rows but not all (readiness: the rows, not a sleep);
    SIGINT exits 130 with nothing lost, SIGKILL leaves at worst a line cut short (and no orphan worker: the
    pipes close only when every worker process has exited too); the same command then finishes it, and the
    table is byte for byte the uninterrupted run's (the summary too)."""
    out = tmp_path / "study"
    proc = subprocess.Popen([sys.executable, "-m", "engine_gimbal.sim.cli", *_study(out)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    table = out / "samples.csv"
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and not (table.exists() and _rows(table) >= 40):
            time.sleep(0.05)
        assert table.exists() and _rows(table) >= 40, proc.communicate(timeout=60)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    done = _rows(table)
    assert 0 < done < 257, "killed halfway"
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err, err
    else:
        assert proc.returncode == -signal.SIGKILL
    assert json.loads((out / "study.json").read_text())["state"] == "running"
    r = gimbal(*_study(out))
    assert r.returncode == 0, r.stderr
    assert table.read_bytes() == (uninterrupted / "samples.csv").read_bytes()
    assert (out / "summary.json").read_text() == (uninterrupted / "summary.json").read_text()
    assert json.loads((out / "study.json").read_text())["resumed"] is True


def test_a_dask_cluster_gives_the_local_table(tmp_path):
    """A small simulated study on a LocalCluster of 2 worker processes through --scheduler: the same
    per-sample table as the local run (the kernel's results do not depend on where an instance runs)."""
    from distributed import LocalCluster

    args = ["robust", "--tolerances", str(TOLERANCES), "--samples", "4", "--replicates", "2", "--method", "simulate",
            "--frequencies", "10,60,160", "--controller", "uncompensated"]
    local = gimbal(*args, "--workers", "2", "--out", tmp_path / "local")
    assert local.returncode == 0, local.stderr
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = gimbal(*args, "--scheduler", cluster.scheduler_address, "--out", tmp_path / "dask")
    assert remote.returncode == 0, remote.stderr
    state = json.loads((tmp_path / "dask" / "study.json").read_text())
    assert state["backend"] == "Dask" and state["workers"] == 2
    assert (tmp_path / "dask" / "samples.csv").read_bytes() == (tmp_path / "local" / "samples.csv").read_bytes()


def _hand_composite(setup, delta_k: float) -> float:
    """The first composite frequency by hand: the undamped modes of the nominal plant at rest -- MuJoCo's
    mass matrix M and stiffness K = -M dqacc/dq, the oil column K_h = beta A_p^2 (1/V_A + 1/V_B) on the
    rod -- with delta_k added to the mount's own diagonal entry (a joint spring acts on its dof alone):
    the smallest sqrt(eig(M^-1 K))."""
    from engine_gimbal.hydraulics import null_point_coefficients
    from engine_gimbal.sim.linear.linearize import mechanics_qacc_route
    from engine_gimbal.sim.plant.setup import equilibrium

    m, e = setup.plant.model, setup.plant.engines[0]
    rest = equilibrium(setup.plant)
    ctrl = np.zeros(m.nu)
    ctrl[e.actuator] = rest.rod_force
    a, _ = mechanics_qacc_route(m, ctrl, qpos=rest.qpos, applied=rest.applied)
    d = mujoco.MjData(m)
    d.qpos[:] = rest.qpos
    mujoco.mj_forward(m, d)
    mass = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, mass)
    stiffness = -mass @ a[m.nv:, :m.nv]
    stiffness[e.rod_dof, e.rod_dof] += null_point_coefficients(setup.hydraulics).oil_column_stiffness
    dof = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "nozzle_mount")]
    stiffness[dof, dof] += delta_k
    return float(np.sqrt(np.min(np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real)))


def test_structural_samples_reach_the_simulated_plant(tmp_path):
    """A study varying only the nozzle mount's stiffness (-15 %, -5 %, +5 %, +15 % and the nominal: 5
    samples), simulated on a 1 rad/s grid around the first composite mode (uncompensated, 0.1 deg: the
    sweep is linear there).  For each sample the simulated sweep's first composite resonance (read off its
    X_L1 per current by the local fit) lies within 1 % of the sample's own linearization; and for the
    extreme samples a hand calculation (undamped modes, _hand_composite) moves the mode by the same
    ratio within 1 % (it leaves out the damping and the valve's flow-pressure coefficient, which put its
    nominal 1 % below the linearization's, but scale alike)."""
    from engine_gimbal.sim.plant.setup import load_setup

    setup = load_setup(None, None, "uncompensated")
    k0 = setup.parameters.values[MOUNT]
    values = [round(k0 * f, 1) for f in (0.85, 0.95, 1.05, 1.15)]
    tol = tmp_path / "mount.toml"
    tol.write_text(f'[tolerances]\nname = "mount"\n[[parameter]]\nname = "{MOUNT}"\ndistribution = "corners"\n'
                   f'values = {values}\nmin = 4.0e6\nmax = 8.0e6\nreason = "assembly preload"\n')
    grid = ",".join(str(w) for w in range(56, 81))
    r = gimbal("robust", "--tolerances", tol, "--design", "corners", "--method", "simulate", "--controller",
               "uncompensated", "--amplitude-deg", "0.1", "--frequencies", grid, "--workers", "2",
               "--out", tmp_path / "s")
    assert r.returncode == 0, r.stderr
    import csv

    rows = list(csv.DictReader((tmp_path / "s" / "samples.csv").open()))
    assert len(rows) == 5 and all(not row["error"] for row in rows), [row["error"] for row in rows]
    by_value = {float(row[MOUNT]): row for row in rows}
    assert sorted(by_value) == sorted([k0] + values)
    linear = {k: float(row["composite_1_rad_s"]) for k, row in by_value.items()}
    for k, row in by_value.items():
        assert float(row["composite_1_fit_rad_s"]) == pytest.approx(linear[k], rel=0.01), k
    assert linear[values[0]] < 0.95 * linear[k0] and linear[values[-1]] > 1.04 * linear[k0]  # it did move
    hand0 = _hand_composite(setup, 0.0)
    for k in (values[0], values[-1]):
        assert _hand_composite(setup, k - k0) / hand0 == pytest.approx(linear[k] / linear[k0], rel=0.01)
        assert math.isfinite(float(by_value[k]["composite_1_fit_rad_s"]))
