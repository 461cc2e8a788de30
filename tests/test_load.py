"""The fired engine: follower thrust, its misalignment, the static operating point, bearing friction."""

import mujoco
import numpy as np
import pytest
from sims import proportional, run_one

from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.frequency.sweep import SweepJob, resolve, run_sweep
from engine_gimbal.sim.linear.linearize import plant_state_space
from engine_gimbal.sim.linear.statespace import plant_modes
from engine_gimbal.sim.plant.load import THRUST_ACTUATOR
from engine_gimbal.sim.plant.setup import equilibrium, load_setup
from engine_gimbal.sim.timedomain.sources import rod_sine

THRUST = 1.2e6  # N, the paper's engine


def _fired(*more):
    return load_setup(sets=(Setting("load.thrust_n", THRUST, "--set"), *(Setting(k, v, "--set") for k, v in more)))


def test_thrust_follows_the_chamber():
    """With the chamber turned on its mount, the thrust's generalized forces are those of T along the
    chamber's own axis at the throat, r x F about each hinge, computed here from MuJoCo's kinematics."""
    setup = _fired()
    m = setup.plant.model
    d = mujoco.MjData(m)
    d.qpos[m.joint("nozzle_mount").qposadr[0]] = 0.02
    d.qpos[m.joint("gimbal").qposadr[0]] = -0.01
    mujoco.mj_forward(m, d)
    site = m.site("thrust_point").id
    force = THRUST * d.site_xmat[site].reshape(3, 3)[:, 2]  # along the site's z axis, in the world
    assert np.degrees(np.arctan2(force[0], force[2])) == pytest.approx(np.degrees(0.01), abs=1e-9)  # turned by 0.02 - 0.01
    for joint in ("gimbal", "nozzle_mount"):
        j = m.joint(joint)
        arm = d.site_xpos[site] - d.xanchor[j.id]
        moment = np.cross(arm, force) @ d.xaxis[j.id]
        assert d.qfrc_actuator[j.dofadr[0]] == pytest.approx(moment, rel=1e-9, abs=1e-6), joint


def test_misalignment_is_held_by_the_rod_as_the_hand_calculation_says():
    """Mounts made rigid (stiffness x1e4), the rod holds T (e cos delta + d sin delta) / R, d the
    gimbal-to-throat distance along the axis; within 0.1 % (what the stiffened mounts still deflect)."""
    delta, e = 2e-3, 4e-3
    base = load_setup()
    stiff = [(f"model.joint.{j}.stiffness", 1e4 * base.parameters.values[f"model.joint.{j}.stiffness"])
             for j in ("nozzle_mount", "turbopump_mount")]
    setup = _fired(("load.misalignment_rad", delta), ("load.offset_m", e), *stiff)
    unfired = equilibrium(base.plant).rod_force  # the rod's own weight
    m = setup.plant.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    depth = -(d.site_xpos[m.site("thrust_point").id][2] - d.xanchor[m.joint("gimbal").id][2])
    expected = THRUST * (e * np.cos(delta) + depth * np.sin(delta)) / setup.plant.arm
    held = equilibrium(setup.plant).rod_force - unfired
    assert abs(held) == pytest.approx(expected, rel=1e-3)


def test_the_operating_point_is_an_equilibrium_and_the_run_starts_there(engine):
    """Fired with misalignment, the run starts at rest: the structure deflected as the static
    equilibrium says, the chambers' holding pressures giving the rod force that holds it, and every
    joint's generalized force then below 1e-6 of the thrust's moment at the gimbal (the run's first
    sample is its start)."""
    from engine_gimbal.hydraulics.actuator import piston_force

    setup = _fired(("load.misalignment_rad", 2e-3), ("load.offset_m", 3e-3))
    rest = equilibrium(setup.plant)
    assert np.max(np.abs(rest.qpos - setup.plant.model.qpos0)) > 1e-4  # the structure does deflect
    ts = run_one(engine, setup, 0.001, controller=proportional(setup.preset.open_loop_gain_rad_s),
                 record_qpos=True).series
    assert np.array_equal(ts.qpos[0], rest.qpos)
    m = setup.plant.model
    d = mujoco.MjData(m)
    d.qpos[:] = ts.qpos[0]
    force = piston_force(ts["p_a"][0], ts["p_b"][0], np.zeros(1), setup.hydraulics)[0]
    assert force == pytest.approx(rest.rod_force, rel=1e-9)
    d.ctrl[setup.plant.engines[0].actuator] = force
    mujoco.mj_forward(m, d)
    moment = abs(d.qfrc_actuator[m.joint("gimbal").dofadr[0]])  # the thrust's, N m
    assert moment > 1e3 and np.max(np.abs(d.qfrc_smooth)) < 1e-6 * moment


def test_thrust_moves_the_composite_mode():
    """The linearization sees the follower thrust: at 1200 kN the first composite mode stiffens by more
    than 1 rad/s and loses damping (the physics audit's figure for the old structure: 67.6/0.057 to
    69.8/0.039), and the thrust actuator itself has no input column (it is a bias force)."""
    unfired = plant_modes(plant_state_space(load_setup().plant, load_setup().hydraulics)).composite_poles[0]
    setup = _fired()
    fired = plant_modes(plant_state_space(setup.plant, setup.hydraulics)).composite_poles[0]
    assert fired.omega_rad_s > unfired.omega_rad_s + 1.0
    assert fired.zeta < unfired.zeta
    assert setup.plant.model.actuator(THRUST_ACTUATOR).gainprm[0] == 0.0


@pytest.mark.slow  # a 9-frequency sweep at 0.005 deg
def test_fired_simulation_agrees_with_the_linearization(engine):
    """1200 kN, 0.005 deg, seal friction off, uncompensated: simulation against linearization within
    0.2 dB / 2 deg on x_p, x_l1 and structural from 2 to 160 rad/s."""
    job = SweepJob(None, None, "uncompensated", (2.0, 20.0, 50.0, 67.0, 75.0, 85.0, 110.0, 145.0, 160.0), 0.005,
                   sets=(Setting("load.thrust_n", THRUST, "--set"), Setting("hydraulics.coulomb_friction_n", 0.0, "--set")))
    result = run_sweep(resolve(job), engine=engine)
    assert not result.faults
    for ch in ("x_p", "x_l1", "structural"):
        ratio = result.responses[ch] / result.linearized[ch]
        assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.2, ch
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 2.0, ch


def _slow_sine(setup):
    return rod_sine(setup.plant.arm * np.sin(np.radians(1.0)), 1.5)


@pytest.mark.slow  # two 4 s runs
def test_bearing_friction_is_a_coulomb_torque_the_rod_must_overcome(engine):
    """A slow 1 deg, 1.5 rad/s sine, with and without bearing friction (mu 0.05 at r_b 0.05 m under
    1200 kN: 3 kN m): at each zero crossing of the angle (the fastest swing, no inertial difference)
    the rod force differs by mu r_b T / R, sign of the swing, within 5 % (the rest: the loop's response
    to the extra load); after the run the gimbal's damping is the model's again."""
    base = (("load.bearing_friction_coefficient", 0.05), ("load.bearing_radius_m", 0.05))
    forces = {}
    for mu in (0.0, 0.05):
        setup = _fired(*base[1:], ("load.bearing_friction_coefficient", mu))
        model_damping = float(setup.plant.model.dof_damping[setup.plant.engines[0].gimbal_dof])
        run = run_one(engine, setup, 4.0, controller=proportional(setup.preset.open_loop_gain_rad_s),
                      command=_slow_sine(setup))
        assert not run.faults
        assert float(setup.plant.model.dof_damping[setup.plant.engines[0].gimbal_dof]) == model_damping
        forces[mu] = run.series
    a = forces[0.0]["gimbal_angle"][:, 0]
    t = forces[0.0].time
    crossings = np.flatnonzero((np.sign(a[:-1]) != np.sign(a[1:])) & (t[:-1] > 1.0))
    torque = 0.05 * 0.05 * THRUST
    arm = load_setup().plant.arm
    for k in crossings:
        swing = np.sign(a[k + 1] - a[k])
        extra = forces[0.05]["rod_force"][k, 0] - forces[0.0]["rod_force"][k, 0]
        assert extra * swing == pytest.approx(torque / arm, rel=0.05), k
