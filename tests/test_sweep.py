"""Stepped-sine sweeps: simulated against the linearized sampled-data loop, and the sweep's own checks.

Data produced here is synthetic (made by the simulator)."""

from dataclasses import replace

import numpy as np
import pytest

from engine_gimbal.resources import model_path
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.frequency.sweep import SweepJob, default_trace_omega, resolve, run_sweep
from engine_gimbal.sim.linear.statespace import plant_modes
from engine_gimbal.sim.timedomain.batch import plan_batches

MODEL_6TH, MODEL_4TH = str(model_path(6)), str(model_path(4))

# "Small amplitude": the linear model has no Coulomb friction (its tanh is a large viscous term below
# v_c, its describing function is amplitude dependent), no gain switching (|e| stays inside the
# paper preset's e_n = 0.2 mm band at 0.005 deg = 74 um of rod travel) and no orifice square-root
# curvature (load pressure swings of a few kPa).  So the comparison runs with Coulomb friction off
# and at 0.005 deg; at the default 0.5 deg the uncompensated loop drives the load pressure near
# supply at the 67 rad/s resonance and is not linear (that is physics, see the README).
SMALL_DEG = 0.005
DB_TOL, DEG_TOL = 0.2, 2.0  # acceptance
# From one low frequency (a decade below the loop gain, where the paper preset's integrator acts)
# through every resonance: the 2 and 4 rad/s points would cost three quarters of the sweep's time.
MATCH_FREQUENCIES = (6.28, 15.0, 40.0, 60.0, 70.0, 85.0, 100.0, 130.0, 160.0)  # rad/s


@pytest.fixture(scope="module")
def linear_config(config_with):
    return config_with(("coulomb_friction_n = 100.0", "coulomb_friction_n = 0.0"))


def _db(r):
    return 20 * np.log10(np.abs(r))


def _deg(r):
    return np.degrees(np.angle(r))  # wrapped: the ratio compares phases modulo 360


@pytest.mark.slow
@pytest.mark.parametrize("model", [MODEL_6TH, MODEL_4TH], ids=["6th", "4th"])
@pytest.mark.parametrize("preset", ["uncompensated", "paper"])
def test_small_amplitude_sweep_matches_linearized(model, preset, linear_config, engine):
    res = run_sweep(resolve(SweepJob(model, str(linear_config), preset, MATCH_FREQUENCIES, SMALL_DEG)), engine=engine)
    for ch in ("x_p", "x_l1", "structural"):
        ratio = res.responses[ch] / res.linearized[ch]
        assert np.max(np.abs(_db(ratio))) < DB_TOL, (ch, np.round(_db(ratio), 3))
        assert np.max(np.abs(_deg(ratio))) < DEG_TOL, (ch, np.round(_deg(ratio), 2))


@pytest.mark.slow
def test_halving_the_physics_step_changes_little(linear_config, config_with, engine):
    """The step's error grows with frequency, so it is checked where it is largest (60-160 rad/s)."""
    half = config_with(("coulomb_friction_n = 100.0", "coulomb_friction_n = 0.0"),
                       ("physics_step_s = 1.0e-4", "physics_step_s = 0.5e-4"))
    job = SweepJob(MODEL_6TH, str(linear_config), "uncompensated", (60.0, 100.0, 160.0), SMALL_DEG)
    a, b = run_sweep(resolve(job), engine=engine), run_sweep(resolve(replace(job, config=str(half))), engine=engine)
    assert b.context.setup.plant.model.opt.timestep == 0.5e-4
    for ch in ("x_p", "x_l1", "structural"):
        ratio = a.responses[ch] / b.responses[ch]
        assert np.max(np.abs(_db(ratio))) < 0.05, ch  # acceptance: 0.05 dB
        assert np.max(np.abs(_deg(ratio))) < 0.5, ch  # and 0.5 degree


@pytest.mark.parametrize("frequencies", [pytest.param((20.0, 67.0, 100.0, 160.0), marks=pytest.mark.slow, id="acceptance"),
                                         pytest.param((100.0, 160.0), id="upper-two")])
def test_open_loop_from_eq30_equals_direct_injection(frequencies, engine):
    """Uncompensated (pure error feedback): Eq. 29-32 from X_p equals the loop gain measured at the plant input.
    The acceptance grid from crossover through the resonances (slow); the quick tier checks its upper two
    points (the injection twin's code on half the instances; 1.8 s simulated instead of 2.8 s)."""
    a = run_sweep(resolve(SweepJob(MODEL_6TH, None, "uncompensated", frequencies, 0.5, direct=True)), engine=engine)
    ratio = a.responses["open_loop"] / a.responses["open_loop_direct"]
    assert np.max(np.abs(_db(ratio))) < 0.3 and np.max(np.abs(_deg(ratio))) < 3.0  # acceptance


def test_the_injection_twin_runs_only_when_eq30_cannot_open_the_loop():
    pure = resolve(SweepJob(MODEL_6TH, None, "uncompensated", (60.0,)))
    mixed = resolve(SweepJob(MODEL_6TH, None, "paper", (60.0,)))
    asked = resolve(SweepJob(MODEL_6TH, None, "uncompensated", (60.0,), direct=True))
    assert (pure.direct, mixed.direct, asked.direct) == (False, True, True)
    assert "Eq. 29-32 opens" in pure.direct_reason and "cannot open" in mixed.direct_reason
    assert asked.direct_reason == "asked for"


def test_default_traced_instance_is_nearest_the_first_composite_resonance():
    ctx = resolve(SweepJob(MODEL_6TH, None, "uncompensated", (20.0, 60.0, 70.0, 100.0)))
    first = plant_modes(ctx.plant).composite_poles[0].omega_rad_s
    assert 60.0 < first < 70.0 and abs(np.log(70.0 / first)) < abs(np.log(first / 60.0))  # the linearized 67 rad/s
    assert default_trace_omega(ctx) == 70.0  # nearest in log omega


def test_batches_group_similar_durations():
    d = np.array([20.0, 1.0, 9.0, 10.0, 2.0, 1.5])
    groups = plan_batches(d)
    assert sorted(np.concatenate(groups).tolist()) == list(range(6))
    for g in groups:
        assert d[g].max() <= 2.0 * d[g].min()
    assert [list(g) for g in groups] == [[0, 3], [2], [4, 5, 1]]  # longest first; 9 s would stretch the first batch past 2x


@pytest.mark.parametrize("freqs, amp, what", [
    ((0.0, 10.0), 0.5, "> 0 rad/s"),
    ((-5.0,), 0.5, "> 0 rad/s"),
    ((10.0, 4000.0), 0.5, "Nyquist"),
    ((10.0,), 12.0, "half-stroke"),  # 0.845 sin 12 deg = 0.176 m > 0.1176 m
])
def test_bad_jobs(freqs, amp, what):
    with pytest.raises(InputError, match=what):
        resolve(SweepJob(MODEL_6TH, None, "uncompensated", freqs, amp))


def test_unknown_preset():
    with pytest.raises(ValueError, match="nope"):
        resolve(SweepJob(MODEL_6TH, None, "nope", (10.0,), 0.5))
