"""Specifications (sim/frequency/spec.py) and `gimbal check`: envelopes just inside and just outside a
known response pass and fail, at the specification's points and between them; the shipped
illustrative specification and its tightened copy against the `paper` preset's sweep."""

import math
from dataclasses import replace

import numpy as np
import pytest
from cli_runner import assert_bad_input
from cli_runner import run_gimbal as gimbal

from engine_gimbal import resources
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.spec import SpecPoint, check_response, read_spec
from engine_gimbal.sim.frequency.tables import write_sweep_csv

SPECS = resources.default_config().parent / "specs"
EXAMPLE, TIGHTENED = SPECS / "paper_actuator_illustrative.toml", SPECS / "paper_actuator_tightened.toml"
EPS_DB, EPS_DEG = 0.01, 0.05  # "just": a hundredth of a dB, a twentieth of a degree


KNOWN_GRID = np.geomspace(1.0, 200.0, 60)  # rad/s


def _known(w=KNOWN_GRID):
    """A second-order response, 30 rad/s, zeta 0.3 (a resonance peak of +4.4 dB near 27 rad/s)."""
    s = 1j * w
    h = 900.0 / (s * s + 18.0 * s + 900.0)
    return FrequencyResponse.from_complex(w, h, "x_l1", "simulated")


def _write(tmp_path, points, name="known", extra="", tol="amplitude_tol_db = 1.0\nphase_tol_deg = 5.0\n"):
    text = f'[spec]\nname = "{name}"\nchannel = "x_l1"\n{tol}{extra}\n'
    for p in points:
        text += "[[point]]\n" + "".join(f"{k} = {v!r}\n" for k, v in p.items()) + "\n"
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _at(r, w):
    return float(np.interp(np.log(w), np.log(r.omega_rad_s), r.amplitude_db)), \
        float(np.interp(np.log(w), np.log(r.omega_rad_s), r.phase_deg))


def test_envelope_just_inside_passes_and_just_outside_fails(tmp_path):
    """Bounds EPS from the response at three frequencies between grid points (one bound each, so no
    envelope spans between them) pass with margins EPS; each bound moved EPS past the response fails
    at its point and only there."""
    r = _known()
    (a1, _), (_, p2), (a3, _) = _at(r, 5.5), _at(r, 27.3), _at(r, 90.1)
    inside = [{"omega_rad_s": 5.5, "amplitude_min_db": a1 - EPS_DB}, {"omega_rad_s": 27.3, "phase_min_deg": p2 - EPS_DEG},
              {"omega_rad_s": 90.1, "amplitude_max_db": a3 + EPS_DB}]
    ok = check_response(read_spec(_write(tmp_path, inside)), r)
    assert ok.passed and [c.omega_rad_s for c in ok.points] == [5.5, 27.3, 90.1]
    assert ok.worst_amplitude_margin_db == pytest.approx(EPS_DB, rel=1e-6)
    assert ok.worst_phase_margin_deg == pytest.approx(EPS_DEG, rel=1e-6)
    assert ok.score == pytest.approx(min(EPS_DB / 1.0, EPS_DEG / 5.0), rel=1e-6)  # the file's tolerances
    for k, (key, step) in enumerate((("amplitude_min_db", 2 * EPS_DB), ("phase_min_deg", 2 * EPS_DEG),
                                     ("amplitude_max_db", -2 * EPS_DB))):
        out = [dict(p) for p in inside]
        out[k][key] += step
        bad = check_response(read_spec(_write(tmp_path, out, name=f"out_{key}")), r)
        assert not bad.passed and [c.omega_rad_s for c in bad.points if not c.passed] == [inside[k]["omega_rad_s"]]
        assert bad.score < 0


def test_between_the_points_the_response_is_checked(tmp_path):
    """A peak limit given at two points either side of the resonance, each above the response there,
    with the response's peak between them above the log-interpolated limit: the spec points pass,
    the response's own frequencies between them fail."""
    r = _known()
    lo, hi = 15.0, 45.0
    a_lo, a_hi = _at(r, lo)[0], _at(r, hi)[0]
    path = _write(tmp_path, [{"omega_rad_s": lo, "amplitude_max_db": a_lo + 0.5},
                             {"omega_rad_s": hi, "amplitude_max_db": a_hi + 0.5}])
    c = check_response(read_spec(path), r)
    assert all(p.passed for p in c.points if p.origin == "spec")
    between = [p for p in c.points if p.origin == "response"]
    assert between and all(lo < p.omega_rad_s < hi for p in between)
    assert not c.passed and any(not p.passed for p in between)
    # and a limit 0.5 dB above the peak everywhere between passes
    peak = float(np.max(r.amplitude_db))
    assert check_response(read_spec(_write(tmp_path, [{"omega_rad_s": lo, "amplitude_max_db": peak + 0.5},
                                                        {"omega_rad_s": hi, "amplitude_max_db": peak + 0.5}],
                                           name="flat")), r).passed


def test_bounds_interpolate_linearly_in_log_omega(tmp_path):
    spec = read_spec(_write(tmp_path, [{"omega_rad_s": 10.0, "amplitude_max_db": 0.0},
                                       {"omega_rad_s": 20.0, "phase_min_deg": -30.0},
                                       {"omega_rad_s": 1000.0, "amplitude_max_db": -20.0}]))
    assert spec.bound_at("amplitude_max_db", 100.0)[0] == pytest.approx(-10.0, abs=1e-12)  # the geometric midpoint
    assert spec.bound_at("amplitude_max_db", 20.0)[0] == pytest.approx(-20 * math.log(2) / math.log(100), abs=1e-12)
    assert np.isnan(spec.bound_at("amplitude_max_db", 5.0)[0])  # outside its points: no bound
    assert spec.bound_at("phase_min_deg", 20.0)[0] == -30.0 and np.isnan(spec.bound_at("phase_min_deg", 21.0)[0])


def test_a_point_outside_the_measured_band_fails(tmp_path):
    r = _known(np.geomspace(2.0, 100.0, 30))
    c = check_response(read_spec(_write(tmp_path, [{"omega_rad_s": 1.0, "amplitude_max_db": 10.0}])), r)
    assert not c.passed and not c.points[0].measured and c.score == -math.inf


@pytest.mark.parametrize("edit, what", [
    ({"omega_rad_s": 10.0, "amplitude_min_db": 1.0, "amplitude_max_db": 0.0}, "amplitude_min_db < amplitude_max_db"),
    ({"omega_rad_s": 10.0}, "at least one of"),
    ({"omega_rad_s": -1.0, "amplitude_max_db": 0.0}, "> 0"),
    ({"omega_rad_s": 10.0, "amplitude_max": 0.0}, "unknown key"),
])
def test_malformed_points_are_refused(tmp_path, edit, what):
    with pytest.raises(InputError, match=what):
        read_spec(_write(tmp_path, [edit]))


def test_a_bound_needs_its_tolerance(tmp_path):
    with pytest.raises(InputError, match="phase_tol_deg"):
        read_spec(_write(tmp_path, [{"omega_rad_s": 10.0, "phase_min_deg": -10.0}], tol="amplitude_tol_db = 1.0\n"))


def test_cli_check_exit_codes_and_plot(tmp_path):
    """gimbal check: exit 0 inside, 1 outside (the plot written either way), 2 on a bad file with
    nothing written."""
    r = _known()
    csv = tmp_path / "frequency_response.csv"
    write_sweep_csv(csv, [r])
    a, _ = _at(r, 27.3)
    good = _write(tmp_path, [{"omega_rad_s": 27.3, "amplitude_max_db": a + EPS_DB}], name="good")
    bad = _write(tmp_path, [{"omega_rad_s": 27.3, "amplitude_max_db": a - EPS_DB}], name="bad")
    res = gimbal("check", "--spec", good, tmp_path, cwd=tmp_path)
    assert res.returncode == 0 and "PASS" in res.stdout and (tmp_path / "spec_check.png").is_file()
    res = gimbal("check", "--spec", bad, tmp_path, "--plot", tmp_path / "bad.png", cwd=tmp_path)
    assert res.returncode == 1 and "FAIL" in res.stdout and (tmp_path / "bad.png").is_file()
    broken = tmp_path / "broken.toml"
    broken.write_text("[spec]\nname = 'x'\n")
    before = set(tmp_path.iterdir())
    assert_bad_input(gimbal("check", "--spec", broken, tmp_path, cwd=tmp_path), "channel")
    assert set(tmp_path.iterdir()) == before


def test_shipped_specs_are_well_formed():
    """Both shipped specifications read, carry a rule beside every point, and the tightened copy is
    the example with only the omega_a points moved by one factor 1.25^k."""
    ex, ti = read_spec(EXAMPLE), read_spec(TIGHTENED)
    assert all(p.rule for p in ex.points) and ex.margins == ti.margins
    assert [p.bounds for p in ex.points] == [p.bounds for p in ti.points]
    ratios = [b.omega_rad_s / a.omega_rad_s for a, b in zip(ex.points, ti.points)]
    moved = [r for r in ratios if abs(r - 1) > 1e-9]
    k = round(math.log(moved[0]) / math.log(1.25))
    assert len(moved) == 3 and all(r == pytest.approx(1.25 ** k, rel=1e-6) for r in moved)


def _scaled(spec, factor: float):
    """The spec with its omega_a points (the ones the tightened copy moves) at `factor` times their frequency."""
    ti = read_spec(TIGHTENED)
    moved = {i for i, (a, b) in enumerate(zip(read_spec(EXAMPLE).points, ti.points))
             if abs(b.omega_rad_s / a.omega_rad_s - 1) > 1e-9}
    pts = tuple(SpecPoint(p.omega_rad_s * (factor if i in moved else 1.0), p.bounds, p.rule)
                for i, p in enumerate(spec.points))
    return replace(spec, points=pts)


@pytest.fixture(scope="module")
def paper_sweep_csv(tmp_path_factory):
    from engine_gimbal.sim.frequency.sweep import SweepJob, resolve, run_sweep
    from engine_gimbal.sim.output.folder import write_run_folder
    from engine_gimbal.sim.output.records import sweep_record

    out = tmp_path_factory.mktemp("paper") / "run"
    write_run_folder(sweep_record(run_sweep(resolve(SweepJob(None, None, "paper")))), out, {})
    return out


@pytest.mark.slow  # the default 20-frequency sweep of `paper` (about 20 s)
def test_paper_passes_the_example_and_fails_the_tightened_copy(paper_sweep_csv):
    """Running the check: `paper` passes the illustrative specification (margins included), fails its
    tightened copy at one point at least, and passes the step before it (omega_a one 1.25 lower), so
    the copy is the first step of the stated rule that `paper` fails."""
    assert gimbal("check", "--spec", EXAMPLE, paper_sweep_csv).returncode == 0
    res = gimbal("check", "--spec", TIGHTENED, paper_sweep_csv, "--plot", paper_sweep_csv / "t.png")
    assert res.returncode == 1 and "FAIL" in res.stdout
    from engine_gimbal.sim.frequency.tables import read_frf

    r = read_frf(paper_sweep_csv / "frequency_response.csv", "x_l1", "simulated")
    assert check_response(read_spec(TIGHTENED), r).points and not check_response(read_spec(TIGHTENED), r).passed
    assert check_response(_scaled(read_spec(TIGHTENED), 1 / 1.25), r).passed


def test_minimum_margins_are_checked_on_the_loop_gain(tmp_path):
    """[margins] read off the CSV's open_loop_direct: a minimum just below the loop's gain margin
    passes, just above fails (exit 1), the envelope itself passing both times."""
    from engine_gimbal.sim.linear.loopgain import LoopResponse
    from engine_gimbal.sim.linear.margins import margins

    w = KNOWN_GRID
    s = 1j * w
    loop = 40.0 / (s * (s / 10.0 + 1.0) * (s / 40.0 + 1.0))
    csv = tmp_path / "frequency_response.csv"
    write_sweep_csv(csv, [_known(), FrequencyResponse.from_complex(w, loop, "open_loop_direct", "simulated")])
    gm = margins(LoopResponse.single(w, loop, "l")).loops[0].gain_margin.margin
    for minimum, code in ((gm - 0.01, 0), (gm + 0.01, 1)):
        spec = _write(tmp_path, [{"omega_rad_s": 10.0, "amplitude_max_db": 10.0}], name=f"m{code}",
                      extra=f"\n[margins]\ngain_margin_db = {minimum!r}\nphase_margin_deg = 1.0\n")
        r = gimbal("check", "--spec", spec, tmp_path)
        assert r.returncode == code, r.stdout
        assert ("margin gain_margin_db" in r.stdout) and (("FAIL" in r.stdout) == bool(code))
