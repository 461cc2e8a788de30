"""The combined controller closing the rod loop on the plant (paper Sec. 3, Table 5, Fig. 14)."""

import dataclasses

import numpy as np
import pytest
from sims import run_one

from engine_gimbal.control import select_preset
from engine_gimbal.resources import model_path
from engine_gimbal.sim.frequency.sweep import SweepJob, resolve, run_sweep
from engine_gimbal.sim.plant.setup import current_per_metre
from engine_gimbal.sim.timedomain.sources import rod_step
from engine_gimbal.sim.timedomain.supply import startup_ramp

MODEL_6TH = str(model_path(6))

H = 1e-3  # control cycle, Table 1


def _step(engine, setup, spec, supply=None, duration=3.5):
    x_c = setup.plant.arm * np.sin(np.radians(1.0))  # 1 degree through the real geometry
    return run_one(engine, setup, duration, controller=spec, command=rod_step(x_c), supply=supply).series, x_c


@pytest.mark.slow  # 3.5 s simulated
def test_paper_step_settles_and_integrates_out_the_error(setup6, engine):
    spec = select_preset(setup6.config.control, "paper")
    ts, x_c = _step(engine, setup6, spec)
    x = ts["x_p"][:, 0]
    outside = np.nonzero(np.abs(x - x_c) > 0.02 * x_c)[0]
    assert ts.time[outside[-1] + 1] < 1.0  # into the 2 % band within 1 s
    assert np.ptp(x[ts.time > 2.5]) < 0.002 * x_c  # no sustained oscillation
    assert abs(x[np.searchsorted(ts.time, 3.0)] - x_c) < 0.005 * x_c  # error after 3 s below 0.5 %


@pytest.mark.slow  # two 2 s runs
def test_supply_ramp_does_not_wind_up_the_integral(setup6, engine):
    """1 deg step at t = 0 while the supply ramps from the 0.5 MPa reservoir to 24 MPa over 0.5 s: the Eq. 23 gate keeps the
    overshoot within 1 percentage point of the same run without integrator."""
    spec = select_preset(setup6.config.control, "paper")
    ramp = startup_ramp(setup6.hydraulics.return_pressure, setup6.hydraulics.supply_pressure, 0.5)
    with_i, x_c = _step(engine, setup6, spec, ramp, 2.0)
    no_i = dataclasses.replace(spec, pid=dataclasses.replace(spec.pid, k_i_per_s=0.0))
    without_i, _ = _step(engine, setup6, no_i, ramp, 2.0)
    over_with = with_i["x_p"][:, 0].max() / x_c - 1.0
    over_without = without_i["x_p"][:, 0].max() / x_c - 1.0
    assert over_with <= over_without + 0.01
    gate = with_i["control/gate_supply"][:, 0]
    p_s = with_i["p_supply"][:, 0]
    assert np.all(gate[p_s <= 0.9 * 24e6] == 0) and np.all(gate[p_s > 0.9 * 24e6] == 1)  # Eq. 23 acting


@pytest.fixture(scope="module")
def fig14_sweeps(engine):
    """The 2 rad/s reference level and the resonance band; no current-injection twin (not needed)."""
    f = (2.0, 60.0, 67.0, 70.0, 80.0, 85.0, 90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 145.0, 150.0, 160.0, 170.0)
    return {p: run_sweep(resolve(SweepJob(MODEL_6TH, None, p, f, 0.5, direct=False)), engine=engine)
            for p in ("uncompensated", "paper")}


@pytest.mark.slow
def test_uncompensated_resonance_exceeds_low_frequency_level(fig14_sweeps):
    """Fig. 14: without compensation X_L1/X_c somewhere in 60-170 rad/s rises above its 2 rad/s level."""
    a = 20 * np.log10(np.abs(fig14_sweeps["uncompensated"].responses["x_l1"]))
    assert a[1:].max() > a[0]


@pytest.mark.slow
def test_paper_preset_suppresses_the_resonances(fig14_sweeps):
    a = 20 * np.log10(np.abs(fig14_sweeps["paper"].responses["x_l1"]))
    assert a[1:].max() <= a[0] - 3.0  # at least 3 dB below the 2 rad/s level


def test_dpf_preset_damps_the_first_composite_mode(setup6, engine):
    """The dpf preset (Fig. 13) on the linearized plant: first mode damping at least doubled, and the
    nonlinear co-simulation with it settles a step."""
    from engine_gimbal.sim.linear.linearize import plant_state_space
    from engine_gimbal.sim.linear.loop import closed_loop_modes_with_dpf

    spec = select_preset(setup6.config.control, "dpf")
    ss = plant_state_space(setup6.plant, setup6.hydraulics)
    k_i = current_per_metre(setup6.hydraulics, spec.open_loop_gain_rad_s)
    plain = closed_loop_modes_with_dpf(ss, k_i, 0.0, spec.dpf.tau_s)
    fed = closed_loop_modes_with_dpf(ss, k_i, spec.dpf.k_dpf_m_per_pa, spec.dpf.tau_s)
    assert fed is not None
    first = lambda ms: min((m for m in ms if 55 < m.omega_rad_s < 80), key=lambda m: m.omega_rad_s)  # noqa: E731
    assert first(fed).zeta >= 2 * first(plain).zeta
    ts, x_c = _step(engine, setup6, spec, duration=1.5)
    x = ts["x_p"][:, 0]
    assert np.ptp(x[ts.time > 1.0]) < 0.002 * x_c  # settled, no sustained oscillation
