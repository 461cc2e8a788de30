"""Co-simulation of MuJoCo, the hydraulic ODE and a proportional rod loop (on the engine the suite runs:
pytest --engine, default compiled)."""

import numpy as np
import pytest
from sims import H, proportional, run_one

from engine_gimbal.control import ProportionalController
from engine_gimbal.sim.plant.setup import current_per_metre
from engine_gimbal.sim.timedomain.batch import instance_of, run_instances
from engine_gimbal.sim.timedomain.cosim import CoSimulation, CycleRecorder
from engine_gimbal.sim.timedomain.sources import rod_sine, rod_step

DT_CONTROL = H  # Table 1


def _angle_to_rod(setup, deg):
    return setup.plant.arm * np.sin(np.radians(deg))  # rod travel for a gimbal angle, real geometry


def _run(engine, setup, seconds, command, **values):
    return run_one(engine, setup, seconds, controller=proportional(15.0), command=command, **values)


@pytest.mark.slow  # 10 s simulated
def test_rest_with_closed_loop(setup6, engine):
    """K_o = 15 rad/s, zero command, 10 s: the engine stays put, no fault (MuJoCo's warnings included),
    pressures near half supply."""
    run = _run(engine, setup6, 10.0, None)
    ts = run.series
    assert np.max(np.abs(ts["gimbal_angle"] - ts["gimbal_angle"][0])) < 1e-4  # rad, acceptance
    assert not run.faults
    h = setup6.hydraulics
    half = 0.5 * (h.supply_pressure + h.return_pressure)
    for p in ("p_a", "p_b"):
        # within 1 % of supply of the mid pressure: the clearance leakage defines it, external leakage shifts it slightly
        assert abs(ts[p][-1, 0] - half) < 0.01 * h.supply_pressure


def test_step_settles(setup6, engine):
    """A 1 degree command step settles into a 2 % band within 1 s, with no sustained oscillation."""
    x_c = _angle_to_rod(setup6, 1.0)
    ts = _run(engine, setup6, 2.0, rod_step(x_c)).series
    x = ts["x_p"][:, 0]
    outside = np.nonzero(np.abs(x - x_c) > 0.02 * x_c)[0]
    settle = ts.time[outside[-1] + 1] if len(outside) else 0.0
    assert settle < 1.0
    tail = x[ts.time > 1.5]
    assert np.ptp(tail) < 0.002 * x_c  # last 0.5 s: no oscillation above 0.2 % of the step


def test_runs_are_bit_identical(setup6, engine):
    cmd = rod_sine(_angle_to_rod(setup6, 0.5), 30.0)
    a = _run(engine, setup6, 0.5, cmd).series
    b = _run(engine, setup6, 0.5, cmd).series
    for k in a.signals:
        assert np.array_equal(a[k], b[k], equal_nan=True), k  # unconfigured gates are NaN


def test_substeps_follow_the_configured_periods(setup6):
    """Physics steps per control cycle: the control period over the configuration's physics step."""
    sim = CoSimulation(setup6.plant, setup6.hydraulics, ProportionalController(1.0, dt=DT_CONTROL),
                       current_per_metre(setup6.hydraulics, 15.0), DT_CONTROL, lambda t: np.zeros(1))
    settings = setup6.config.simulation
    assert sim.substeps == 10  # 1 ms control period over 1e-4 s physics steps
    assert sim.substeps * settings.physics_step == pytest.approx(settings.control_period, rel=1e-12)


def test_replicas_take_the_configured_step_without_an_attach_conflict(tmp_path, monkeypatch):
    """A physics step other than the MJCF's reaches every copy of a replicated model, and MuJoCo has no
    attach conflict to warn about (it would also write MUJOCO_LOG.TXT into the working folder)."""
    import warnings

    from engine_gimbal.sim.config import Setting
    from engine_gimbal.sim.plant.setup import load_setup

    monkeypatch.chdir(tmp_path)
    setup = load_setup(sets=(Setting("simulation.physics_step_s", 5e-5, "--set"),))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plant = setup.replicated(3)
    assert plant.model.opt.timestep == 5e-5
    assert list(tmp_path.iterdir()) == []


def test_cycle_recorder_refuses_per_step_recording(setup6):
    sim = CoSimulation(setup6.plant, setup6.hydraulics, ProportionalController(1.0, dt=DT_CONTROL),
                       current_per_metre(setup6.hydraulics, 15.0), DT_CONTROL, lambda t: np.zeros(1))
    assert not CycleRecorder.per_step
    with pytest.raises(NotImplementedError, match="per cycle only"):
        CycleRecorder().step(sim, setup6.hydraulics.supply_pressure)


def test_lockstep_equals_single_runs(setup6, engine):
    """Three engines in one batch, each with its own command, equal three single runs bit for bit."""
    amps = np.array([0.2, 0.5, 1.0])
    xr = setup6.plant.arm * np.sin(np.radians(amps))
    insts = [instance_of(setup6, 400, controller=proportional(15.0), limits=None, delay_s=0.0,
                         command=rod_sine(x, 20.0)) for x in xr]
    together = run_instances(insts, DT_CONTROL, engine, workers=1)
    for k in range(3):
        one = _run(engine, setup6, 0.4, rod_sine(xr[k], 20.0)).series
        for name in ("x_p", "x_l1", "p_a", "p_b", "current"):
            assert np.array_equal(together[k].series[name], one[name]), (k, name)


def _orifice(k_v, opening, dp, p_tr):
    """The metering edge's regularised turbulent orifice law, written out again for the balance."""
    return k_v * opening * dp / (dp * dp + p_tr * p_tr) ** 0.25


def test_oil_mass_balance_is_independent_and_closes(setup6, engine):
    """2 deg, 20 rad/s sine, every physics step recorded.  Oil mass in each chamber from its volume
    (dead volume plus A_p times the stroke side, at MuJoCo's rod position) and a pressure-dependent
    density rho = rho_0 exp((p - P_T) / beta) -- the law under which dp/dt = beta / V (Q - dV/dt) is
    mass conservation -- against the oil carried in by the flows, recomputed from the orifice law,
    the edge clearances and the leakages.  Closes to 1e-6 of the throughput in each chamber: the
    per-step mismatch is second order in dp / beta (~1e-5 per step here)."""
    h = setup6.hydraulics
    x_c = _angle_to_rod(setup6, 2.0)
    ts = _run(engine, setup6, 2.0, rod_sine(x_c, 20.0), record_steps=True).steps
    dt = setup6.config.simulation.physics_step
    x = ts["x_p"][:, 0]
    spool, p_a, p_b, p_s = (ts[k][:, 0] for k in ("spool", "p_a", "p_b", "p_supply"))
    assert min(p_a.min(), p_b.min()) > h.cavitation_floor  # the floor (which would add oil) never acts
    area, swept = h.piston_area, h.piston_area * h.half_stroke
    volume = {"a": h.dead_volume + swept + area * x, "b": h.dead_volume + swept - area * x}
    rho = {ch: 850.0 * np.exp((p - h.return_pressure) / h.bulk_modulus) for ch, p in (("a", p_a), ("b", p_b))}
    # the flows of step k -> k+1: the spool after its update, the pressures at the start of the step
    s1, pa0, pb0, ps1 = spool[1:], p_a[:-1], p_b[:-1], p_s[1:]
    k_v, p_tr, g, p_t = h.orifice_coefficient, h.transition_pressure, h.edge_leakage, h.return_pressure
    fwd = s1 >= 0
    metered_a = np.where(fwd, _orifice(k_v, s1, ps1 - pa0, p_tr), _orifice(k_v, s1, pa0 - p_t, p_tr))
    metered_b = np.where(fwd, -_orifice(k_v, s1, pb0 - p_t, p_tr), -_orifice(k_v, s1, ps1 - pb0, p_tr))
    cross = h.internal_leakage * (pa0 - pb0)
    inflow = {"a": metered_a + g * (ps1 - pa0) - g * (pa0 - p_t) - cross - h.external_leakage * pa0,
              "b": metered_b + g * (ps1 - pb0) - g * (pb0 - p_t) + cross - h.external_leakage * pb0}
    for ch in ("a", "b"):
        mass = rho[ch] * volume[ch]
        carried = np.sum(rho[ch][:-1] * inflow[ch] * dt)
        throughput = np.sum(rho[ch][:-1] * np.abs(inflow[ch]) * dt)
        gained = mass[-1] - mass[0]
        assert abs(gained - carried) <= 1e-6 * throughput, (ch, (gained - carried) / throughput)
        assert throughput > 0.1 * rho[ch][0] * area * x_c  # a real flow went through (the stroke's oil)
