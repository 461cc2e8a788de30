"""Limit cycles predicted from the describing functions (sim.linear.limitcycle) against long simulations.

A cycle: the `paper` preset with K_p raised to 3.5 (`--set control.presets.paper.pid.k_p=3.5`, inside the
registry's plausible 0.2-5).  Its loop is stable with K_p (gain margin ~2.6 dB at 54 rad/s) but not
with the enlarged f_K K_p of Eq. 21 inside the e_n band, so a small error grows until the band's
describing function brings the loop gain down to 1: a stable cycle of error amplitude near e_n.  The
co-simulation, kicked by a 0.005 deg step, settles into it; issue 18 asks the prediction to hold within
20 % in amplitude and 10 % in frequency.  The default preset: no cycle predicted, and the same kick dies
away.  Both searches run the full default grids (48 frequencies by 40 error amplitudes), and the
simulations run seconds of model time: slow.
"""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.linear.balance import QuasiLinearLoop
from engine_gimbal.sim.linear.limitcycle import limit_cycles
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.plant.setup import load_setup
from engine_gimbal.sim.timedomain.scenarios import Scenario, run_scenario

HIGH_GAIN = (Setting.parse("control.presets.paper.pid.k_p=3.5"),)
KICK_DEG = 0.005  # the step that starts the oscillation: 74 um of rod, a third of e_n
AMPLITUDE_TOL, FREQUENCY_TOL = 0.20, 0.10  # issue 18's acceptance


def _loop(sets=()):
    setup = load_setup(None, None, None, sets)
    return setup, QuasiLinearLoop(setup, linear_plant(setup.plant, setup.hydraulics))


def _oscillation(setup, duration_s: float, window_s: float):
    """(omega rad/s, first-harmonic amplitude m, peak-to-peak m) of x_p over the run's last window_s,
    after a KICK_DEG step: the frequency that best fits a sine plus a constant (from the spectrum's peak)."""
    run = run_scenario(setup, Scenario("step", duration_s, KICK_DEG))
    assert not run.faults, run.faults
    t, x = run.series.time, run.series["x_p"][:, 0]
    keep = t >= t[-1] - window_s
    t, x = t[keep], x[keep]

    def fit(w):
        basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
        coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
        return coef, float(np.sum((basis @ coef - x) ** 2))

    y = (x - x.mean()) * np.hanning(len(x))
    n = 1 << 18
    spectrum = np.abs(np.fft.rfft(y, n))
    w0 = 2 * np.pi * np.fft.rfftfreq(n, t[1] - t[0])[np.argmax(spectrum)]
    w = minimize_scalar(lambda v: fit(v)[1], bounds=(0.95 * w0, 1.05 * w0), method="bounded").x
    coef, _ = fit(w)
    return float(w), float(np.hypot(coef[0], coef[1])), float(x.max() - x.min())


@pytest.mark.slow  # the full grid search (~1 min) and 6 s of co-simulation
def test_predicted_cycle_matches_the_simulation():
    setup, loop = _loop(HIGH_GAIN)
    cycles = limit_cycles(loop)
    stable = [c for c in cycles if c.stable]
    assert len(stable) == 1, cycles
    cycle = stable[0]
    e_n = setup.preset.pid.e_n_m
    assert e_n < cycle.error_m < 2 * e_n  # the band sets it: the loop is unstable inside, stable at K_p
    omega, amplitude, _ = _oscillation(setup, duration_s=6.0, window_s=2.0)
    # with a constant command the error's oscillation is the rod's
    assert abs(cycle.error_m / amplitude - 1.0) <= AMPLITUDE_TOL, (cycle.error_m, amplitude)
    assert abs(cycle.omega_rad_s / omega - 1.0) <= FREQUENCY_TOL, (cycle.omega_rad_s, omega)


@pytest.mark.slow  # the full grid search (~1 min) and 3 s of co-simulation
def test_no_cycle_predicted_and_none_occurs_with_the_default_preset():
    setup, loop = _loop()
    assert limit_cycles(loop) == ()
    _, _, swing = _oscillation(setup, duration_s=3.0, window_s=1.0)
    # the 74 um kick has died away to well below a micron (a cycle would hold ~e_n = 200 um)
    assert swing < 1e-6, swing
