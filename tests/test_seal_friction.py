"""Seal friction: the Stribeck curve, its slope, and its linearly implicit integration in the co-simulation."""

import dataclasses

import numpy as np
import pytest
from sims import proportional, run_one

from engine_gimbal.control import ProportionalController
from engine_gimbal.hydraulics.actuator import seal_friction
from engine_gimbal.hydraulics.params import HydraulicParamsError
from engine_gimbal.sim.plant.setup import current_per_metre
from engine_gimbal.sim.timedomain.cosim import CoSimulation, CycleRecorder
from engine_gimbal.sim.timedomain.sources import rod_sine

DT_CONTROL = 1e-3  # Table 1


def _stribeck(setup, **changes):
    return dataclasses.replace(setup.hydraulics, **changes)


def test_slope_is_the_derivative_of_the_curve(setup6):
    """dF_f/dv against a centred difference, across creep, Stribeck drop and sliding (relative 1e-5:
    the difference's truncation error at a step of 1e-4 of the local velocity scale)."""
    hyd = _stribeck(setup6, coulomb_friction=800.0, breakaway_ratio=1.6)
    for v in (-0.05, -4e-3, -1e-3, 0.0, 3e-4, 2e-3, 6e-3, 0.08):
        step = 1e-4 * max(abs(v), hyd.coulomb_velocity)
        numeric = (seal_friction(v + step, hyd)[0] - seal_friction(v - step, hyd)[0]) / (2 * step)
        f, slope = seal_friction(v, hyd)
        assert slope == pytest.approx(numeric, rel=1e-5, abs=1e-6 * hyd.coulomb_friction / hyd.coulomb_velocity), v


def test_curve_breaks_loose_at_r_s_f_c_and_slides_at_f_c(setup6):
    """Odd in v; near v_c it reaches close to F_s = r_s F_c (the tanh is not yet 1 there, the Stribeck
    term not yet decayed); far above v_s it is F_c."""
    hyd = _stribeck(setup6, coulomb_friction=800.0, breakaway_ratio=1.6, coulomb_velocity=1e-4,
                    stribeck_velocity=5e-3)
    v = np.linspace(-0.1, 0.1, 20001)
    f, _ = seal_friction(v, hyd)
    assert np.allclose(f, -f[::-1])
    assert np.max(f) == pytest.approx(1.6 * 800.0, rel=0.02)  # v_c / v_s = 0.02: the peak within 2 % of F_s
    assert seal_friction(0.1, hyd)[0] == pytest.approx(800.0, rel=1e-9)  # exp(-400) and tanh(1000): gone, 1


def test_breakaway_below_sliding_is_refused(setup6):
    with pytest.raises(HydraulicParamsError, match="breakaway_ratio"):
        _stribeck(setup6, breakaway_ratio=0.9)


def _sine_run(engine, setup, hyd, omega, seconds, amplitude_m=1e-3, k_o=15.0):
    """(faults, series) of a rod-position sine with the proportional loop of gain k_o."""
    run = run_one(engine, setup, seconds, hydraulics=hyd, controller=proportional(k_o),
                  command=rod_sine(amplitude_m, omega))
    return run.faults, run.series


def _fundamental(ts, name, omega, periods):
    """Complex amplitude of a signal at omega over its last whole `periods`."""
    t = ts.time
    keep = t >= t[-1] - periods * 2 * np.pi / omega
    x = ts[name][keep, 0]
    return 2 * np.mean((x - x.mean()) * np.exp(-1j * omega * t[keep]))


class _DampingSpy(CycleRecorder):
    """Records the rod joint's damping MuJoCo integrates (the model's plus the friction's slope)."""

    def start(self, sim, cycles):
        super().start(sim, cycles)
        self.damping = []

    def cycle(self, sim):
        super().cycle(sim)
        self.damping.append(float(sim.plant.model.dof_damping[sim._rod_v[0]]))


def test_implicit_slope_never_accumulates(setup6):
    """During a run the rod damping is the model's plus one step's friction slope, at most
    r_s F_c / v_c (plus the Stribeck term's slope, which is negative near rest); after the run it is the
    model's again: a slope that piled up cycle after cycle would stiffen the rod without bound.  (The
    numpy loop's own model, spied on; the kernel writes the same sum, and the equality tests hold it to
    the numpy loop's results.)"""
    hyd = _stribeck(setup6, coulomb_friction=500.0)
    model_damping = float(setup6.plant.model.dof_damping[setup6.plant.engines[0].rod_dof])
    ctl = ProportionalController(1.0, dt=DT_CONTROL, n_instances=1)
    sim = CoSimulation(setup6.plant, hyd, ctl, current_per_metre(hyd, 15.0), DT_CONTROL,
                       lambda t: np.full(1, 1e-3 * np.sin(40.0 * t)))
    spy = _DampingSpy()
    sim.run(0.3, spy)
    bound = model_damping + hyd.breakaway_ratio * hyd.coulomb_friction / hyd.coulomb_velocity
    assert max(spy.damping) <= bound * (1 + 1e-12)
    assert float(setup6.plant.model.dof_damping[setup6.plant.engines[0].rod_dof]) == model_damping


def test_friction_leaves_the_structures_response_to_the_rod_alone(setup6, engine):
    """The structure is linear and the seal friction acts on the rod joint only, so in the steady state
    the fundamental of X_L1 over that of X_p does not depend on the friction, however much the friction
    distorts X_p.  At 67 rad/s (the composite mode, where X_p is small and the friction matters most)
    with 0 and 500 N: within 0.3 dB and 2 deg (what 1.5 s of settling leaves of the 0.4 s ring-down)."""
    omega = 67.0
    ratios = []
    for f_c in (0.0, 500.0):
        _, ts = _sine_run(engine, setup6, _stribeck(setup6, coulomb_friction=f_c), omega, 1.6)
        ratios.append(_fundamental(ts, "x_l1", omega, 10) / _fundamental(ts, "x_p", omega, 10))
    gain_db = 20 * np.log10(abs(ratios[1] / ratios[0]))
    phase_deg = np.degrees(np.angle(ratios[1] / ratios[0]))
    assert abs(gain_db) < 0.3 and abs(phase_deg) < 2.0, (gain_db, phase_deg)


def test_kilonewtons_of_friction_stay_stable(setup6, engine):
    """5 kN of Coulomb friction with a 1.5 breakaway ratio and v_c = 0.1 mm/s (a slope of 7.5e7 N s/m,
    explicitly unstable on the 14 kg rod at 1e-4 s by a factor of 270) runs without a fault and
    sticks the rod under a command too small to break it loose."""
    hyd = _stribeck(setup6, coulomb_friction=5000.0, breakaway_ratio=1.5, coulomb_velocity=1e-4)
    faults, ts = _sine_run(engine, setup6, hyd, 10.0, 0.5, amplitude_m=2e-5, k_o=5.0)
    assert not faults
    assert np.isfinite(ts["x_p"]).all()
    assert np.max(np.abs(ts["rod_velocity"])) < 5 * hyd.coulomb_velocity  # creeping at most
