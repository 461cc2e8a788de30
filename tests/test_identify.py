"""Load-model identification (sim.identify): round trips on the simulator's own sweeps, the full factor
search, exit codes and bad input.

All response data here is synthetic: the simulator's dense structural sweep (or a model evaluated),
not measured data.  The checks on sweep data run on two sources: "simulated", the simulator's dense
sweeps (the acceptance: 20 noisy copies each; slow), and "small_signal", the same sweeps' small-signal
sampled-loop twins over the same grid (exact, no simulation; the quick tier, on fewer noisy copies).
"""

import json
from argparse import Namespace

import numpy as np
import pytest
from oracle import TABLE3
from sweep_jobs import dense_job

from engine_gimbal.resources import model_path
from engine_gimbal.sim.cli.identify import run as run_identify
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES, SweepJob, resolve, small_signal
from engine_gimbal.sim.frequency.tables import TABLE2_TOLERANCES, write_sweep_csv
from engine_gimbal.sim.ident.identify import composite_from_closed_loop, identify
from engine_gimbal.sim.ident.search import (
    FactorGrid,
    SearchPoints,
    full_factor_search,
    model_amplitude_db,
    reference_factor_search,
)
from engine_gimbal.sim.linear.linearize import plant_state_space
from engine_gimbal.sim.linear.statespace import plant_modes

MODEL_6TH = model_path(6)
MODEL_4TH = model_path(4)

AMP_NOISE_DB, PHASE_NOISE_DEG = 0.3, 2.0
SOURCES = ["small_signal", pytest.param("simulated", marks=pytest.mark.slow)]
# noisy copies per model: the acceptance's 20 on the simulated sweeps, one on the exact linearized twin
SEEDS = {"simulated": range(20), "small_signal": range(1)}
AMPLITUDE_ONLY_SEEDS = {"simulated": range(3), "small_signal": range(1)}


def _linearized_sweep(order: int):
    """(omega, channel -> complex response) of the dense sweep's small-signal twin (the sampled loop
    linearized at rest, the plant's modes exactly): what the sweep reports beside its simulated channels,
    without simulating."""
    ctx = resolve(dense_job(order))
    return ctx.frequencies, small_signal(ctx)


@pytest.fixture(scope="module", params=SOURCES)
def sweeps(request, setup6, setup4, dense_sweep):
    """Synthetic data: dense structural sweep (40-250 rad/s, 0.1 deg, uncompensated) of each model --
    simulated (conftest.dense_sweep, once per session) or its linearized twin -- plus the linearized
    reference modes.  out["source"] names the source."""
    out = {"source": request.param}
    for order, setup in ((6, setup6), (4, setup4)):
        if request.param == "simulated":
            res = dense_sweep(order)
            omega, h = res.omega_rad_s, res.responses
        else:
            omega, h = _linearized_sweep(order)
        pm = plant_modes(plant_state_space(setup.plant, setup.hydraulics))
        out[order] = {"omega": omega, "h": h["structural"], "x_p": h["x_p"],
                      "poles": [(m.omega_rad_s, m.zeta) for m in pm.structural_poles],
                      "zeros": [(m.omega_rad_s, m.zeta) for m in pm.structural_zeros],
                      "composite": [(m.omega_rad_s, m.zeta) for m in pm.composite_poles]}
    return out


def noisy(omega, h, seed, phase=True):
    """The response with normal noise: AMP_NOISE_DB on the amplitude, PHASE_NOISE_DEG on the phase."""
    rng = np.random.default_rng(seed)
    amp = 20 * np.log10(np.abs(h)) + rng.normal(0.0, AMP_NOISE_DB, h.size)
    ph = np.unwrap(np.degrees(np.angle(h)), period=360.0) + rng.normal(0.0, PHASE_NOISE_DEG, h.size)
    return FrequencyResponse(omega, amp, ph if phase else None)


def errors(found, reference):
    """Relative frequency errors and absolute damping errors, factor by factor (both sorted by omega)."""
    assert len(found) == len(reference)
    f = np.array(found)
    r = np.array(reference)
    return np.abs(f[:, 0] / r[:, 0] - 1.0), np.abs(f[:, 1] - r[:, 1])


@pytest.fixture(scope="module")
def round_trips(sweeps):
    """identify(method both) on noisy copies of each sweep (SEEDS of its source): order -> list of
    Identification, by seed."""
    return {order: [identify(noisy(sweeps[order]["omega"], sweeps[order]["h"], seed), order, "both")
                    for seed in SEEDS[sweeps["source"]]] for order in (6, 4)}


@pytest.mark.parametrize("order", [6, 4])
def test_continuous_fit_recovers_linearized_modes(order, sweeps, round_trips):
    # Tolerances: median 1 % / 0.005, worst 2.5 % / 0.015 (the brief's acceptance, 0.3 dB / 2 deg noise).
    d = sweeps[order]
    ew, ez = [], []
    for ident in round_trips[order]:
        for found, ref in ((ident.poles, d["poles"]), (ident.zeros, d["zeros"])):
            a, b = errors(found, ref)
            ew += list(a)
            ez += list(b)
    assert np.median(ew) < 0.01 and np.median(ez) < 0.005
    assert np.max(ew) < 0.025 and np.max(ez) < 0.015


@pytest.mark.parametrize("order", [6, 4])
def test_grid_result_alone_is_close(order, sweeps, round_trips):
    # The grid model has no real zero (rod-end link near 334 rad/s), so only 3 % / 0.02 in the median.
    d = sweeps[order]
    ew, ez = [], []
    for ident in round_trips[order]:
        assert ident.grid.within_tolerance
        for found, ref in ((ident.grid.poles, d["poles"]), (ident.grid.zeros, d["zeros"])):
            a, b = errors(found, ref)
            ew += list(a)
            ez += list(b)
    assert np.median(ew) < 0.03 and np.median(ez) < 0.02


def test_real_zero_is_reported_as_a_real_zero_apart(sweeps, setup6, round_trips):
    # The rod-end link's real zero (linearized: 336.6 rad/s, left half plane) is a real zero, not an
    # "extra zero pair"; it sits 1.35x above the data: within 4 sigma (about 5 rad/s) and the sweep's 2 %
    # model error (measured over these seeds: 340, 349, 341 rad/s).
    (want,) = plant_modes(plant_state_space(setup6.plant, setup6.hydraulics)).structural_real_zeros
    for ident in round_trips[6][:3]:
        assert len(ident.zeros) == 2 and ident.extra_zeros == () and len(ident.real_zeros) == 1
        (rz,) = ident.real_zeros
        assert rz.zeta == 1.0 and abs(rz.omega_rad_s - want.omega_rad_s) < 4 * rz.sigma_omega_rad_s + 0.02 * want.omega_rad_s
        assert all(s[0] > 0 and s[1] > 0 for s in ident.pole_sigma + ident.zero_sigma)
        assert "one real zero" in ident.method and ident.problems == ()


def test_amplitude_only_round_trip(sweeps):
    # Without phase the fit is looser; checked on 3 seeds at the grid-level tolerance (3 % / 0.02 median).
    d = sweeps[6]
    ew, ez = [], []
    for seed in AMPLITUDE_ONLY_SEEDS[sweeps["source"]]:
        ident = identify(noisy(d["omega"], d["h"], seed, phase=False), 6, "both")
        assert "fit_amplitude_only" in ident.method
        for found, ref in ((ident.poles, d["poles"]), (ident.zeros, d["zeros"])):
            a, b = errors(found, ref)
            ew += list(a)
            ez += list(b)
    assert np.median(ew) < 0.03 and np.median(ez) < 0.02


def test_composite_poles_from_closed_loop(sweeps):
    # Reference: linearized X_p/current poles; 2 % / 0.015 (the sampled loop's delay is only approximated).
    for order in (6, 4):
        d = sweeps[order]
        fit = composite_from_closed_loop(d["omega"], d["x_p"], order // 2)
        a, b = errors(fit.poles[:order // 2], d["composite"])
        assert np.max(a) < 0.02 and np.max(b) < 0.015, (order, fit.poles, d["composite"])


def _table2_points(poles, zeros):
    tw = TABLE2_TOLERANCES.omega_rad_s
    comp = np.array([70.0, 80.0, 100.0])
    w = np.concatenate([tw, comp])
    return SearchPoints(w, model_amplitude_db(w, poles, zeros), TABLE2_TOLERANCES.amplitude_tol_db,
                        np.array([0.5, 0.2, 0.3]))


def test_full_factor_search_finds_exact_candidate_and_matches_loop():
    # Synthetic: Table 3's model evaluated; its damping ratios lie on the grid, so the best is exact.
    poles, zeros = TABLE3["structural_poles"], TABLE3["structural_zeros"]
    pts = _table2_points(poles, zeros)
    pg = [FactorGrid([70.0], np.round(np.arange(0.03, 0.0605, 0.001), 3)),
          FactorGrid([100.0], np.round(np.arange(0.10, 0.2005, 0.001), 3))]
    zg = [FactorGrid([80.0], np.round(np.arange(0.01, 0.0405, 0.001), 3))]
    res = full_factor_search(pts, pg, zg)
    assert [g.size for g in pg + zg] == [31, 101, 31]
    assert res.candidates_evaluated == 31 * 101 * 31
    assert res.poles == tuple(poles) and res.zeros == tuple(zeros)
    assert res.composite_difference_db < 1e-9
    small = full_factor_search(pts, pg, zg, chunk_bytes=20_000)  # many chunks: same answer and counts
    assert (small.poles, small.zeros, small.candidates_within_tolerance) == (res.poles, res.zeros,
                                                                              res.candidates_within_tolerance)
    # the plain loop agrees on the count within tolerance for a sub-grid
    sub_p = [FactorGrid([70.0], pg[0].zeta[::5]), FactorGrid([100.0], pg[1].zeta[::10])]
    sub_z = [FactorGrid([80.0], zg[0].zeta[::5])]
    vec = full_factor_search(pts, sub_p, sub_z)
    cands = [(((70.0, a), (100.0, b)), ((80.0, c),)) for a in sub_p[0].zeta for b in sub_p[1].zeta
             for c in sub_z[0].zeta]
    loop = reference_factor_search(pts, cands)
    assert vec.candidates_within_tolerance == sum(r <= 1.0 for r, _ in loop)


def test_determinism(sweeps, round_trips):
    """Identifying the same data again gives the same result (against the round trip of seed 0)."""
    d = sweeps[4]
    a = round_trips[4][0].as_dict()
    b = identify(noisy(d["omega"], d["h"], 0), 4, "both").as_dict()
    assert a == b


def _write(tmp_path, fr, channel="structural"):
    path = tmp_path / "frf.csv"
    write_sweep_csv(path, [FrequencyResponse(fr.omega_rad_s, fr.amplitude_db, fr.phase_deg, channel,
                                             "simulated")])
    return path


def _args(path, **kw):
    base = dict(data=path, channel="structural", source="simulated", order=6, method="both", json=True, plot=None)
    base.update(kw)
    return Namespace(**base)


def test_cli_json_and_plot(tmp_path, sweeps, capsys):
    d = sweeps[6]
    path = _write(tmp_path, FrequencyResponse.from_complex(d["omega"], d["h"]))
    png = tmp_path / "ident.png"
    assert run_identify(_args(path, plot=png)) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("poles", "zeros", "pole_sigma", "zero_sigma", "method", "composite_difference_db",
                "candidates_evaluated", "candidates_within_tolerance"):
        assert key in out
    assert len(out["poles"]) == 3 and len(out["zeros"]) == 2 and set(out["poles"][0]) == {"omega_rad_s", "zeta"}
    assert png.stat().st_size > 1000


def test_cli_x_p_channel_gives_composite_poles(tmp_path, sweeps, capsys):
    d = sweeps[4]
    path = _write(tmp_path, FrequencyResponse.from_complex(d["omega"], d["x_p"]), channel="x_p")
    assert run_identify(_args(path, channel="x_p", order=4, assume_proportional=True)) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["composite_poles"]) == 2


def test_no_candidate_within_tolerance_exits_1(tmp_path, sweeps, capsys):
    d = sweeps[4]
    fr = FrequencyResponse.from_complex(d["omega"], d["h"])
    shifted = FrequencyResponse(fr.omega_rad_s, fr.amplitude_db + 6.0, fr.phase_deg)  # 6 dB off
    path = _write(tmp_path, shifted)
    assert run_identify(_args(path, order=4, json=False)) == 1
    cap = capsys.readouterr()
    assert "no grid candidate is within tolerance" in cap.err and "closest" in cap.err
    assert "pole 1" in cap.out  # the closest candidate is shown


def _plain(tmp_path, text):
    path = tmp_path / "plain.csv"
    path.write_text(text)
    return path


def test_bad_input_missing_columns(tmp_path):
    path = _plain(tmp_path, "omega_rad_s,phase_deg\n60,1\n70,2\n")
    with pytest.raises(InputError, match="expected columns omega_rad_s,amplitude_db"):
        run_identify(_args(path))


def test_bad_input_too_few_points(tmp_path):
    rows = "".join(f"{w},{-0.01 * w}\n" for w in (60, 70, 80, 90, 100, 110))
    path = _plain(tmp_path, "omega_rad_s,amplitude_db\n" + rows)
    with pytest.raises(InputError, match="estimates 13 parameters and needs at least that many data points, got 6"):
        run_identify(_args(path))


def test_bad_input_non_increasing(tmp_path):
    path = _plain(tmp_path, "omega_rad_s,amplitude_db\n60,0\n70,1\n65,2\n")
    with pytest.raises(InputError, match="must increase strictly"):
        run_identify(_args(path))


def test_bad_input_nan(tmp_path):
    path = _plain(tmp_path, "omega_rad_s,amplitude_db\n60,0\n70,nan\n80,2\n")
    with pytest.raises(InputError, match="expected a finite number"):
        run_identify(_args(path))


def test_bad_order_and_method():
    fr = FrequencyResponse(np.arange(40.0, 60.0), np.zeros(20))
    with pytest.raises(InputError, match="order must be 4 or 6, got 5"):
        identify(fr, 5)
    with pytest.raises(InputError, match="method must be grid, lsq or both"):
        identify(fr, 6, "newton")


@pytest.mark.slow  # the grid search above the data: about 10 s of identification, not the sweep
def test_third_pole_implied_above_the_last_measured_point(setup6):
    """Data that stop at 160 rad/s (the default grid, as in the paper's Fig. 15) show no third peak: the
    grid search places it on its own frequency grid above the data and least squares refines it.
    Tolerance 3 %: eight points above 60 rad/s carry the implied pole."""
    from engine_gimbal.sim.frequency.sweep import run_sweep

    grid = tuple(w for w in DEFAULT_FREQUENCIES if w >= 10.0)  # the structure does not need 2-6 rad/s
    res = run_sweep(resolve(SweepJob(str(MODEL_6TH), None, "uncompensated", grid, 0.1)))
    h = res.responses["structural"]
    fr = FrequencyResponse(res.omega_rad_s, 20 * np.log10(np.abs(h)), np.unwrap(np.degrees(np.angle(h)), period=360.0))
    ident = identify(fr, 6, "both")
    want = plant_modes(plant_state_space(setup6.plant, setup6.hydraulics)).structural_poles
    assert ident.poles[2][0] == pytest.approx(want[2].omega_rad_s, rel=0.03)
    assert ident.grid.poles[2][0] > grid[-1]  # the grid put it above the data
