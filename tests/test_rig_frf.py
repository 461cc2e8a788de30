"""`gimbal frf --timeseries`: a stepped-sine record through the sweep's estimator.  The record is
assembled from `gimbal simulate --scenario sine` runs, so it must reproduce the sweep of the same
frequencies.  Data produced here is synthetic (made by the simulator)."""

import csv

import numpy as np
import pytest
from cli_runner import assert_bad_input
from cli_runner import run_gimbal as gimbal

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.rig import read_record, record_responses
from engine_gimbal.sim.frequency.sweep import SweepJob, resolve, run_sweep
from engine_gimbal.sim.frequency.tables import read_frf

FREQUENCIES = (10.0, 40.0, 70.0)  # rad/s: tracking, the bandwidth, the first composite mode
PRESET = "paper"


def _write_record(path, segments):
    """segments: (omega, t, command, {name: response}) -> the record CSV."""
    names = list(segments[0][3])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "omega_rad_s", "command", *names])
        for omega, t, cmd, resp in segments:
            for k in range(len(t)):
                w.writerow([repr(float(t[k])), repr(omega), repr(float(cmd[k]))] + [repr(float(resp[n][k])) for n in names])


def test_a_synthetic_record_gives_its_known_ratio(tmp_path):
    """Sines with a known ratio, an offset and a drift (what the fit's constant and trend absorb) after
    a start-up transient that has died out before the last 4 periods: recovered within 1e-9 dB and
    1e-7 deg, whatever the segment's start time (a fit over the whole segment would see the transient)."""
    segs = []
    for omega, gain, lag in ((5.0, 0.8, -0.3), (50.0, 0.1, -2.0)):
        t = 3.0 + np.arange(0, 8.0, 1e-3)
        cmd = 2e-3 * np.sin(omega * t) + 1e-4
        transient = 1e-3 * np.exp(-(t - 3.0) / 0.1) * np.sin(1.7 * omega * t)  # e^-30 by the window
        resp = gain * 2e-3 * np.sin(omega * t + lag) + 5e-5 + 1e-6 * t + transient
        segs.append((omega, t, cmd, {"x_l1": resp}))
    _write_record(tmp_path / "r.csv", segs)
    (r,) = record_responses(read_record(tmp_path / "r.csv"))
    assert r.channel == "x_l1" and r.source == "measured"
    assert np.allclose(r.amplitude_db, 20 * np.log10([0.8, 0.1]), atol=1e-9)
    assert np.allclose(r.phase_deg, np.degrees([-0.3, -2.0]), atol=1e-7)


@pytest.mark.parametrize("text, what", [
    ("time_s,omega_rad_s,x_l1\n0,1,0\n", "expected columns time_s,omega_rad_s,command"),
    ("time_s,omega_rad_s,command,x\n0,1,0,0\n0,1,0,0\n", "time_s increasing"),
    ("time_s,omega_rad_s,command,x\n0,1,0,0\n0,2,0,0\n1,1,0,0\n", "one contiguous segment"),
    ("time_s,omega_rad_s,command,x\n0,1,a,0\n", "expected numbers"),
])
def test_malformed_records_are_refused(tmp_path, text, what):
    (tmp_path / "r.csv").write_text(text)
    with pytest.raises(InputError, match=what):
        read_record(tmp_path / "r.csv")


def test_a_segment_shorter_than_the_fit_is_refused(tmp_path):
    t = np.arange(0, 0.5, 1e-3)
    _write_record(tmp_path / "r.csv", [(1.0, t, np.sin(t), {"x": np.sin(t)})])
    assert_bad_input(gimbal("frf", "--timeseries", tmp_path / "r.csv"), "lasts 0.5 s, expected at least 4 periods")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]


@pytest.mark.slow  # three scenario runs and a three-frequency sweep of `paper`
def test_frf_of_simulated_sine_runs_reproduces_the_sweep(tmp_path):
    """Each run lasts the sweep instance's settle time plus 8 periods; the record's last 4 whole periods
    against the sweep's fitted window: within 0.01 dB / 0.1 deg on X_p/X_c and X_L1/X_c."""
    ctx = resolve(SweepJob(None, None, PRESET, FREQUENCIES, direct=False))
    sweep = run_sweep(ctx)
    segs = []
    for omega in FREQUENCIES:
        settle, _ = ctx.window(omega)
        duration = round(settle + 8 * 2 * np.pi / omega, 3)
        out = tmp_path / f"sine{omega:g}"
        r = gimbal("simulate", "--scenario", "sine", "--controller", PRESET, "--frequency-rad-s", omega,
                   "--duration-s", duration, "--out", out)
        assert r.returncode == 0, r.stderr
        with open(out / "timeseries.csv") as f:
            rows = list(csv.DictReader(f))
        col = {k: np.array([float(row[k]) for row in rows]) for k in ("time_s", "x_c_m", "x_p_m", "x_l1_m")}
        segs.append((omega, col["time_s"], col["x_c_m"], {"x_p": col["x_p_m"], "x_l1": col["x_l1_m"]}))
    _write_record(tmp_path / "record.csv", segs)
    r = gimbal("frf", "--timeseries", tmp_path / "record.csv", "--source", "simulated", "--out", tmp_path / "frf.csv")
    assert r.returncode == 0, r.stderr
    for ch in ("x_p", "x_l1"):
        got = read_frf(tmp_path / "frf.csv", ch, "simulated")
        ratio = got.complex() / sweep.responses[ch]
        assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.01, (ch, 20 * np.log10(np.abs(ratio)))
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 0.1, (ch, np.degrees(np.angle(ratio)))
