"""Which extra zeros identify reports (sim/ident/selection.py), on data the simulator did not make.

Data: the paper's Table 3 / Table 4 transfer functions (tests/oracle.py) evaluated on 40-250 rad/s at
1 rad/s, alone or times an added real zero (s/w + 1, or 1 - s/w), an extra zero pair or two real
zeros, with 0.3 dB / 2 deg normal noise (fixed seeds): synthetic, evaluated, not measured.  The
simulator's own dense sweep appears only in the slow tests at the end, against `gimbal linearize`.
Acceptance (issue 15): 1.5 % in frequency and 0.01 in damping; at least 19 of 20 seeds.
"""

import json
import math
import re
import shutil

import numpy as np
import pytest
from oracle import TABLE3, TABLE4, open_loop, quad, structural
from scipy import stats

from engine_gimbal.sim.cli import main
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.tables import write_sweep_csv
from engine_gimbal.sim.ident import ratfit
from engine_gimbal.sim.ident.composite import composite_from_closed_loop
from engine_gimbal.sim.ident.identify import identify
from engine_gimbal.sim.ident.ratfit import RationalFit
from engine_gimbal.sim.ident.selection import (
    ALPHA,
    BAND_FACTOR,
    FTest,
    Term,
    band,
    extra_terms,
    f_test,
    select,
    why_not_identified,
)
from engine_gimbal.sim.linear.linearize import plant_state_space
from engine_gimbal.sim.linear.statespace import plant_modes
from engine_gimbal.sim.output.folder import write_run_folder
from engine_gimbal.sim.output.plots.identify import DATA_COLOUR, FIT_COLOUR, composite_figure, identify_figure
from engine_gimbal.sim.output.run import FileRef, Inputs, RunRecord, RunStatus, SweepInfo

OMEGA = np.arange(40.0, 251.0)  # rad/s, the acceptance band
S = 1j * OMEGA
AMP_NOISE_DB, PHASE_NOISE_DEG = 0.3, 2.0
FREQ_TOL, ZETA_TOL = 0.015, 0.01  # the acceptance
REAL_ZERO_TOL = 0.05  # a real zero's frequency; measured below 3 % on every case here (see each test)
SWEEP_MODEL_ERROR = 0.02  # the simulated sweep against its linearization, on the real zero (measured 1.6 %)
SEEDS = range(20)


def noisy(h, seed, phase=True, omega=OMEGA):
    """h with AMP_NOISE_DB on the amplitude and PHASE_NOISE_DEG on the phase (normal, seeded)."""
    rng = np.random.default_rng(seed)
    amp = 20 * np.log10(np.abs(h)) + rng.normal(0.0, AMP_NOISE_DB, h.size)
    ph = np.unwrap(np.degrees(np.angle(h)), period=360.0) + rng.normal(0.0, PHASE_NOISE_DEG, h.size)
    return FrequencyResponse(omega, amp, ph if phase else None)


def real_zero(w):
    """(s/w + 1) for w > 0, (1 - s/|w|) for w < 0, on OMEGA."""
    return 1.0 + S / w


def pairs_ok(ident, table) -> bool:
    """The identified pairs are the table's, within FREQ_TOL / ZETA_TOL, and all of them."""
    found = list(ident.poles) + list(ident.zeros)
    want = table["structural_poles"] + table["structural_zeros"]
    if len(ident.poles) != len(table["structural_poles"]) or len(ident.zeros) != len(table["structural_zeros"]):
        return False
    return all(abs(f[0] / r[0] - 1.0) < FREQ_TOL and abs(f[1] - r[1]) < ZETA_TOL for f, r in zip(found, want))


def nothing_extra(ident) -> bool:
    return (ident.real_zeros, ident.extra_zeros, ident.not_identified, ident.problems) == ((), (), (), ())


# ---- the paper's models alone: no extra term -------------------------------------------------------

def test_table3_4th_order_reports_70_100_and_80_and_nothing_else():
    # Measured: 20 of 20 (and 200 of 200 seeds when this was written).
    passing = [pairs_ok(i, TABLE3) and nothing_extra(i) for i in
               (identify(noisy(structural(OMEGA, 4), seed), 4) for seed in SEEDS)]
    assert sum(passing) >= 19, passing


@pytest.mark.slow  # 20 6th-order grid searches: about 30 s
def test_table4_acceptance_20_seeds():
    # The case: the 130 rad/s zero is a structural zero, no extra zero; measured 20 of 20, worst
    # 0.42 % / 0.0042.
    idents = [identify(noisy(structural(OMEGA, 6), seed), 6) for seed in SEEDS]
    passing = [pairs_ok(i, TABLE4) and nothing_extra(i) for i in idents]
    assert sum(passing) >= 19, passing
    assert all(i.selection.degree == 0 for i in idents)


def test_amplitude_only_table3_reports_nothing_extra():
    for seed in range(3):
        ident = identify(noisy(structural(OMEGA, 4), seed, phase=False), 4)
        assert pairs_ok(ident, TABLE3) and nothing_extra(ident), seed


@pytest.mark.slow  # 100 4th-order identifications: about 12 s
def test_false_positive_rate_of_the_selection():
    # Without an extra term the selection reports one in at most 2 ALPHA = 0.2 % of identifications;
    # over 100 seeds more than 2 would be a 1-in-1000 event at that rate.  Measured: 0 of 200.
    spurious = sum(identify(noisy(structural(OMEGA, 4), 1000 + seed), 4).selection.degree > 0 for seed in range(100))
    assert spurious <= 2


# ---- an added real zero: inside, near, far outside, and in the right half plane ----------------------

@pytest.mark.parametrize("w_zero", [150.0, 250.0, 400.0])
def test_real_zero_inside_or_near_the_band_is_reported_as_a_real_zero(w_zero):
    # 4th order, 5 seeds.  Measured: 150 -> 148.9-150.4, 250 -> 248.2-253.7, 400 -> 389-404 rad/s.
    for seed in range(5):
        ident = identify(noisy(structural(OMEGA, 4) * real_zero(w_zero), seed), 4)
        assert pairs_ok(ident, TABLE3), (seed, ident.poles, ident.zeros)
        assert len(ident.real_zeros) == 1 and ident.extra_zeros == () and ident.problems == ()
        rz = ident.real_zeros[0]
        assert rz.zeta == 1.0 and rz.omega_rad_s == pytest.approx(w_zero, rel=REAL_ZERO_TOL)
        assert 0.0 < rz.sigma_omega_rad_s < rz.omega_rad_s


@pytest.mark.slow  # 5 6th-order grid searches
def test_table4_with_a_real_zero_at_250_rad_s():
    for seed in range(5):
        ident = identify(noisy(structural(OMEGA, 6) * real_zero(250.0), seed), 6)
        assert pairs_ok(ident, TABLE4) and ident.problems == ()
        assert [t.kind for t in ident.real_zeros] == ["real zero"] and ident.extra_zeros == ()
        assert ident.real_zeros[0].omega_rad_s == pytest.approx(250.0, rel=REAL_ZERO_TOL)


def test_real_zero_far_above_the_band_is_not_identified():
    # At 2000 rad/s (8x the data's top) its effect in band is a phase tilt: supported by the data, but
    # not placeable, so reported apart as not identified (measured: 1940-2200 rad/s), never as a real zero.
    for seed in range(5):
        ident = identify(noisy(structural(OMEGA, 4) * real_zero(2000.0), seed), 4)
        assert pairs_ok(ident, TABLE3) and ident.real_zeros == () and ident.problems == ()
        assert all(t.kind == "real zero" and "above 500 rad/s" in t.reason for t in ident.not_identified)


@pytest.mark.parametrize("w_zero", [-300.0, -3000.0])
def test_right_half_plane_real_zero_is_not_identified(w_zero):
    # (1 - s/w): the shape of a delay between the two signals; never a structural zero.
    for seed in range(3):
        ident = identify(noisy(structural(OMEGA, 4) * real_zero(w_zero), seed), 4)
        assert pairs_ok(ident, TABLE3) and ident.real_zeros == () and ident.problems == ()
        (term,) = ident.not_identified
        assert term.zeta == -1.0 and "right half plane" in term.reason
        assert term.omega_rad_s == pytest.approx(-w_zero, rel=0.1)


def test_two_real_zeros():
    # (s/150 + 1)(s/300 + 1): the second-degree factor, as two real zeros.  Measured: 145.6-157.8 and
    # 287.7-310.6 rad/s (the pair of them is less well determined than either alone: 10 %).
    for seed in range(3):
        ident = identify(noisy(structural(OMEGA, 4) * real_zero(150.0) * real_zero(300.0), seed), 4)
        assert pairs_ok(ident, TABLE3) and ident.selection.degree == 2 and ident.problems == ()
        assert [t.omega_rad_s for t in ident.real_zeros] == pytest.approx([150.0, 300.0], rel=0.1)


def test_extra_zero_pair_is_reported_apart_and_keeps_the_structural_labels():
    # Table 3 times a zero pair at 200 rad/s (zeta 0.1): the structural zero stays the 80 rad/s one
    # (the bottom the grid matched), the 200 rad/s pair is the extra one, whichever factor of the fit
    # settled where.
    for seed in range(2):
        ident = identify(noisy(structural(OMEGA, 4) * quad(S, 200.0, 0.1), seed), 4)
        assert pairs_ok(ident, TABLE3) and ident.problems == ()
        (pair,) = ident.extra_zeros
        assert pair.kind == "extra zero pair"
        assert (pair.omega_rad_s, pair.zeta) == pytest.approx((200.0, 0.1), rel=0.02, abs=0.01)


def test_amplitude_only_real_zero():
    # Amplitude cannot tell the half plane; the zero is taken minimum phase.
    for seed in range(3):
        ident = identify(noisy(structural(OMEGA, 4) * real_zero(250.0), seed, phase=False), 4)
        assert pairs_ok(ident, TABLE3)
        assert len(ident.real_zeros) == 1 and ident.real_zeros[0].omega_rad_s == pytest.approx(250.0, rel=0.1)


def test_under_modelled_data_is_flagged():
    # A 4th-order fit of Table 4 data cannot show the third pole: the residual is many times the data's
    # scatter (measured 7.5-8x), so the result is not trusted (exit 1).
    ident = identify(noisy(structural(OMEGA, 6), 0), 4)
    assert any("point-to-point scatter" in p for p in ident.problems)


# ---- the pieces ---------------------------------------------------------------------------------

def _fit(extra, cov=None, rss=1.0, n=400, p=8):
    k = len(extra)
    cov = cov if cov is not None else tuple(tuple(1e-12 * (i == j) for j in range(k)) for i in range(k))
    return RationalFit((), (), 1.0, 0.0, (), (), 0.0, extra_coefficients=tuple(extra), extra_covariance=cov,
                       residual_ss=rss, n_residuals=n, n_parameters=p + k)


def test_extra_terms_of_each_polynomial():
    (rz,) = extra_terms(_fit([1 / 250.0]))
    assert (rz.kind, rz.omega_rad_s, rz.zeta) == ("real zero", pytest.approx(250.0), 1.0)
    (rhp,) = extra_terms(_fit([-1 / 3000.0]))
    assert (rhp.omega_rad_s, rhp.zeta) == (pytest.approx(3000.0), -1.0)
    two = extra_terms(_fit([1 / 150 + 1 / 300, 1 / (150 * 300)]))  # (s/150 + 1)(s/300 + 1)
    assert [t.omega_rad_s for t in two] == pytest.approx([150.0, 300.0]) and {t.zeta for t in two} == {1.0}
    (pair,) = extra_terms(_fit([2 * 0.1 / 200, 1 / 200.0 ** 2]))  # s^2/200^2 + 0.2 s/200 + 1
    assert (pair.kind, pair.omega_rad_s, pair.zeta) == ("extra zero pair", pytest.approx(200.0), pytest.approx(0.1))
    assert extra_terms(_fit([])) == () and extra_terms(_fit([0.0])) == ()


def test_real_zero_uncertainty_by_the_delta_method():
    # omega = 1/a, so sigma_omega = sigma_a / a^2.
    (rz,) = extra_terms(_fit([1 / 250.0], cov=((1e-8,),)))
    assert rz.sigma_omega_rad_s == pytest.approx(1e-4 * 250.0 ** 2)


def test_f_test_and_the_selection_rule():
    small, full = _fit([], rss=1.0, p=8), _fit([0.0], rss=0.9, p=8)
    t = f_test(small, full, 0, 1)
    assert (t.dfn, t.dfd) == (1, 400 - 9) and t.f == pytest.approx(0.1 / (0.9 / 391))
    assert t.p_value == pytest.approx(2 * stats.t.sf(math.sqrt(t.f), 391), rel=1e-6)  # F(1, n) is t(n)^2
    fits = (_fit([], rss=1.0), _fit([0.0], rss=0.999), _fit([0.0, 0.0], rss=0.998))
    assert select(fits).degree == 0  # nothing explains 3.3 standard errors
    fits = (_fit([], rss=1.0), _fit([0.0], rss=0.5), _fit([0.0, 0.0], rss=0.4999))
    assert select(fits).degree == 1
    fits = (_fit([], rss=1.0), _fit([0.0], rss=0.5), _fit([0.0, 0.0], rss=0.3))
    assert select(fits).degree == 2 and select(fits).alpha == ALPHA
    assert f_test(_fit([], n=9), _fit([0.0], n=9), 0, 1) == FTest(0, 1, 0.0, 1, 0, 1.0)  # no dof left


def test_what_counts_as_identified():
    lo, hi = band(OMEGA)
    assert (lo, hi) == (40.0 / BAND_FACTOR, 250.0 * BAND_FACTOR)
    assert why_not_identified(Term("real zero", 340.0, 1.0), lo, hi) == ""
    assert "above 500 rad/s" in why_not_identified(Term("real zero", 3220.0, 1.0), lo, hi)
    assert "below 20 rad/s" in why_not_identified(Term("extra zero pair", 10.0, 0.2), lo, hi)
    assert "negative damping" in why_not_identified(Term("zero", 130.0, -0.01), lo, hi)
    assert "right half plane" in why_not_identified(Term("real zero", 300.0, -1.0), lo, hi)
    assert "overdamped" in why_not_identified(Term("extra zero pair", 3432.0, 5.0), lo, hi)  # finding 20's case
    assert why_not_identified(Term("pole", 158.0, 0.19), lo, hi) == ""


# ---- the command line -----------------------------------------------------------------------------

def _csv(tmp_path, fr, channel="structural", name="frf.csv"):
    path = tmp_path / name
    write_sweep_csv(path, [FrequencyResponse(fr.omega_rad_s, fr.amplitude_db, fr.phase_deg, channel, "simulated")])
    return path


def _stderr_line(capsys):
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in cap.err, cap.err
    return cap.out, lines[0]


def _no_nan(text):
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"JSON holds {c}"))


def test_cli_grid_method_prints_no_nan(tmp_path, capsys):
    path = _csv(tmp_path, noisy(structural(OMEGA, 4), 0))
    assert main(["identify", "--data", str(path), "--order", "4", "--method", "grid"]) == 0
    out = capsys.readouterr().out
    assert "nan" not in out.lower() and "not estimated" in out
    assert main(["identify", "--data", str(path), "--order", "4", "--method", "grid", "--json"]) == 0
    obj = _no_nan(capsys.readouterr().out)
    assert obj["pole_sigma"] is None and obj["zero_sigma"] is None and len(obj["poles"]) == 2


def test_cli_prints_a_real_zero_as_a_real_zero(tmp_path, capsys):
    path = _csv(tmp_path, noisy(structural(OMEGA, 4) * real_zero(250.0), 0))
    png = tmp_path / "ident.png"
    assert main(["identify", "--data", str(path), "--order", "4", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    table = out.split("\nmethod:")[0]
    (found,) = re.findall(r"real zero near ([0-9.]+) rad/s", table)
    assert float(found) == pytest.approx(250.0, rel=REAL_ZERO_TOL)
    assert "extra zero pair" not in table and "zeta 5" not in table and "nan" not in out.lower()
    assert png.stat().st_size > 20_000
    assert main(["identify", "--data", str(path), "--order", "4", "--json"]) == 0
    obj = _no_nan(capsys.readouterr().out)
    assert [z["kind"] for z in obj["real_zeros"]] == ["real zero"] and obj["extra_zeros"] == []
    assert obj["selection"]["degree"] == 1 and obj["problems"] == []


def test_cli_exit_1_when_the_fit_does_not_converge(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(ratfit, "MAX_EVALUATIONS", 2)
    path = _csv(tmp_path, noisy(structural(OMEGA, 4), 0))
    assert main(["identify", "--data", str(path), "--order", "4"]) == 1
    _, line = _stderr_line(capsys)
    assert "did not converge" in line


def test_cli_exit_1_when_under_modelled(tmp_path, capsys):
    path = _csv(tmp_path, noisy(structural(OMEGA, 6), 0))
    assert main(["identify", "--data", str(path), "--order", "4"]) == 1
    _, line = _stderr_line(capsys)
    assert "point-to-point scatter" in line


def _closed_loop(order):
    lo = open_loop(OMEGA, order)
    return lo / (1.0 + lo)


def _sweep_folder(tmp_path, name, preset, open_loop_valid, x_p):
    """A run folder as `gimbal sweep` writes it (synthetic record, the given x_p data)."""
    rows = tuple(FrequencyResponse.from_complex(OMEGA, h, ch, src, 0.1) for ch, h in (("x_p", x_p),
                                                                                     ("open_loop", x_p / (1 - x_p)))
                 for src in ("simulated", "linearized", "small_signal"))
    info = SweepInfo(tuple(OMEGA), (0.1,), 4, 2, 1.0, {"x_p": True, "open_loop": open_loop_valid}, False, "not asked",
                     1.0, 1.0, 1)
    inputs = Inputs(FileRef("m.xml", "a" * 64), FileRef("c.toml", "b" * 64), preset, {})
    write_run_folder(RunRecord("sweep", inputs, RunStatus(), sweep=info, responses=rows), tmp_path / name, {})
    return tmp_path / name / "frequency_response.csv"


def test_cli_x_p_refuses_a_sweep_whose_preset_breaks_eq29(tmp_path, capsys):
    csv = _sweep_folder(tmp_path, "paper-run", "paper", False, _closed_loop(6))
    for extra in ([], ["--assume-proportional"]):  # the record decides, the flag cannot overrule it
        assert main(["identify", "--data", str(csv), "--channel", "x_p", *extra]) == 2
        out, line = _stderr_line(capsys)
        assert out == "" and "'paper'" in line and "Eq. 29-32" in line and "channels_valid.open_loop false" in line


def test_cli_x_p_works_on_a_pure_error_feedback_sweep_and_plots(tmp_path, capsys):
    csv = _sweep_folder(tmp_path, "unc-run", "uncompensated", True, _closed_loop(6))
    png = tmp_path / "xp.png"
    assert main(["identify", "--data", str(csv), "--channel", "x_p", "--json", "--plot", str(png)]) == 0
    obj = _no_nan(capsys.readouterr().out)
    got = [(p["omega_rad_s"], p["zeta"]) for p in obj["composite_poles"]]
    assert np.array(got) == pytest.approx(np.array(TABLE4["composite_poles"]), rel=1e-6)
    assert "uncompensated" in obj["eq29_valid_because"] and obj["problems"] == []
    assert png.stat().st_size > 20_000


def test_cli_x_p_bare_csv_needs_assume_proportional(tmp_path, capsys):
    path = _csv(tmp_path, FrequencyResponse.from_complex(OMEGA, _closed_loop(4)), channel="x_p")
    assert main(["identify", "--data", str(path), "--channel", "x_p", "--order", "4"]) == 2
    _, line = _stderr_line(capsys)
    assert "--assume-proportional" in line and "run.json" in line
    assert main(["identify", "--data", str(path), "--channel", "x_p", "--order", "4", "--assume-proportional"]) == 0
    assert "assumed proportional" in capsys.readouterr().out


def test_cli_x_p_exit_1_when_an_uncertainty_exceeds_its_value(tmp_path, capsys):
    # Three composite pole pairs asked of a loop that has two: the third is not determined (measured:
    # 235 rad/s, zeta 1e-6 +/- 0.001).
    path = _csv(tmp_path, noisy(_closed_loop(4), 0), channel="x_p")
    assert main(["identify", "--data", str(path), "--channel", "x_p", "--order", "6", "--assume-proportional"]) == 1
    _, line = _stderr_line(capsys)
    assert "the uncertainty exceeds the value" in line


def test_cli_x_p_reads_run_json_strictly(tmp_path, capsys):
    csv = _sweep_folder(tmp_path, "run", "uncompensated", True, _closed_loop(6))
    obj = json.loads((csv.parent / "run.json").read_text())
    (csv.parent / "run.json").write_text(json.dumps({**obj, "schema_version": -1}))
    assert main(["identify", "--data", str(csv), "--channel", "x_p"]) == 2  # a run.json is read strictly
    _, line = _stderr_line(capsys)
    assert "schema_version" in line


# ---- the plots ------------------------------------------------------------------------------------

def _styles(ax):
    """(colour, has marker) of each drawn line of an axes."""
    return [(line.get_color(), line.get_marker() not in ("None", "", None)) for line in ax.get_lines()]


def test_plot_colours_are_consistent_and_markers_visible():
    fr = noisy(structural(OMEGA, 4) * real_zero(250.0), 0)
    ident = identify(fr, 4)
    fig = identify_figure(fr, ident)
    amp, phase = fig.axes[:2]
    for ax in (amp, phase):
        styles = _styles(ax)
        assert (DATA_COLOUR, True) in styles and (FIT_COLOUR, False) in styles
        assert all(c == DATA_COLOUR for c, marked in styles if marked)
        assert all(line.get_markersize() >= 3.5 for line in ax.get_lines() if line.get_marker() not in ("None", ""))
    from engine_gimbal.sim.ident.composite import identify_composite

    ci = identify_composite(FrequencyResponse.from_complex(OMEGA, _closed_loop(6)), 3)
    for ax in composite_figure(ci).axes[:2]:
        styles = _styles(ax)
        assert {c for c, marked in styles if marked} == {DATA_COLOUR}
        assert FIT_COLOUR in {c for c, marked in styles if not marked}


# ---- the simulator's own dense sweep against `gimbal linearize` (slow: the sweeps) -------------------

@pytest.fixture(scope="module")
def dense(setup6, setup4, dense_sweep):
    out = {}
    for order, setup in ((6, setup6), (4, setup4)):
        res = dense_sweep(order)
        out[order] = (res, plant_modes(plant_state_space(setup.plant, setup.hydraulics)))
    return out


def _modes_close(found, modes, rel, abs_zeta):
    assert len(found) == len(modes)
    for (w, z), m in zip(found, modes):
        assert w == pytest.approx(m.omega_rad_s, rel=rel) and z == pytest.approx(m.zeta, abs=abs_zeta)


@pytest.mark.slow
@pytest.mark.parametrize("order", [6, 4])
@pytest.mark.parametrize("seed", [None, 0, 1, 2], ids=["noise-free", "seed0", "seed1", "seed2"])
def test_dense_sweep_is_identified_consistently_with_linearize(order, seed, dense):
    # Pairs: 0.5 % / 0.005 (measured noise-free: 0.15 % / 0.0002; with noise: 0.3 % / 0.002).  The real
    # zero (linearized 336.6 / 345.2 rad/s, 1.35x above the data) within 4 of its sigmas (5-6 rad/s with
    # noise, measured within 3 over 20 seeds) plus the sweep's own model error (noise-free it is 1.6 %
    # off, where the data also support a 49 us lag, reported as not identified).
    res, modes = dense[order]
    h = res.responses["structural"]
    fr = FrequencyResponse.from_complex(res.omega_rad_s, h) if seed is None else noisy(h, seed, omega=res.omega_rad_s)
    ident = identify(fr, order)
    assert ident.problems == ()
    _modes_close(ident.poles, modes.structural_poles, 0.005, 0.005)
    _modes_close(ident.zeros, modes.structural_zeros, 0.005, 0.005)
    (rz,) = ident.real_zeros
    (want,) = modes.structural_real_zeros
    assert rz.zeta == want.zeta == 1.0
    assert abs(rz.omega_rad_s - want.omega_rad_s) < 4 * rz.sigma_omega_rad_s + SWEEP_MODEL_ERROR * want.omega_rad_s
    assert ident.extra_zeros == ()
    assert all(t.kind == "real zero" for t in ident.not_identified)  # a lag, or a tilt beyond the band


@pytest.mark.slow
def test_x_p_on_an_uncompensated_run_folder_works_as_before(tmp_path, capsys, dense_sweep):
    from engine_gimbal.sim.output.records import sweep_record

    res = dense_sweep(4)
    write_run_folder(sweep_record(res), tmp_path / "unc", {})
    csv = tmp_path / "unc" / "frequency_response.csv"
    assert main(["identify", "--data", str(csv), "--channel", "x_p", "--order", "4", "--json"]) == 0
    obj = _no_nan(capsys.readouterr().out)
    rows = RunRecord.from_folder(tmp_path / "unc").responses
    x_p = next(r for r in rows if (r.channel, r.source) == ("x_p", "simulated"))
    before = composite_from_closed_loop(x_p.omega_rad_s, x_p.complex(), 2)  # what identify computed until now
    assert [(p["omega_rad_s"], p["zeta"]) for p in obj["composite_poles"]] == [tuple(p) for p in before.poles]


@pytest.mark.slow  # a `paper` sweep on the default grid: about 10-20 s
def test_paper_sweep_x_p_is_refused_and_its_nonsense_flagged(tmp_path, capsys):
    # Finding 4 of the newcomer's tour: composite poles 4 +/- 14 and 326 +/- 591 rad/s with exit 0.
    from engine_gimbal.resources import model_path
    from engine_gimbal.sim.frequency.sweep import SweepJob, resolve, run_sweep
    from engine_gimbal.sim.output.records import sweep_record

    res = run_sweep(resolve(SweepJob(str(model_path(6)), None, "paper")))
    write_run_folder(sweep_record(res), tmp_path / "paper", {})
    csv = tmp_path / "paper" / "frequency_response.csv"
    assert main(["identify", "--data", str(csv), "--channel", "x_p"]) == 2
    out, line = _stderr_line(capsys)
    assert out == "" and "'paper'" in line
    bare = tmp_path / "bare.csv"
    shutil.copy(csv, bare)
    assert main(["identify", "--data", str(bare), "--channel", "x_p", "--assume-proportional"]) == 1
    _, line = _stderr_line(capsys)
    assert "the uncertainty exceeds the value" in line
