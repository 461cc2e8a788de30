"""`gimbal report` (sim/report.py): compute part on analytic responses, the command on small real run folders.

The run folders are made by the simulator here (synthetic data, not measured); the analytic responses
are second-order factors evaluated exactly.
"""

import csv
import json
import math
import shutil

import numpy as np
import pytest
from cli_runner import assert_bad_input
from cli_runner import run_gimbal as gimbal
from oracle import quad
from scipy.optimize import brentq

from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.output import report as rp
from engine_gimbal.sim.output.run import RunRecord

SWEEP_FREQS = (10.0, 40.0, 67.0, 100.0)  # rad/s: X_L1/X_c of `uncompensated` peaks near 67 (README, Fig. 14)


# ---- compute part on analytic responses -----------------------------------------------------------

W_N, ZETA = 70.0, 0.2  # rad/s: peak at W_N sqrt(1 - 2 zeta^2) = 67.14, resonance (steepest phase) at 70
GRID = np.geomspace(1.0, 300.0, 301)  # 1.9 % spacing


def second_order(omega, w=W_N, z=ZETA, zero=False):
    h = 1.0 / quad(1j * np.asarray(omega), w, z)
    return 1.0 / h if zero else h


def test_second_order_peak_and_resonance_are_apart():
    f = rp.response_features(FrequencyResponse.from_complex(GRID, second_order(GRID), "x_p", "simulated"))
    assert [e.kind for e in f.extrema] == ["peak"]
    e = f.extrema[0]
    w_peak = W_N * math.sqrt(1 - 2 * ZETA**2)
    a_peak = -20 * math.log10(2 * ZETA * math.sqrt(1 - ZETA**2))
    assert e.omega_rad_s == GRID[np.argmax(np.abs(second_order(GRID)))]  # the grid point itself
    # parabola through three points 1.9 % apart on a peak of half-width ~2 zeta: well within 0.1 %
    assert e.refined_omega_rad_s == pytest.approx(w_peak, rel=1e-3)
    assert e.refined_amplitude_db == pytest.approx(a_peak, abs=0.01)
    # d phase / d ln omega of a second-order factor is extremal at W_N exactly; a parabola through the
    # midpoint slopes finds it within 0.1 % (the peak, 4 % lower, must not be taken for it)
    assert e.phase_omega_rad_s == pytest.approx(W_N, rel=1e-3)
    assert abs(e.phase_omega_rad_s - w_peak) > 2.0
    # phase is -90 deg at W_N and nearly linear in ln omega there (inflection point): 0.1 %
    assert f.phase_crossing_rad_s == pytest.approx(W_N, rel=1e-3)
    assert not f.phase_crossing_below_grid
    assert f.low_frequency_omega_rad_s == 1.0
    assert f.low_frequency_gain_db == pytest.approx(20 * math.log10(abs(second_order(1.0))), abs=1e-12)
    level = f.low_frequency_gain_db - 3.0
    w_bw = brentq(lambda w: 20 * math.log10(abs(second_order(w))) - level, W_N, 300.0)
    assert f.bandwidth_rad_s == pytest.approx(w_bw, rel=2e-3)  # linear in ln omega over 1.9 % steps


def test_zero_pair_dip_phase_rises_fastest_at_its_frequency():
    w = np.geomspace(20.0, 300.0, 251)
    f = rp.response_features(FrequencyResponse.from_complex(w, second_order(w, 80.0, 0.05, zero=True)))
    assert [e.kind for e in f.extrema] == ["dip"]
    assert f.extrema[0].refined_omega_rad_s == pytest.approx(80.0 * math.sqrt(1 - 2 * 0.05**2), rel=1e-3)
    assert f.extrema[0].phase_omega_rad_s == pytest.approx(80.0, rel=1e-3)
    assert f.phase_crossing_rad_s is None  # the phase of a zero pair rises: it never falls through -90 deg


def test_wiggles_below_the_prominence_are_not_extrema():
    w = np.linspace(10.0, 100.0, 91)
    wiggle = 0.2 * np.sin(w)  # 0.4 dB peak to peak
    f = rp.response_features(FrequencyResponse(w, -0.01 * w + wiggle, -w))
    assert f.extrema == ()


def test_largest_difference_wraps_phase_and_finds_the_frequency():
    w = np.array([10.0, 20.0, 40.0, 80.0])
    lin = FrequencyResponse(w, np.zeros(4), np.array([0.0, -10.0, -50.0, -170.0]), "x_p", "linearized")
    sim = FrequencyResponse(w, np.array([0.1, -0.4, 0.2, 0.0]), np.array([1.0, -10.0, -50.0, 175.0]), "x_p",
                            "simulated")
    d = rp.largest_difference(sim, lin)
    assert (d.amplitude_db, d.amplitude_omega_rad_s) == (pytest.approx(0.4), 20.0)
    assert (d.phase_deg, d.phase_omega_rad_s) == (pytest.approx(15.0), 80.0)  # 175 - (-170) = 345 = -15 mod 360


# ---- the command on real run folders --------------------------------------------------------------

@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "sweep"
    r = gimbal("sweep", "--frequencies", ",".join(f"{w:g}" for w in SWEEP_FREQS), "--controller", "uncompensated",
               "--out", out)
    assert r.returncode == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def step_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "step"
    r = gimbal("simulate", "--scenario", "step", "--duration-s", "0.5", "--out", out)
    assert r.returncode == 0, r.stderr
    return out


def copy_of(folder, tmp_path, name="run"):
    dst = tmp_path / name
    shutil.copytree(folder, dst)
    (dst / "report.md").unlink(missing_ok=True)
    return dst


def tables(md):
    """Every markdown table as a list of dicts keyed by its header."""
    out, lines = [], md.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("| ") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            head = [c.strip() for c in line.strip("|").split(" | ")]
            rows = []
            for row in lines[i + 2:]:
                if not row.startswith("|"):
                    break
                rows.append(dict(zip(head, [c.strip() for c in row.strip("|").split(" | ")])))
            out.append(rows)
    return out


def table_with(md, column):
    return next(t for t in tables(md) if t and column in t[0])


def read_sweep_csv(path):
    data = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            data.setdefault((row["channel"], row["source"]), []).append(
                (float(row["omega_rad_s"]), float(row["amplitude_db"]), float(row["phase_deg"])))
    return {k: np.array(v) for k, v in data.items()}


def linked_images(md):
    return [line[line.index("](") + 2:-1] for line in md.splitlines() if line.startswith("![")]


def test_sweep_report(sweep_dir, tmp_path):
    run = copy_of(sweep_dir, tmp_path)
    r = gimbal("report", run)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(run / "report.md")
    md = (run / "report.md").read_text()
    assert md.startswith("# Sweep report: engine_gimbal.xml, preset uncompensated, 0.5 deg")
    for section in ("## What was run", "## Results", "### Closed loop", "### Amplitude peaks and dips",
                    "### Simulated against its linear twins", "## Checks", "## Plots"):
        assert f"\n{section}\n" in md, section
    assert "**Synthetic data**: made by the simulator" in md
    assert linked_images(md) == ["bode.png"] and (run / "bode.png").is_file()
    assert not list(run.glob(".report.md*"))  # no temporary left behind

    data = read_sweep_csv(run / "frequency_response.csv")
    # the X_L1/X_c peak at its grid point, straight from the CSV: the largest interior amplitude
    xl1 = data[("x_l1", "simulated")]
    k = 1 + int(np.argmax(xl1[1:-1, 1]))
    assert xl1[k, 1] > max(xl1[k - 1, 1], xl1[k + 1, 1])
    peak = next(row for row in table_with(md, "extremum")
                if row["channel"] == "X_L1/X_c (x_l1)" and row["source"] == "simulated" and row["extremum"] == "peak")
    assert float(peak["omega, rad/s"]) == xl1[k, 0]
    assert float(peak["amplitude, dB"]) == pytest.approx(xl1[k, 1], abs=0.005 + 1e-9)  # printed to 0.01 dB

    # -3 dB bandwidth of X_p/X_c: first grid interval 3 dB below the 10 rad/s gain if that point is flat
    # (within 0.5 dB of the unity DC gain), else 3 dB below 0 dB; linear in ln omega
    xp = data[("x_p", "simulated")]
    level = (xp[0, 1] if abs(xp[0, 1]) <= 0.5 else 0.0) - 3.0
    j = int(np.flatnonzero(xp[:, 1] <= level)[0])
    x0, x1 = np.log(xp[j - 1, 0]), np.log(xp[j, 0])
    w_bw = np.exp(x0 + (x1 - x0) * (xp[j - 1, 1] - level) / (xp[j - 1, 1] - xp[j, 1]))
    closed = next(row for row in table_with(md, "-3 dB bandwidth, rad/s")
                  if row["channel"] == "X_p/X_c (x_p)" and row["source"] == "simulated")
    assert float(closed["-3 dB bandwidth, rad/s"]) == pytest.approx(w_bw, abs=0.005 + 1e-9)
    assert float(closed["low-frequency gain, dB"]) == pytest.approx(xp[0, 1], abs=0.005 + 1e-9)

    diff = next(row for row in table_with(md, "largest amplitude difference, dB") if row["channel"] == "X_L1/X_c (x_l1)")
    expected = np.max(np.abs(xl1[:, 1] - data[("x_l1", "linearized")][:, 1]))
    assert float(diff["largest amplitude difference, dB"]) == pytest.approx(expected, abs=0.0005 + 1e-9)

    checks = table_with(md, "check")
    assert checks and all(c["result"] == "pass" for c in checks), checks


def test_sweep_record_matches_the_markdown(sweep_dir):
    report = rp.build_report(RunRecord.from_folder(sweep_dir), sweep_dir)
    assert report.kind == "sweep" and report.synthetic and report.checks_passed
    assert {f.channel for f in report.features} == {"x_p", "x_l1", "structural", "open_loop"}  # no twin: uncompensated
    assert [p.path.name for p in report.plots if p.exists] == ["bode.png"]
    md = rp.render_markdown(report)
    f = next(f for f in report.features if (f.channel, f.source) == ("x_l1", "simulated"))
    assert f"| {f.extrema[-1].omega_rad_s:.2f} | {f.extrema[-1].amplitude_db:.2f} |" in md


def test_scenario_report(step_dir, tmp_path):
    run = copy_of(step_dir, tmp_path)
    r = gimbal("report", run)
    assert r.returncode == 0, r.stderr
    md = (run / "report.md").read_text()
    assert md.startswith("# Scenario report: step, engine_gimbal.xml, preset paper, 1 deg")
    for section in ("## What was run", "## Results", "## Checks", "## Plots"):
        assert f"\n{section}\n" in md, section
    assert "**Synthetic data**" in md
    assert linked_images(md) == ["timeseries.png"] and (run / "timeseries.png").is_file()
    figures = {row["figure"]: row for row in table_with(md, "figure")}
    ts = np.genfromtxt(run / "timeseries.csv", delimiter=",", names=True)
    p_load = figures["largest load pressure \\|P_A - P_B\\|"]
    assert p_load["unit"] == "MPa"
    assert float(p_load["value"]) == pytest.approx(np.max(np.abs(ts["p_a_pa"] - ts["p_b_pa"])) / 1e6, rel=5e-4)
    current = figures["largest valve current"]
    assert current["unit"] == "mA"
    assert float(current["value"]) == pytest.approx(np.max(np.abs(ts["current_a"])) * 1e3, rel=5e-4)
    summary = json.loads((run / "run.json").read_text())["scenario"]["summary"]
    settle = figures["rod settling time into 2 % of the step"]
    assert float(settle["value"]) == pytest.approx(summary["rod_settling_time_2pct_s"], rel=5e-4)
    checks = {row["check"]: row["result"] for row in table_with(md, "check")}
    assert checks["rod settled into 2 % of the step by the end of the run"] == "pass"
    assert all(v == "pass" for v in checks.values()), checks


def test_failed_check_is_reported_and_exit_is_1(step_dir, tmp_path):
    run = copy_of(step_dir, tmp_path)
    info = json.loads((run / "run.json").read_text())
    info["scenario"]["summary"]["rod_settling_time_2pct_s"] = None
    (run / "run.json").write_text(json.dumps(info))
    r = gimbal("report", run)
    assert r.returncode == 1, r.stderr  # a check failed; the report is still written
    md = (run / "report.md").read_text()
    checks = {row["check"]: row for row in table_with(md, "check")}
    settled = checks["rod settled into 2 % of the step by the end of the run"]
    assert settled["result"] == "**FAIL**" and "still outside" in settled["detail"]
    assert checks["run.json summary agrees with timeseries.csv (recomputed)"]["result"] == "**FAIL**"
    assert "not reached in the run" in md


def test_out_elsewhere_links_relative_to_it(step_dir, tmp_path):
    run = copy_of(step_dir, tmp_path)
    (run / "scenario.rrd").write_bytes(b"")  # a recording beside the run is linked too
    out = tmp_path / "reports" / "deep" / "step.md"
    r = gimbal("report", run, "--out", out)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(out)
    assert not (run / "report.md").exists()
    md = out.read_text()
    links = linked_images(md)
    assert links == ["../../run/timeseries.png"]
    assert all((out.parent / link).is_file() for link in links)
    assert "[scenario.rrd](../../run/scenario.rrd)" in md


def test_stdout_prints_and_writes_nothing(sweep_dir, tmp_path):
    run = copy_of(sweep_dir, tmp_path)
    r = gimbal("report", run, "--stdout")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("# Sweep report:") and "![Bode](bode.png)" in r.stdout
    assert not (run / "report.md").exists()


# ---- bad input: one line, exit 2, no traceback, no output -----------------------------------------

def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def _bad(kind, run):
    """Make run (a copy of a run folder) bad in the way `kind` names; returns the RUN_DIR to pass and
    fragments the error line must hold."""
    if kind == "missing":
        return run / "nope", ("does not exist",)
    if kind == "file":
        return run / "run.json", ("which is a file",)
    if kind == "no run.json":
        (run / "run.json").unlink()
        return run, ("expected run.json", "found none")
    if kind == "malformed run.json":
        _edit(run / "run.json", '"kind"', '"kind" oops')
        return run, ("expected JSON", "line 2")
    if kind == "not an object":
        (run / "run.json").write_text("[1, 2]\n")
        return run, ("expected a JSON object", "list")
    if kind == "unknown kind":
        _edit(run / "run.json", '"kind": "', '"kind": "x')
        return run, ("expected \"kind\" 'sweep' or 'scenario'", "'xsweep'")
    if kind == "wrong type":
        _edit(run / "run.json", '"settle_periods": 2', '"settle_periods": "two"')
        return run, ("'sweep.settle_periods'", "an integer", '"two"')
    if kind == "missing sweep CSV":
        (run / "frequency_response.csv").unlink()
        return run, ("expected frequency_response.csv", "found none")
    if kind == "malformed sweep CSV":
        _edit(run / "frequency_response.csv", ",x_p,simulated,", ",x_p,simulated,abc")
        return run, ("frequency_response.csv", "line 2", "expected a number", "'abc")
    if kind == "truncated sweep CSV":  # cut mid-number, as an interrupted copy would leave it
        path = run / "frequency_response.csv"
        path.write_bytes(path.read_bytes()[:1500])
        return run, ("frequency_response.csv", "truncated")
    if kind == "sweep CSV without a channel":
        path = run / "frequency_response.csv"
        path.write_text("".join(ln for ln in path.read_text().splitlines(keepends=True) if ",open_loop," not in ln))
        return run, ("open_loop/simulated", "truncated or foreign")
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["missing", "file", "no run.json", "malformed run.json", "not an object",
                                  "unknown kind", "wrong type", "missing sweep CSV", "malformed sweep CSV",
                                  "truncated sweep CSV", "sweep CSV without a channel"])
def test_bad_sweep_folder(kind, sweep_dir, tmp_path):
    run = copy_of(sweep_dir, tmp_path)
    target, fragments = _bad(kind, run)
    _assert_bad_input(gimbal("report", target), run, fragments)


@pytest.mark.parametrize("edit, fragments", [
    ("delete", ("expected timeseries.csv", "found none")),
    ("column", ("expected columns", "missing p_b_pa")),
    ("cell", ("timeseries.csv, line 3, column time_s", "expected a number", "'zero'")),
    ("fields", ("timeseries.csv, line 2", "expected 23 fields, got 22")),
])
def test_bad_scenario_csv(edit, fragments, step_dir, tmp_path):
    run = copy_of(step_dir, tmp_path)
    path = run / "timeseries.csv"
    lines = path.read_text().splitlines()
    if edit == "delete":
        path.unlink()
    elif edit == "column":
        lines[0] = lines[0].replace("p_b_pa", "p_b")
    elif edit == "cell":
        lines[2] = "zero" + lines[2][lines[2].index(","):]
    elif edit == "fields":
        lines[1] = lines[1][:lines[1].rindex(",")]
    if edit != "delete":
        path.write_text("\n".join(lines) + "\n")
    _assert_bad_input(gimbal("report", run), run, fragments)


def test_out_is_a_folder(step_dir, tmp_path):
    run = copy_of(step_dir, tmp_path)
    _assert_bad_input(gimbal("report", run, "--out", tmp_path), run, ("--out", "which is a folder"))


def _assert_bad_input(r, run, fragments):
    assert_bad_input(r, *fragments, prefix="gimbal report: error: ")
    assert not (run / "report.md").exists() and not list(run.glob(".report.md*"))
