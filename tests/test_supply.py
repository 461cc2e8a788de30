"""Supply edge cases: start-up from the reservoir pressure, and a supply loss with and without a check valve."""

import dataclasses

import numpy as np
import pytest
from sims import run_one

from engine_gimbal.hydraulics.valve import chamber_valve_flows, supply_port_pressure
from engine_gimbal.sim.timedomain.scenarios import Scenario, run_scenario, supply_profile
from engine_gimbal.sim.timedomain.sources import rod_step
from engine_gimbal.sim.timedomain.supply import supply_loss

HINGE_MOMENT_NM = 1.0e4  # a steady hinge moment: a 1.2 MN thrust 8 mm off the gimbal axis


def test_startup_begins_at_the_reservoir_pressure(setup6, engine):
    """The pump at rest: the supply line and both chambers stand at the return pressure, not at vacuum."""
    hyd = setup6.hydraulics
    profile = supply_profile(Scenario("startup", 1.0, 1.0, 10.0), hyd)
    assert profile(0.0) == hyd.return_pressure and profile(0.5) == hyd.supply_pressure
    ts = run_one(engine, setup6, 0.001, controller=setup6.preset, supply=profile).series  # the first sample: the start
    for p in (ts["p_a"][0, 0], ts["p_b"][0, 0]):
        assert p == pytest.approx(hyd.return_pressure, rel=0.01)  # external leakage takes < 1 % off


@pytest.mark.slow  # 1 s with every physics step recorded
def test_startup_never_reaches_the_cavitation_floor(setup6, engine):
    """A 1 deg step while the supply ramps up: at every physics step both chambers stay above the
    floor (the clamp never acts), and the scenario's own count of time at the floor is zero."""
    hyd = setup6.hydraulics
    x_c = setup6.plant.arm * np.sin(np.radians(1.0))
    steps = run_one(engine, setup6, 1.0, controller=setup6.preset, command=rod_step(x_c), record_steps=True,
                    supply=supply_profile(Scenario("startup", 1.0, 1.0, 10.0), hyd)).steps
    lowest = min(steps["p_a"].min(), steps["p_b"].min())
    assert lowest > 2 * hyd.cavitation_floor, lowest
    summary = run_scenario(setup6, Scenario("startup", 1.0, 1.0, 10.0), engine=engine).series
    assert np.min(np.minimum(summary["p_a"], summary["p_b"])) > hyd.cavitation_floor


def test_the_check_valve_closes_only_against_back_flow(setup6):
    """Behind a check valve the pressure port is the supply's while oil flows in; when a chamber is
    above a collapsed supply it floats where no oil leaves it (to 1e-9 of the flow scale), and the
    valve flows are then those of a supply at that port pressure."""
    hyd = dataclasses.replace(setup6.hydraulics, supply_check_valve=1)
    spool = np.array([0.0, 0.05, -0.05, 0.05, -0.3])
    p_a = np.array([12e6, 15e6, 9e6, 20e6, 3e6])
    p_b = np.array([12e6, 9e6, 15e6, 1e6, 18e6])
    p_s = np.array([24e6, 24e6, 24e6, 5e6, 5e6])
    port = supply_port_pressure(spool, p_a, p_b, p_s, hyd)
    assert np.array_equal(port[:3], p_s[:3])  # flowing in: open
    assert np.all(port[3:] > p_s[3:]) and np.all(port[3:] <= np.maximum(p_a, p_b)[3:])
    q_a, q_b = chamber_valve_flows(spool, p_a, p_b, port, setup6.hydraulics)
    g, k_v, p_tr = hyd.edge_leakage, hyd.orifice_coefficient, hyd.transition_pressure
    # the port's outflow from first principles: the open P-edge's orifice flow and both clearances
    p_open = np.where(spool >= 0, p_a, p_b)
    dp = port - p_open
    out = k_v * np.abs(spool) * dp / (dp * dp + p_tr * p_tr) ** 0.25 + g * (2 * port - p_a - p_b)
    scale = k_v * np.abs(spool) * np.sqrt(np.abs(p_a - p_b)) + g * np.abs(p_a - p_b)
    assert np.all(np.abs(out[3:]) <= 1e-9 * scale[3:])
    with_valve = chamber_valve_flows(spool, p_a, p_b, p_s, hyd)
    assert np.allclose(with_valve[0], q_a, rtol=0, atol=1e-15) and np.allclose(with_valve[1], q_b, rtol=0, atol=1e-15)


def _loss_run(engine, setup, check_valve: int, seconds: float = 2.0):
    """Hold zero against a steady hinge moment, lose the supply (to the reservoir pressure over 50 ms at
    0.5 s) and keep commanding zero: (hydraulics, faults, series)."""
    hyd = dataclasses.replace(setup.hydraulics, supply_check_valve=check_valve)
    run = run_one(engine, setup, seconds, hydraulics=hyd, controller=setup.preset, gimbal_torque_nm=-HINGE_MOMENT_NM,
                  supply=supply_loss(hyd.supply_pressure, 0.5, hyd.return_pressure, 0.05))
    return hyd, run.faults, run.series


@pytest.mark.slow  # two 2 s runs
def test_supply_loss_with_and_without_the_check_valve(setup6, engine):
    """Without a check valve the loaded chamber empties into the dead supply line and the rod sags
    under its load (more than 20 mm in 1.5 s; oil flows back out of the port); with one, no oil flows
    back and the rod holds within what decompression and leakage allow: the loaded chamber's volume
    times its pressure drop over beta A_p, plus its worst-case leakage (2 G + C_int + C_ext) P_s / A_p
    over the time."""
    sag = {}
    for cv in (0, 1):
        hyd, faults, ts = _loss_run(engine, setup6, cv)
        assert not faults
        t, x = ts.time, ts["x_p"][:, 0]
        before = np.searchsorted(t, 0.5)
        sag[cv] = np.max(np.abs(x[before:] - x[before]))
        spool, p_a, p_b, p_s = (ts[k][:, 0] for k in ("spool", "p_a", "p_b", "p_supply"))
        port = supply_port_pressure(spool, p_a, p_b, p_s, hyd) if cv else p_s
        k_v, p_tr, g = hyd.orifice_coefficient, hyd.transition_pressure, hyd.edge_leakage
        p_open = np.where(spool >= 0, p_a, p_b)
        dp = port - p_open
        into_valve = k_v * np.abs(spool) * dp / (dp * dp + p_tr * p_tr) ** 0.25 + g * (2 * port - p_a - p_b)
        lost = t > 0.55
        if cv == 0:
            assert np.min(into_valve[lost]) < -1e-6  # back-flow into the supply line: over 0.06 L/min
        else:
            assert np.min(into_valve[lost]) > -1e-12  # none (the bisection's residual)
            volumes = hyd.chamber_volumes(x[before])
            decompression = max(v * (p[before] - hyd.return_pressure) for v, p in zip(volumes, (p_a, p_b))) / (
                hyd.bulk_modulus * hyd.piston_area)
            leak = (2 * g + hyd.internal_leakage + hyd.external_leakage) * hyd.supply_pressure / hyd.piston_area
            bound = decompression + leak * (t[-1] - 0.5)
            assert sag[1] < bound, (sag[1], bound)
    assert sag[0] > 0.02 and sag[0] > 20 * sag[1], sag
