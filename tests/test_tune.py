"""gimbal tune's parts: the sampled loop's stability (linear.stability), the search space, the objective's
ranking, the tuned overlay, and the command's bad input.  The acceptance runs are in test_tune_runs.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from engine_gimbal import resources
from engine_gimbal.control import build_controller
from engine_gimbal.sim.config import Setting, load_config
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.spec import read_spec
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES
from engine_gimbal.sim.linear import stability
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.linear.loop import linear_channels
from engine_gimbal.sim.plant.setup import load_setup
from engine_gimbal.sim.robust.evaluate import StudyBase, evaluate_balanced
from engine_gimbal.sim.tune import record
from engine_gimbal.sim.tune.objective import PENALTY, Problem, assess, candidate_preset
from engine_gimbal.sim.tune.space import build_space
from tests.cli_runner import assert_bad_input, run_gimbal

SPECS = resources.default_config().parent / "specs"
TIGHT = SPECS / "paper_actuator_tightened.toml"
PLAIN = SPECS / "paper_actuator_illustrative.toml"


def _paper(delay_s: float = 0.0):
    setup = load_setup(None, None, "paper", (Setting("control.delay_s", delay_s, "test"),))
    return setup, linear_plant(setup.plant, setup.hydraulics).small_signal


@pytest.mark.parametrize("delay_s", [0.0, 0.0015])
@pytest.mark.parametrize("inner", [True, False])
def test_stability_models_give_the_loop_gain(delay_s, inner):
    """The state-space plant (delay line) and controller (exported coefficients) reproduce the sampled
    loop's gain of linear.loop, an independent frequency-domain route: to 1e-8 relative (both exact; the
    difference is rounding in two matrix exponentials and the solves)."""
    setup, ss = _paper(delay_s)
    h = setup.config.simulation.control_period
    w = np.geomspace(0.5, 0.99 * np.pi / h, 60)
    ref = linear_channels(ss, setup.preset, setup.current_per_metre, h, w, inner_band=inner, delay=delay_s)
    plant = stability.plant_model(ss, h, delay_s).response(w, h)
    error, pressure = stability.controller_model(setup.preset, h, inner)
    assert pressure is None  # the paper preset has no DPF
    mine = setup.current_per_metre * error.response(w, h)[0, 0] * plant[0, 0]
    assert np.max(np.abs(mine / ref["open_loop_direct"] - 1.0)) < 1e-8


def test_stability_with_a_dpf_gives_the_loop_gain():
    sets = (Setting("control.presets.paper.dpf.k_dpf_m_per_pa", 2e-9, "test"),
            Setting("control.presets.paper.dpf.tau_s", 0.02, "test"))
    setup = load_setup(None, None, "paper", sets)
    ss = linear_plant(setup.plant, setup.hydraulics).small_signal
    h = setup.config.simulation.control_period
    w = np.geomspace(0.5, 3000.0, 40)
    ref = linear_channels(ss, setup.preset, setup.current_per_metre, h, w, inner_band=True)["open_loop_direct"]
    g = stability.plant_model(ss, h, 0.0).response(w, h)
    error, pressure = stability.controller_model(setup.preset, h, True)
    mine = setup.current_per_metre * (error.response(w, h)[0, 0] * g[0, 0] + pressure.response(w, h)[0, 0] * g[1, 0])
    assert np.max(np.abs(mine / ref - 1.0)) < 1e-8


def test_stability_tells_stable_from_unstable():
    """The paper preset is stable; raising K_p until the small-signal gain margin (11 dB at f_K K_p, the
    inner band) is used up makes the inner-band loop unstable while the outer (K_p) one, 3.5 dB higher in
    margin, still holds: 11 dB is a factor 3.5, so K_p = 4 (3.9x) is past it."""
    setup, ss = _paper()
    h = setup.config.simulation.control_period
    nominal = stability.sampled_loop_stability(ss, setup.preset, setup.current_per_metre, h, 0.0)
    assert nominal.stable and nominal.radius < 1.0
    hot = dataclasses.replace(setup.preset, pid=dataclasses.replace(setup.preset.pid, k_p=4.0))
    s = stability.sampled_loop_stability(ss, hot, setup.current_per_metre, h, 0.0)
    assert s.radius_inner > 1.0 and not s.stable


def _control():
    return dict(load_config(None).control)


def test_space_groups_and_bounds():
    space = build_space(_control(), "paper", ["notch", "pid", "feedforward"])
    names = [f.name.removeprefix("control.presets.paper.") for f in space.free]
    assert names[:4] == ["notch.0.omega_n_rad_s", "notch.0.zeta_n", "notch.0.omega_d_rad_s", "notch.0.zeta_d"]
    assert len(names) == 8 + 4 + 1 and names[-1] == "feedforward.k_f_s"
    kp = next(f for f in space.free if f.name.endswith("pid.k_p"))
    assert (kp.lower, kp.upper, kp.start, kp.log) == (0.2, 5.0, 1.032, True)
    assert kp.value(kp.unit_of(1.032)) == pytest.approx(1.032, rel=1e-12)
    np.testing.assert_allclose(space.values(space.start_unit), [f.start for f in space.free], rtol=1e-12)


@pytest.mark.parametrize("free, bounds, fragment", [
    (["pid.k_q"], [], "pid.k_q"),
    (["hydraulics.bulk_modulus_pa"], [], "expected a parameter of the tuned preset"),
    (["pid.k_p"], ["pid.k_p=0.1:2"], "inside the plausible 0.2 .. 5"),
    (["pid.k_p"], ["pid.k_p=2:1"], "LO < HI"),
    (["pid.k_p"], ["pid.k_d_s=0:0.01"], "not free"),
    (["dpf"], [], "--add-dpf"),
])
def test_space_refuses(free, bounds, fragment):
    with pytest.raises(InputError, match=fragment.replace(".", r"\.").replace("(", r"\(")):
        build_space(_control(), "paper", free, bounds)


def test_added_structure_starts_neutral():
    """An added notch (zeros = poles) and an added DPF of zero gain leave the start's response as it was
    (the notch to rounding), so the search starts from the start preset's design."""
    space = build_space(_control(), "paper", ["pid.k_p"], add_notch=[None], add_dpf=True)
    problem = Problem(None, None, "paper", (), space, (), DEFAULT_FREQUENCIES, 0.5)
    grown = candidate_preset(problem, space.settings(space.start_unit))
    assert len(grown.notch) == 3 and grown.dpf is not None and grown.dpf.k_dpf_m_per_pa == 0.0
    w = np.geomspace(1.0, 3000.0, 50)
    a = build_controller(load_setup(None, None, "paper").preset, dt=1e-3).linear_response(w, inner_band=True)
    b = build_controller(grown, dt=1e-3).linear_response(w, inner_band=True)
    np.testing.assert_allclose(b.error, a.error, rtol=1e-9)
    assert np.all(b.load_pressure == 0.0)


def test_objective_is_the_balanced_spec_check_and_ranks_infeasible_below():
    """At the start the objective is the specification score of robust's balanced route (the check of
    the same loop by another caller), and a candidate that breaks the stability requirements scores
    below -PENALTY, under every feasible one."""
    spec = read_spec(TIGHT)
    space = build_space(_control(), "paper", ["pid.k_p"])
    problem = Problem(None, None, "paper", (), space, (spec,), DEFAULT_FREQUENCIES, 0.5)
    start = assess(problem, space.start_unit)
    ref = evaluate_balanced(StudyBase(None, None, "paper", (), DEFAULT_FREQUENCIES, 0.5, spec), ())
    assert start.feasible and start.objective == pytest.approx(ref.figures["spec_score"], abs=1e-9)
    hot = assess(problem, np.array([1.0]))  # K_p = 5: unstable inside the band
    assert not hot.feasible and hot.objective < -PENALTY
    assert hot.plants[0].pole_radius > 1.0


def test_overlay_loads_as_the_tuned_preset(tmp_path):
    """The overlay's new preset is the candidate's preset (the same numbers through the configuration
    loader), it is the configuration's preset, and the start preset stays Table 5's."""
    space = build_space(_control(), "paper", ["pid.k_p", "notch.1.zeta_n"], add_notch=[88.0])
    setup = load_setup(None, None, "paper")
    problem = Problem(None, None, "paper", (), space, (), DEFAULT_FREQUENCIES, 0.5)
    values = np.array([1.7, 0.07, 88.0, 0.2, 90.0, 0.5])[: len(space.free)]
    path = tmp_path / "tuned.toml"
    path.write_text(record.overlay_text(problem, setup, "paper-tuned", values, ["a header"]))
    loaded = load_setup(None, str(path))
    want = candidate_preset(problem, space.settings_of(values))
    assert loaded.preset.name == "paper-tuned"
    assert dataclasses.replace(loaded.preset, name="x", description="") == dataclasses.replace(want, name="x",
                                                                                                description="")
    assert load_setup(None, str(path), "paper").preset == setup.preset
    assert path.read_text().startswith("# a header\n")


def test_overlay_carries_the_start_runs_values(tmp_path):
    sets = (Setting("hydraulics.supply_pressure_pa", 22e6, "--set"),)
    setup = load_setup(None, None, "paper", sets)
    space = build_space(_control(), "paper", ["pid.k_p"])
    problem = Problem(None, None, "paper", sets, space, (), DEFAULT_FREQUENCIES, 0.5)
    path = tmp_path / "tuned.toml"
    path.write_text(record.overlay_text(problem, setup, "paper-tuned", [1.5], []))
    loaded = load_setup(None, str(path))
    assert loaded.hydraulics.supply_pressure == 22e6 and loaded.preset.pid.k_p == 1.5


def test_crossing_bounds_are_refused(tmp_path):
    """Bounds that cross between points (each point fine on its own) are caught when the file is read."""
    bad = tmp_path / "crossing.toml"
    bad.write_text('[spec]\nname = "x"\nchannel = "x_l1"\namplitude_tol_db = 3.0\n'
                   "[[point]]\nomega_rad_s = 2.0\namplitude_min_db = -1.0\n"
                   "[[point]]\nomega_rad_s = 5.0\namplitude_max_db = 1.0\n"
                   "[[point]]\nomega_rad_s = 10.0\namplitude_min_db = 3.0\namplitude_max_db = 4.0\n")
    with pytest.raises(InputError, match="below amplitude_max_db"):
        read_spec(bad)


@pytest.mark.parametrize("extra, fragment", [
    (("--free", "pid.k_q"), "pid.k_q"),
    (("--free", "pid.k_p", "--bound", "pid.k_p=0.1:2"), "plausible"),
    (("--samples", "8"), "--tolerances"),
    (("--quantile", "1.5", "--tolerances", str(resources.default_config().parent / "tolerances" / "paper_actuator.toml")),
     "0 < Q < 1"),
    (("--amplitude-deg", "30"), "--amplitude-deg"),
    (("--popsize", "1"), "--popsize"),
    (("--name", "three-notch"), "--name"),
    (("--name", "a b"), "--name"),
])
def test_cli_bad_input(tmp_path, extra, fragment):
    r = run_gimbal("tune", "--spec", TIGHT, *extra, "--out", tmp_path / "out", cwd=tmp_path)
    assert_bad_input(r, fragment)
    assert not (tmp_path / "out").exists()


def test_cli_crossing_spec(tmp_path):
    """Each point is fine alone; the upper phase bound interpolated between 2 and 30 rad/s (13.6 deg at 20)
    lies under the lower one given at 20 rad/s (20 deg)."""
    bad = tmp_path / "crossing.toml"
    bad.write_text('[spec]\nname = "x"\nchannel = "x_l1"\nphase_tol_deg = 10.0\n'
                   "[[point]]\nomega_rad_s = 2.0\nphase_min_deg = -10.0\nphase_max_deg = 10.0\n"
                   "[[point]]\nomega_rad_s = 20.0\nphase_min_deg = 20.0\n"
                   "[[point]]\nomega_rad_s = 30.0\nphase_max_deg = 15.0\n")
    assert_bad_input(run_gimbal("tune", "--spec", bad, "--out", tmp_path / "out"), "crossing.toml", "below")
    assert not (tmp_path / "out").exists()


def test_cli_small_run_writes_a_loadable_verified_overlay(tmp_path):
    """A tiny run end to end (one free value, a 4-point grid, two persistent worker processes): the folder
    holds the overlay, the record, the figure and the report; the record's counts add up; the overlay loads as
    the configuration's preset with the tuned value; the exit code follows the simulated check."""
    import json

    out = tmp_path / "tune"
    r = run_gimbal("tune", "--spec", PLAIN, "--free", "feedforward", "--frequencies", "2,3.14159,15.70796,60",
                   "--generations", "1", "--popsize", "3", "--polish", "4", "--workers", "2", "--out", out)
    assert r.returncode in (0, 1), r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["bode.png", "report.md", "tune.json", "tuned.toml"]
    doc = json.loads((out / "tune.json").read_text())
    s = doc["search"]
    assert s["evaluations"] == s["evaluations_de"] + s["evaluations_polish"] + s["evaluations_robust"] and s["evaluations_de"] >= 3
    tuned = doc["parameters"][0]["tuned"]
    assert doc["parameters"][0]["name"] == "control.presets.paper.feedforward.k_f_s" and 0.0 <= tuned <= 0.1
    loaded = load_setup(None, str(out / "tuned.toml"))
    assert loaded.preset.name == "paper-tuned" and loaded.preset.feedforward.k_f_s == tuned
    assert record.file_hash(out / "tuned.toml") == doc["files"]["overlay_sha256"]
    passed = doc["verification"]["tuned"]["plants"][0]["passed"]["paper actuator, illustrative"]
    assert r.returncode == (0 if passed and doc["linearized"]["tuned"]["feasible"] else 1)
    assert "verified by simulated sweeps, tuned" in (out / "tuned.toml").read_text()
