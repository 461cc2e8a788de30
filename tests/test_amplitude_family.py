"""Amplitude families (`gimbal sweep --amplitudes`) and schedules (`--amplitude-schedule`): the CSV's
amplitude_deg column, one curve per amplitude, the linearized source following the amplitude while the
small-signal one does not; the schedule file's format and its bad input (exit 2, nothing written)."""

import csv
import json

import numpy as np
import pytest
from cli_runner import assert_bad_input
from cli_runner import run_gimbal as gimbal

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.tables import AmplitudeSchedule, read_amplitude_schedule


def _rows(folder):
    with open(folder / "frequency_response.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_schedule_reads_log_linear_and_holds_beyond_its_rows(tmp_path):
    p = tmp_path / "s.csv"
    p.write_text("# rig practice: smaller sines at higher frequency\nomega_rad_s,amplitude_deg\n10,1\n\n100,0.1\n")
    s = read_amplitude_schedule(p)
    got = s.at([5.0, 10.0, np.sqrt(10.0 * 100.0), 100.0, 200.0])
    assert got == pytest.approx([1.0, 1.0, np.sqrt(0.1), 0.1, 0.1], rel=1e-12)  # geometric mean midway in log-log
    with pytest.raises(InputError, match="amplitude_deg must be > 0"):
        AmplitudeSchedule((10.0, 20.0), (1.0, 0.0))


@pytest.mark.parametrize("text, what", [
    ("omega,amp\n10,1\n", "omega_rad_s,amplitude_deg"),
    ("omega_rad_s,amplitude_deg\n", "no data rows"),
    ("omega_rad_s,amplitude_deg\n10,1\n5,0.5\n", "increase strictly"),
    ("omega_rad_s,amplitude_deg\n10,1\n20,-0.5\n", "amplitude > 0"),
    ("omega_rad_s,amplitude_deg\n10,abc\n", "abc"),
])
def test_bad_schedule_is_bad_input(tmp_path, text, what):
    p = tmp_path / "s.csv"
    p.write_text(text)
    out = tmp_path / "run"
    assert_bad_input(gimbal("sweep", "--frequencies", "10,20", "--amplitude-schedule", p, "--out", out), what)
    assert not out.exists()


@pytest.mark.parametrize("value, what", [("0.1,abc", "comma-separated"), ("0.1,0.1", "distinct"), (",", "at least one")])
def test_bad_amplitude_list_is_bad_input(tmp_path, value, what):
    out = tmp_path / "run"
    assert_bad_input(gimbal("sweep", "--frequencies", "10,20", "--amplitudes", value, "--out", out), what)
    assert not out.exists()


@pytest.mark.slow  # a four-instance sweep (seconds of co-simulation)
def test_family_has_one_curve_per_amplitude(tmp_path):
    out = tmp_path / "run"
    r = gimbal("sweep", "--frequencies", "60,140", "--amplitudes", "0.1,2", "--out", out)
    assert r.returncode == 0, r.stderr
    rows = _rows(out)
    curves = {}
    for row in rows:
        curves.setdefault((row["channel"], row["source"], float(row["amplitude_deg"])), []).append(row)
    for source in ("simulated", "linearized", "small_signal"):
        for a in (0.1, 2.0):
            assert len(curves[("x_p", source, a)]) == 2
    db = {k: np.array([float(x["amplitude_db"]) for x in v]) for k, v in curves.items()}
    # the small signal knows no amplitude; the harmonic balance follows the simulation's change with it
    assert np.array_equal(db[("x_p", "small_signal", 0.1)], db[("x_p", "small_signal", 2.0)])
    change_sim = db[("x_p", "simulated", 2.0)] - db[("x_p", "simulated", 0.1)]
    change_lin = db[("x_p", "linearized", 2.0)] - db[("x_p", "linearized", 0.1)]
    assert np.max(np.abs(change_sim)) > 1.0  # 2 deg is far from 0.1 deg here (the test can tell)
    assert change_lin == pytest.approx(change_sim, abs=0.5)
    record = json.loads((out / "run.json").read_text())
    assert len(record["sweep"]["balance"]) == 4 and all(b["converged"] == 1 for b in record["sweep"]["balance"])


@pytest.mark.slow  # a two-instance sweep
def test_schedule_sets_each_frequency_amplitude(tmp_path):
    p = tmp_path / "s.csv"
    p.write_text("omega_rad_s,amplitude_deg\n10,1\n100,0.1\n")
    out = tmp_path / "run"
    r = gimbal("sweep", "--frequencies", "60,140", "--amplitude-schedule", p, "--out", out)
    assert r.returncode == 0, r.stderr
    got = {float(row["omega_rad_s"]): float(row["amplitude_deg"]) for row in _rows(out)}
    assert got == pytest.approx({60.0: float(read_amplitude_schedule(p).at(60.0)[0]), 140.0: 0.1}, rel=1e-9)
