"""Computation delay (control.delay_s): exact in the co-simulation and in the sampled linear loop."""

import numpy as np
import pytest

from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.frequency.sweep import SweepJob, resolve, run_sweep

OMEGA = 67.0  # rad/s, the first composite mode, where the paper's notch sits


def _sweep(engine, delay_s: float, frequencies=(OMEGA,), amplitude_deg=0.005):  # small signal: 0.05 deg is 0.2 dB off at 67
    job = SweepJob(None, None, "uncompensated", frequencies, amplitude_deg, direct=True,
                   sets=(Setting("control.delay_s", delay_s, "--set"),
                         Setting("hydraulics.coulomb_friction_n", 0.0, "--set")))  # the linear loop has none
    return run_sweep(resolve(job), engine=engine)


def _phase_deg(z):
    return np.degrees(np.angle(z))


@pytest.mark.slow  # two sweeps of one frequency with the injection twin
def test_half_a_cycle_moves_the_loop_phase_by_omega_tau(engine):
    """0.5 ms of delay lags open_loop_direct at 67 rad/s by omega tau = 1.919 deg against no delay, in
    the simulation and in the sampled linear loop (within 0.05 deg: a sampled loop's aliased terms
    make the shift not exactly omega tau); with the seal friction off, which the linear loop leaves
    out, the two agree on the loop itself within 0.2 dB / 2 deg."""
    runs = {d: _sweep(engine, d) for d in (0.0, 5e-4)}
    expected = np.degrees(OMEGA * 5e-4)
    for source in ("responses", "linearized"):
        lag = _phase_deg(getattr(runs[0.0], source)["open_loop_direct"][0]
                         / getattr(runs[5e-4], source)["open_loop_direct"][0])
        assert lag == pytest.approx(expected, abs=0.05), source
    sim, lin = runs[5e-4].responses["open_loop_direct"][0], runs[5e-4].linearized["open_loop_direct"][0]
    assert abs(20 * np.log10(abs(sim / lin))) < 0.2 and abs(_phase_deg(sim / lin)) < 2.0


def test_the_linear_loop_moves_smoothly_through_a_physics_step():
    """Delays from 0.42 to 0.58 ms cross the physics step boundary at 0.5 ms; the sampled linear
    loop's phase at 67 rad/s falls by omega d tau (within 1 %: the aliased terms of a sampled loop
    make it not exactly omega tau) with second differences below 1e-5 deg (smooth to rounding)."""
    from engine_gimbal.sim.linear.loop import linear_channels
    from engine_gimbal.sim.plant.setup import load_setup

    setup = load_setup(preset="uncompensated")
    ctx = resolve(SweepJob(None, None, "uncompensated", (OMEGA,), direct=True), setup)
    delays = np.linspace(4.2e-4, 5.8e-4, 9)
    phase = np.array([_phase_deg(linear_channels(ctx.plant, setup.preset, setup.current_per_metre, 1e-3,
                                                 np.array([OMEGA]), inner_band=True, delay=d)["open_loop_direct"][0])
                      for d in delays])
    assert np.max(np.abs(np.diff(phase, 2))) < 1e-5
    assert np.diff(phase) == pytest.approx(-np.degrees(OMEGA * np.diff(delays)), rel=0.01)


@pytest.mark.slow  # nine one-frequency sweeps
def test_the_simulation_moves_smoothly_through_a_physics_step(engine):
    """The same delays in the co-simulation, where 0.5 ms is a physics-step boundary and the others
    split a step: the loop phase falls linearly with the delay (slope omega within 1 %) and no point
    steps off the line by more than 0.02 deg -- a delay rounded to whole physics steps would put
    steps of omega dt = 0.38 deg into it."""
    delays = np.linspace(4.2e-4, 5.8e-4, 9)
    phase = np.array([_phase_deg(_sweep(engine, d).responses["open_loop_direct"][0]) for d in delays])
    slope, intercept = np.polyfit(delays, phase, 1)
    assert slope == pytest.approx(-np.degrees(OMEGA), rel=0.01)
    assert np.max(np.abs(phase - (slope * delays + intercept))) < 0.02
