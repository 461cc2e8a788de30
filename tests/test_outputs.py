"""Outputs that never mislead (issue 16, the newcomer tour's findings 3, 7, 8, 11-19, 21, 24-30): features
off the grid are named so, limits reached are measured and reported, the nozzle is measured as well as
the rod, input edges are bad input before any work, and the rest of the tour.

Runs are made by the simulator here (synthetic data, not measured); analytic responses are exact.
The independent figures the tests compare with are recomputed from the CSV in plain numpy.
"""

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from engine_gimbal.sim.cli import build_parser, main
from engine_gimbal.sim.cli.options import eta_text, progress_bar, shipped_presets
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.features import FLAT_DB, bandwidth, response_features
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.tables import read_frf_table, sweep_csv_text
from engine_gimbal.sim.output import report as rp
from engine_gimbal.sim.output.run import RunRecord
from engine_gimbal.sim.timedomain.cosim import step_times
from engine_gimbal.sim.timedomain.measures import Envelope, limit_times, settling_time, tracking
from engine_gimbal.sim.timedomain.scenarios import Scenario, command_clipped, limited_angle_deg

ENV = Envelope(rated_current_a=0.04, half_stroke_m=0.13, cavitation_floor_pa=1e4, stroke_limit_m=0.1176, arm_m=0.845)


A_RAD_S = 31.0  # the corner of the analytic closed loop below


def closed_loop(omega):
    """A unity-DC closed loop, a double real pole at A_RAD_S: |H| = 1 / (1 + (w/a)^2)."""
    return 1.0 / (1j * np.asarray(omega) / A_RAD_S + 1.0) ** 2


def drop_point(drop_db):
    """Where closed_loop is drop_db below 0 dB, exactly: 1 + (w/a)^2 = 10^(drop/20)."""
    return A_RAD_S * math.sqrt(10 ** (drop_db / 20) - 1.0)


def _error_line(capsys) -> str:
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    return lines[0]


# ---- finding 8: features off the grid are named, never a number --------------------------------

def test_bandwidth_below_the_grid_is_below_not_a_number():
    w = np.arange(40.0, 251.0)  # the --dense grid: starts above the bandwidth
    fr = FrequencyResponse.from_complex(w, closed_loop(w), "x_p", "simulated")
    old_rule = response_features(fr)  # DC gain unknown: the lowest point is the reference (66-ish rad/s)
    assert old_rule.bandwidth_rad_s is not None and old_rule.bandwidth_rad_s > 40.0
    f = response_features(fr, dc_gain_db=0.0)
    assert f.low_frequency_gain_db < -3.0 and f.low_frequency_flat is False
    assert f.bandwidth_rad_s is None and f.bandwidth_below_grid and f.bandwidth_reference_db == 0.0
    assert rp._off_grid(f.bandwidth_rad_s, f.bandwidth_below_grid, f) == "below 40 rad/s"


def test_bandwidth_from_0_db_when_the_lowest_point_is_not_flat():
    w = np.geomspace(15.0, 200.0, 400)  # 15 rad/s is about 0.9 dB down: on the grid, but not flat
    b = bandwidth(w, 20 * np.log10(np.abs(closed_loop(w))), 0.0)
    assert b.flat is False and b.reference_db == 0.0 and not b.below_grid
    # the true -3 dB point; linear in ln w over 0.65 % steps of a smooth curve: within 1e-4
    assert b.omega_rad_s == pytest.approx(drop_point(3.0), rel=1e-4)


def test_bandwidth_from_the_lowest_point_when_flat():
    w = np.geomspace(1.0, 200.0, 400)
    a = 20 * np.log10(np.abs(closed_loop(w))) - 0.3  # a flat 0.3 dB below unity at the lowest point
    b = bandwidth(w, a, 0.0)
    assert abs(a[0]) <= FLAT_DB and b.flat and b.reference_db == pytest.approx(a[0])
    # 3 dB below the 1 rad/s gain (itself 0.009 dB below the flat -0.3 dB)
    assert b.omega_rad_s == pytest.approx(drop_point(3.0 - 0.3 - a[0]), rel=1e-4)


def test_features_above_the_grid_name_its_top():
    w = np.array([1.0, 2.0, 5.0])
    f = response_features(FrequencyResponse.from_complex(w, closed_loop(w), "x_p", "simulated"), 0.0)
    assert f.bandwidth_rad_s is None and not f.bandwidth_below_grid
    assert rp._off_grid(f.bandwidth_rad_s, False, f) == "above 5 rad/s"
    assert rp._off_grid(f.phase_crossing_rad_s, f.phase_crossing_below_grid, f) == "above 5 rad/s"


@pytest.mark.slow
def test_dense_report_says_the_bandwidth_is_below_the_grid(dense_sweep):
    """The tour's case: `gimbal report` on the uncompensated --dense sweep (grid from 40 rad/s)."""
    from engine_gimbal.sim.output.records import sweep_record

    record = sweep_record(dense_sweep(6))
    md = rp.render_markdown(rp.build_report(record, "."), links=False)
    row = next(ln for ln in md.splitlines() if ln.startswith("| X_p/X_c (x_p) | simulated |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[4] == "below 40 rad/s", row  # the -3 dB bandwidth, not "66.15"
    assert "not flat" in cells[5]


# ---- finding 19: a coarse grid near a resonance is said so --------------------------------------

def test_coarse_grid_near_an_extremum_is_noted():
    w_coarse = np.array([10.0, 40.0, 60.0, 70.0, 80.0, 100.0])
    w_dense = np.arange(40.0, 101.0)
    for w, noted in ((w_coarse, True), (w_dense, False)):
        h = 1.0 / (1.0 - (w / 68.0) ** 2 + 0.1j * w / 68.0)
        f = response_features(FrequencyResponse.from_complex(w, h, "structural", "simulated"))
        report = rp.Report("sweep", Path("."), "m.xml", "paper", 0.5, "0.5 deg", (), None, True, (), (), features=(f,))
        assert ("**Coarse grid**" in "\n".join(rp._sweep_results(report))) is noted


# ---- findings 12, 14, 16: limits, the nozzle, sine tracking, clipped commands ----------------------

def test_limit_times_count_the_samples_at_each_limit():
    n = 10
    sig = {"current": np.r_[np.full(3, 0.05), np.zeros(n - 3)], "spool": np.r_[1.0, -0.9995, np.full(n - 2, 0.998)],
           "x_p": np.r_[np.full(1, 0.13), np.zeros(n - 1)], "p_a": np.r_[np.full(4, 1e4), np.full(n - 4, 1e7)],
           "p_b": np.full(n, 1e7)}
    got = limit_times(sig, ENV, 1e-3)
    assert got == pytest.approx({"valve_current_beyond_rated_s": 3e-3, "spool_on_stop_s": 2e-3,
                                 "rod_on_end_stop_s": 1e-3, "cavitation_floor_s": 4e-3})


def test_settling_and_tracking_on_analytic_signals():
    t = np.arange(2000) * 1e-3
    y = 1.0 - np.exp(-t / 0.05)  # 2 % after 0.05 ln 50 = 0.1956 s
    assert settling_time(t, y, 1.0, 0.02) == pytest.approx(0.05 * math.log(50), abs=1e-3)
    assert settling_time(t, y, 2.0, 0.02) is None
    x = np.sin(10 * t)
    gain, phase = tracking(t[:1257], x[:1257], 0.5 * np.sin(10 * t[:1257] - 0.3), 10.0)  # 2 periods
    assert gain == pytest.approx(20 * math.log10(0.5), abs=1e-9) and phase == pytest.approx(-math.degrees(0.3), abs=1e-6)


def test_clipping_is_the_limiters_stroke():
    ceiling = math.degrees(math.asin(0.1176 / 0.845))
    assert limited_angle_deg(20.0, ENV) == pytest.approx(ceiling) and limited_angle_deg(-20.0, ENV) == -ceiling
    assert limited_angle_deg(1.0, ENV) == 1.0
    assert command_clipped(Scenario("step", 1.0, 20.0), ENV) and not command_clipped(Scenario("step", 1.0, 7.9), ENV)


def _csv(folder):
    data = np.genfromtxt(folder / "timeseries.csv", delimiter=",", names=True)
    return data, json.loads((folder / "run.json").read_text())


def _independent_settling(t, y, target):
    outside = np.flatnonzero(np.abs(y - target) > 0.02 * abs(target))
    return 0.0 if not outside.size else t[outside[-1] + 1]


@pytest.mark.slow
def test_step_is_measured_on_the_nozzle_and_the_rod(tmp_path, capsys):
    out = tmp_path / "step"
    assert main(["simulate", "--scenario", "step", "--duration-s", "1.0", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    data, info = _csv(out)
    s = info["scenario"]["summary"]
    target = 0.845 * math.radians(1.0)  # R times the commanded angle
    t, x_l1, x_p, x_c = data["time_s"], data["x_l1_m"], data["x_p_m"], data["x_c_m"]
    assert s["nozzle_overshoot_pct"] == pytest.approx(100 * (x_l1.max() - target) / target, rel=1e-9)
    assert s["rod_overshoot_pct"] == pytest.approx(100 * (x_p.max() - x_c[-1]) / x_c[-1], rel=1e-9)
    assert s["nozzle_overshoot_pct"] == pytest.approx(7.8, abs=0.1)  # the tour: nozzle 7.8 %, rod 4.3 %
    assert s["rod_overshoot_pct"] == pytest.approx(4.35, abs=0.1)
    assert s["nozzle_settling_time_2pct_s"] == _independent_settling(t, x_l1, target)
    assert s["rod_settling_time_2pct_s"] == _independent_settling(t, x_p, x_c[-1])
    assert s["valve_current_beyond_rated_s"] == 0.0 and s["commanded_angle_deg"] == s["limited_angle_deg"] == 1.0
    assert info["scenario"]["envelope"]["rated_current_a"] == 0.04
    # finding 29: the headline figures are printed
    assert (f"nozzle X_L1: 2 % settling {s['nozzle_settling_time_2pct_s']:.3f} s, overshoot "
            f"{s['nozzle_overshoot_pct']:.1f} %") in printed  # the value itself is checked above (7.73 with MuJoCo 4.2)
    assert "rod X_p    : 2 % settling" in printed and "rated 40 mA" in printed and "limits: " in printed
    # the report shows the same, from the CSV again
    md = rp.render_markdown(rp.build_report(RunRecord.from_folder(out), out))
    assert "| nozzle (X_L1) overshoot |" in md and "**FAIL**" not in md


@pytest.mark.slow
def test_stroke_end_saturation_is_measured(tmp_path, capsys):
    """Finding 12: 108 mA asked of a 40 mA coil, the spool on its stop: in run.json, the report, the headline."""
    out = tmp_path / "end"
    assert main(["simulate", "--scenario", "stroke-end", "--duration-s", "1.0", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.err  # the stroke-end scenario clips on purpose
    data, info = _csv(out)
    s = info["scenario"]["summary"]
    h = 1e-3
    assert s["valve_current_beyond_rated_s"] == pytest.approx(np.sum(np.abs(data["current_a"]) > 0.04) * h, abs=1e-12)
    assert s["spool_on_stop_s"] == pytest.approx(np.sum(np.abs(data["spool"]) >= 0.999) * h, abs=1e-12)
    assert s["spool_on_stop_s"] == pytest.approx(0.122, abs=0.005)  # the tour: 122 ms on its stop
    assert s["max_abs_current_a"] == pytest.approx(0.108, abs=0.001)  # 108 mA asked of a 40 mA coil
    assert s["commanded_angle_deg"] == 10.0 and s["limited_angle_deg"] == pytest.approx(8.0, abs=1e-3)
    assert f"spool on its stops {1e3 * s['spool_on_stop_s']:.0f} ms" in captured.out
    md = rp.render_markdown(rp.build_report(RunRecord.from_folder(out), out))
    assert "| spool on its stops (\\|opening\\| >= 0.999) for |" in md


@pytest.mark.slow
def test_a_clipped_command_is_a_warning(tmp_path, capsys):
    out = tmp_path / "big"
    assert main(["simulate", "--scenario", "step", "--amplitude-deg", "20", "--duration-s", "0.2", "--out",
                 str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: the command limiter clipped the 20 deg command to 8 deg" in err
    s = json.loads((out / "run.json").read_text())
    assert any("clipped the 20 deg command" in w for w in s["status"]["warnings"])
    assert s["scenario"]["summary"]["limited_angle_deg"] == pytest.approx(8.0, abs=1e-3)


@pytest.mark.slow
def test_one_frequency_sweep_and_sine_tracking_agree(tmp_path, capsys):
    """Finding 15: a one-frequency sweep runs and reads back; finding 14: the sine scenario's tracking at
    that frequency is the sweep's closed loop there (other excitation, same loop)."""
    sweep = tmp_path / "sweep"
    assert main(["sweep", "--frequencies", "10", "--out", str(sweep)]) == 0
    record = RunRecord.from_folder(sweep)
    assert {r.omega_rad_s.size for r in record.responses} == {1}
    assert main(["report", str(sweep)]) == 0
    sine = tmp_path / "sine"
    assert main(["simulate", "--scenario", "sine", "--duration-s", "4", "--out", str(sine)]) == 0
    s = json.loads((sine / "run.json").read_text())["scenario"]["summary"]
    assert "final_gimbal_angle_deg" not in s  # meaningless for a sine
    period = 2 * math.pi / 10
    assert s["tracking_window_end_s"] == pytest.approx(4.0)  # the whole periods of the second half, to the end
    assert s["tracking_window_start_s"] == pytest.approx(4.0 - 3 * period, abs=1e-3)
    for ch in ("x_l1", "x_p"):
        sim = next(r for r in record.responses if (r.channel, r.source) == (ch, "simulated"))
        assert s[f"{ch}_tracking_gain_db"] == pytest.approx(sim.amplitude_db[0], abs=0.05)
        assert s[f"{ch}_tracking_phase_deg"] == pytest.approx(sim.phase_deg[0], abs=0.5)


def test_one_frequency_tables_write_and_read_back_as_a_sweep(tmp_path):
    w = np.array([67.0])
    rows = [FrequencyResponse(w, np.array([-1.0]), np.array([-40.0]), "x_p", src) for src in ("simulated", "linearized")]
    path = tmp_path / "f.csv"
    path.write_text(sweep_csv_text(rows))
    assert [r.omega_rad_s.tolist() for r in read_frf_table(path, min_frequencies=1)] == [[67.0], [67.0]]
    with pytest.raises(InputError, match="at least 2 expected"):  # a curve (compare, identify) needs two
        read_frf_table(path)


# ---- findings 16, 17: input edges ---------------------------------------------------------------

@pytest.mark.parametrize("argv, fragments", [
    (["simulate", "--scenario", "step", "--frequency-rad-s", "50"], ("--frequency-rad-s", "sine", "--scenario step")),
    (["simulate", "--scenario", "step", "--rrd", "{tmp}/nonexist/x.rrd"], ("--rrd", "does not exist")),
    (["sweep", "--frequencies", "60", "--rrd", "{tmp}/nonexist/x.rrd"], ("--rrd", "does not exist")),
])
def test_bad_input_before_any_work(tmp_path, capsys, argv, fragments):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv] + ["--out", str(tmp_path / "run")]
    assert main(argv) == 2
    line = _error_line(capsys)
    for f in fragments:
        assert f in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no run folder, no recording, no folder made


# ---- finding 21: compare both sides of one file, scalar tolerances ---------------------------------

def _sweep_file(tmp_path):
    w = np.array([10.0, 20.0, 40.0])
    rows = [FrequencyResponse(w, np.array([0.0, -1.0, -4.0]), np.array([-10.0, -20.0, -45.0]), "x_p", "simulated"),
            FrequencyResponse(w, np.array([0.2, -0.5, -3.0]), np.array([-11.0, -21.0, -40.0]), "x_p", "linearized")]
    path = tmp_path / "frequency_response.csv"
    path.write_text(sweep_csv_text(rows))
    return path


@pytest.mark.parametrize("tol, code, passed", [(["--tol-db", "1.5"], 0, "3 of 3"), (["--tol-db", "0.4"], 1, "1 of 3"),
                                               (["--tol-db", "1.5", "--tol-deg", "2"], 1, "2 of 3")])
def test_compare_one_file_simulated_against_linearized(tmp_path, capsys, tol, code, passed):
    f = _sweep_file(tmp_path)
    argv = ["compare", "--measured", str(f), "--simulated", str(f), "--channel", "x_p", "--source-measured",
            "simulated", "--source-simulated", "linearized", *tol]
    assert main(argv) == code
    out = capsys.readouterr().out
    assert f"{passed} frequencies pass" in out and "source linearized" in out and "(measured, source simulated)" in out
    assert "--tol-db" in out  # the tolerances' origin is named


@pytest.mark.parametrize("extra, fragment", [
    (["--source-simulated", "linearized", "--tol-deg", "2"], "--tol-deg: expected together with --tol-db"),
    (["--source-simulated", "linearized", "--tol-db", "0"], "--tol-db: expected a tolerance > 0"),
    (["--source-simulated", "linearized", "--tol-db", "1", "--tolerances", "t.csv"],
     "either --tolerances FILE or --tol-db"),
    (["--source-simulated", "simulated", "--tol-db", "1"], "two different responses"),
])
def test_compare_bad_tolerances(tmp_path, capsys, extra, fragment):
    f = _sweep_file(tmp_path)
    argv = ["compare", "--measured", str(f), "--simulated", str(f), "--channel", "x_p", "--source-measured",
            "simulated", *extra]
    assert main(argv) == 2
    assert fragment in _error_line(capsys)


# ---- finding 24: calibrate shows progress and the fitted values ------------------------------------

class _Stream(io.StringIO):
    def __init__(self, tty):
        super().__init__()
        self.tty = tty

    def isatty(self):
        return self.tty


def test_calibrate_progress_lines():
    from engine_gimbal.sim.cli.calibrate import fit_progress

    plain, tty = _Stream(False), _Stream(True)
    for stream in (plain, tty):
        show = fit_progress("6th order", stream, every=2, clock=lambda: 0.0)
        for n, cost in enumerate((5.0, 3.0, 4.0, 1.0), start=1):
            show(n, cost)
    assert plain.getvalue().splitlines() == ["  6th order: 2 evaluations, lowest cost 3, 0 s",
                                             "  6th order: 4 evaluations, lowest cost 1, 0 s"]
    assert tty.getvalue().count("\r") == 4 and "\n" not in tty.getvalue()


def test_fitted_values_cover_every_free_value_with_units():
    from engine_gimbal.sim.calibration.calibrate import START, fitted_values, free_values

    for order in (4, 6):
        values = fitted_values(START[order])
        assert len(values) == len(free_values(order)) + 1  # and the derived head inertia
        assert all(v.unit for v in values)
        by = {v.name: v for v in values}
        assert by["nozzle.stiffness"].unit == "N m/rad" and by["dead_volume"].unit == "m^3"
        assert by["viscous_friction"].value == START[order].viscous_friction


@pytest.mark.slow
def test_calibrate_prints_the_fitted_values(capsys):
    assert main(["calibrate", "--order", "4"]) == 0
    captured = capsys.readouterr()
    assert "4th-order model: the fitted values (SI)" in captured.out
    assert "rod_end_stiffness" in captured.out and "N/m" in captured.out and "viscous_friction" in captured.out
    assert "4th order: 100 evaluations, lowest cost" in captured.err  # stderr is not a terminal here


# ---- findings 26, 27, 30: version, help texts, ETA ------------------------------------------------

def test_version(capsys):
    import engine_gimbal

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.strip() == f"gimbal {engine_gimbal.__version__}"


def _help(command):
    import argparse

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return " ".join(sub.choices[command].format_help().split())


def test_help_lists_the_presets_and_what_rrd_records():
    presets = shipped_presets()
    assert {"paper", "uncompensated", "three-notch"} <= set(presets)
    sweep, simulate = _help("sweep"), _help("simulate")
    for text in (sweep, simulate):
        assert all(p in text for p in presets)
        assert "Its folder must exist" in text
    assert "the Bode data" in sweep and "one frequency's instance" in sweep
    assert "Bode" not in simulate and "every signal over the scenario" in simulate
    assert "sine scenarios (sine, pressure-loss) only" in simulate


def test_progress_bar_has_an_eta(monkeypatch):
    import sys

    stream = _Stream(True)
    monkeypatch.setattr(sys, "stderr", stream)
    now = [0.0]
    show = progress_bar("sweep", clock=lambda: now[0])
    now[0] = 10.0
    show(0.25)
    now[0] = 40.0
    show(1.0)
    text = stream.getvalue()
    assert "25.0 %  ETA 30 s" in text and "100.0 %  done in 40 s" in text
    assert eta_text(0.0, 0.0) == "ETA --" and eta_text(60.0, 0.25) == "ETA 3 min 00 s"
    monkeypatch.setattr(sys, "stderr", _Stream(False))
    assert progress_bar("sweep") is None  # silent off a terminal


# ---- finding 28: the CSV time column is exact -----------------------------------------------------

def test_times_are_exact_multiples_of_the_step():
    t = step_times(0, 600_001, 1e-3)
    k = np.arange(600_001)
    assert np.array_equal(t, k / 1000)  # the double nearest k ms, not k * 0.001 (1 ulp off for 13 %)
    assert repr(float(t[2999])) == "2.999" and repr(float(t[9])) == "0.009"
    assert np.array_equal(step_times(5, 3, 0.3), np.array([5, 6, 7]) * 0.3)  # no whole rate: k * step


def test_csv_time_column_is_exact(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", "step", "--duration-s", "0.05", "--out", str(out)]) == 0
    times = [line.split(",", 1)[0] for line in (out / "timeseries.csv").read_text().splitlines()[1:]]
    assert times == [repr(k / 1000) for k in range(50)]
