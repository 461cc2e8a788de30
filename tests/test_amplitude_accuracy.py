"""Issue 18's acceptance of the `linearized` source (harmonic balance at the sweep's amplitude) against
the simulated sweep: x_p and x_l1 over the default 2-160 rad/s grid, the `paper` preset, friction as
configured, swept at 0.1, 0.5 and 2 deg in one run.

* 0.1 deg within 0.5 dB / 3 deg at every frequency;
* 0.5 deg (the default sweep) within the goal 1.5 dB / 5 deg (the acceptance is 2 dB / 6 deg), while the
  small-signal curve misses by more than 3 dB there (so the test tells the two apart);
* 2 deg: the worst error in dB and in deg each no larger than the best single fixed proportional gain's
  (frequency.accuracy.best_fixed_gain).
And the valve's two-input linearization against the first harmonic of the co-simulation's own valve
flow, the spool-to-load-pressure phase taken from the simulated loop.  One sweep of 60 instances and
three 2 s runs: slow.
"""

import numpy as np
import pytest

from engine_gimbal.hydraulics.describing import valve
from engine_gimbal.hydraulics.valve import chamber_valve_flows
from engine_gimbal.sim.frequency.accuracy import best_fixed_gain, worst_error
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES, SweepJob, resolve, run_sweep
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.plant.setup import load_setup
from engine_gimbal.sim.timedomain.scenarios import Scenario, run_scenario

CHANNELS = ("x_p", "x_l1")
AMPLITUDES_DEG = (0.1, 0.5, 2.0)


@pytest.fixture(scope="module")
def family():
    ctx = resolve(SweepJob(None, None, "paper", DEFAULT_FREQUENCIES, AMPLITUDES_DEG, direct=False))
    result = run_sweep(ctx)
    assert np.all(result.ok)
    return ctx, result


def _curves(result, amplitude_deg):
    keep = np.isclose(result.amplitude_deg, amplitude_deg)
    pick = (lambda d: {ch: d[ch][keep] for ch in CHANNELS})
    return result.omega_rad_s[keep], pick(result.responses), pick(result.linearized), pick(result.small_signal)


@pytest.mark.slow  # a 60-instance sweep (about a minute)
def test_linearized_within_half_a_db_at_a_tenth_of_a_degree(family):
    omega, sim, lin, _ = _curves(family[1], 0.1)
    e = worst_error(omega, lin, sim)
    assert e.db <= 0.5 and e.deg <= 3.0, e


@pytest.mark.slow  # shares the sweep
def test_linearized_within_the_goal_at_the_default_half_degree(family):
    omega, sim, lin, small = _curves(family[1], 0.5)
    e = worst_error(omega, lin, sim)
    assert e.db <= 1.5 and e.deg <= 5.0, e
    assert worst_error(omega, small, sim).db > 3.0  # the small signal does miss: the amplitude matters here


@pytest.mark.slow  # shares the sweep
def test_linearized_no_worse_than_the_best_fixed_gain_at_two_degrees(family):
    ctx, result = family
    omega, sim, lin, _ = _curves(result, 2.0)
    setup = ctx.setup
    fixed = best_fixed_gain(ctx.plant, setup.preset, setup.current_per_metre, ctx.control_period, omega, sim,
                            setup.config.control_delay, CHANNELS)
    e = worst_error(omega, lin, sim)
    assert e.db <= fixed.error.db and e.deg <= fixed.error.deg, (e, fixed)


@pytest.mark.slow  # three 2 s co-simulations
@pytest.mark.parametrize("omega", [30.0, 90.0, 140.0])  # spool at its stops, ~20 MPa of load pressure, small
def test_valve_linearization_against_the_simulated_valve_flow(omega):
    """At 2 deg the recorded spool and chamber pressures give the valve's load flow through its own law;
    K_q X_1 - K_c P_1 from `valve` at the recorded first harmonics X_1, P_1 (their phase from the loop)
    must give that flow's first harmonic within 5 %: the waveforms are not pure sines (the spool clips
    at 30 rad/s, the pressures carry harmonics and a mean shift of ~0.1 MPa), which the describing
    function leaves out.  The null-point coefficients miss by more than twice that wherever the amplitude
    matters (23 % and 87 % at 30 and 90 rad/s)."""
    setup = load_setup()
    h = setup.hydraulics
    plant = linear_plant(setup.plant, h)
    ts = run_scenario(setup, Scenario("sine", 2.0, 2.0, omega)).series
    keep = ts.time >= ts.time[-1] - 4 * 2 * np.pi / omega  # the last four periods
    t = ts.time[keep]
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])

    def phasor(y):
        c, *_ = np.linalg.lstsq(basis, y, rcond=None)
        return complex(c[0] + 1j * c[1])

    spool, p_a, p_b = (ts[name][keep, 0] for name in ("spool", "p_a", "p_b"))
    q_a, q_b = chamber_valve_flows(spool, p_a, p_b, h.supply_pressure, h)
    q1, x1, p1 = phasor(0.5 * (q_a - q_b)), phasor(spool), phasor(p_a - p_b)
    g = valve(abs(x1), abs(p1), float(np.angle(p1 / x1)), h, *plant.rest_pressures)
    err = abs(g.flow_gain * x1 - g.flow_pressure * p1 - q1) / abs(q1)
    null = abs(plant.valve.flow_gain * x1 - plant.valve.flow_pressure * p1 - q1) / abs(q1)
    assert err <= 0.05, err
    if omega < 100.0:
        assert null > 2 * 0.05, null
