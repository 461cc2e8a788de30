"""Operating points of the linearization (plant.statics.OperatingPoint, linear.operating): the rest
point at an offset rod, a gimbal angle or under a held hinge moment is an equilibrium, the default
is unchanged, and the linearization there matches a simulation started there."""

import dataclasses

import mujoco
import numpy as np
import pytest
from scipy.signal import lsim

from engine_gimbal.hydraulics import HydraulicInputs, Stepper, holding_state, rod_force
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.linear.linearize import plant_state_space
from engine_gimbal.sim.linear.operating import linear_loop_at, read_operating_points
from engine_gimbal.sim.linear.statespace import plant_modes
from engine_gimbal.sim.plant.setup import equilibrium
from engine_gimbal.sim.plant.statics import OperatingPoint

OFFSET_M, MOMENT_NM = 0.05, 2.0e4  # a rod 50 mm out, a hinge moment of 20 kN m (5.4 MPa of load pressure)


def test_the_default_point_is_the_plain_rest_point(setup6):
    """OperatingPoint() is mid-stroke with no load: the very same matrices as no point at all."""
    a = plant_state_space(setup6.plant, setup6.hydraulics)
    b = plant_state_space(setup6.plant, setup6.hydraulics, point=OperatingPoint())
    assert np.array_equal(a.a, b.a) and np.array_equal(a.c, b.c)


@pytest.mark.parametrize("point", [OperatingPoint(rod_position_m=OFFSET_M), OperatingPoint(hinge_moment_nm=MOMENT_NM),
                                   OperatingPoint(gimbal_angle_rad=np.radians(-3.0), hinge_moment_nm=-MOMENT_NM)],
                         ids=["rod", "moment", "angle+moment"])
def test_the_rest_point_is_an_equilibrium(setup6, point):
    """Every joint's generalized force left below 1e-8 of the largest one at Newton's start (the
    solver's tolerance is 1e-9 of it), the rod where the point puts it, the gimbal at the asked angle
    within 1e-9 rad."""
    e = setup6.plant.engines[0]
    rest = equilibrium(setup6.plant, point)
    m = setup6.plant.model
    d = mujoco.MjData(m)
    d.qpos[:] = rest.qpos
    d.ctrl[e.actuator] = rest.rod_force
    if rest.applied is not None:
        d.qfrc_applied[:] = rest.applied
    mujoco.mj_forward(m, d)
    left = np.max(np.abs(d.qfrc_smooth))
    d.qpos[:] = m.qpos0
    d.qpos[e.rod_qpos] = rest.qpos[e.rod_qpos]  # the start: the structure not yet deflected
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    assert left < 1e-8 * max(np.max(np.abs(d.qfrc_smooth)), 1.0)
    if point.rod_position_m is not None:
        assert rest.qpos[e.rod_qpos] == point.rod_position_m
    if point.gimbal_angle_rad is not None:
        assert abs(rest.qpos[e.gimbal_qpos] - point.gimbal_angle_rad) < 1e-9


def test_a_held_hinge_moment_is_carried_by_the_rod_by_virtual_work(setup6):
    """Rod force change = -M d(theta)/d(x_p), the rod's kinematic transmission measured from two
    unloaded rest points 0.2 mm apart: within 1e-4 (what is left is the structure's geometric
    nonlinearity under the load)."""
    e = setup6.plant.engines[0]
    up, down = (equilibrium(setup6.plant, OperatingPoint(rod_position_m=x)) for x in (1e-4, -1e-4))
    ratio = (up.qpos[e.gimbal_qpos] - down.qpos[e.gimbal_qpos]) / 2e-4
    loaded = equilibrium(setup6.plant, OperatingPoint(hinge_moment_nm=MOMENT_NM)).rod_force
    assert loaded - equilibrium(setup6.plant).rod_force == pytest.approx(-MOMENT_NM * ratio, rel=1e-4)


def _simulated_xp(s, point, u, t):
    """X_p of the open-loop plant (no controller) started at the point's rest, driven by the holding
    current plus u (A)."""
    m = s.plant.model
    d = mujoco.MjData(m)
    e = s.plant.engines[0]
    rest = equilibrium(s.plant, point)
    d.qpos[:] = rest.qpos
    if rest.applied is not None:
        d.qfrc_applied[:] = rest.applied
    mujoco.mj_forward(m, d)
    hyd, i0 = holding_state(s.hydraulics, rest.rod_force)
    stepper = Stepper(s.hydraulics, m.opt.timestep)
    x = np.empty(len(t))
    for k in range(len(t)):
        x[k] = d.qpos[e.rod_qpos] - rest.qpos[e.rod_qpos]
        d.ctrl[e.actuator] = rod_force(hyd, d.qvel[e.rod_dof:e.rod_dof + 1], s.hydraulics)[0]
        mujoco.mj_step(m, d)
        hyd = stepper.step(hyd, HydraulicInputs(np.array([i0 + u[k]]), d.qpos[[e.rod_qpos]], d.qvel[[e.rod_dof]],
                                                np.array([s.hydraulics.supply_pressure])))
    return x


def test_the_chamber_volumes_follow_the_rod(setup6):
    """At the rod 50 mm out, the linearization's chamber-pressure rows against the rod velocity are
    -/+ beta A_p / V(x) with the volumes of HydraulicParams.chamber_volumes at that offset (within
    1e-6: central differences), and differ from mid-stroke's by more than 5 %."""
    h = setup6.hydraulics
    ss = plant_state_space(setup6.plant, h, point=OperatingPoint(rod_position_m=OFFSET_M))
    mid = plant_state_space(setup6.plant, h)
    e = setup6.plant.engines[0]
    vel = setup6.plant.model.nv + e.rod_dof
    rows = {n: ss.state_names.index(n) for n in ("p_a", "p_b")}
    v_a, v_b = h.chamber_volumes(OFFSET_M)
    assert ss.a[rows["p_a"], vel] == pytest.approx(-h.bulk_modulus * h.piston_area / v_a, rel=1e-6)
    assert ss.a[rows["p_b"], vel] == pytest.approx(h.bulk_modulus * h.piston_area / v_b, rel=1e-6)
    assert abs(ss.a[rows["p_a"], vel] / mid.a[rows["p_a"], vel] - 1) > 0.05


def test_linearization_at_an_operating_point_matches_a_simulation_there(setup6):
    """The rod 50 mm out under a 20 kN m hinge moment: the linear X_p response to a small current sine
    equals the simulation started at that rest point within 1 % of its peak (as at mid-stroke, see
    tests/test_plant_linearization.py), while the mid-stroke linearization misses it by more than 3 %:
    the test sees the operating point.  Coulomb friction off: the linear model leaves it out."""
    s = dataclasses.replace(setup6, hydraulics=dataclasses.replace(setup6.hydraulics, coulomb_friction=0.0))
    point = OperatingPoint(rod_position_m=OFFSET_M, hinge_moment_nm=MOMENT_NM)
    n = 3000
    t = np.arange(n) * s.plant.model.opt.timestep
    u = 1e-3 * s.hydraulics.rated_current * np.sin(40.0 * t)
    x = _simulated_xp(s, point, u, t)
    ss = plant_state_space(s.plant, s.hydraulics, point=point)
    mid = plant_state_space(s.plant, s.hydraulics)
    y = lsim((ss.a, ss.b, ss.c[[0]], ss.d[[0]]), u, t)[1]
    y_mid = lsim((mid.a, mid.b, mid.c[[0]], mid.d[[0]]), u, t)[1]
    peak = np.max(np.abs(y))
    assert np.max(np.abs(x - y)) <= 0.01 * peak
    assert np.max(np.abs(x - y_mid)) > 0.03 * peak


def test_operating_points_file_and_cases(tmp_path):
    path = tmp_path / "points.toml"
    path.write_text('[[point]]\nname = "mid"\n\n[[point]]\nname = "fired, 2 deg"\ngimbal_angle_deg = 2.0\n'
                    'thrust_kn = 1200.0\nsupply_pa = 2.1e7\n')
    cases = read_operating_points(path)
    assert [c.name for c in cases] == ["mid", "fired, 2 deg"]
    assert cases[1].point.gimbal_angle_rad == pytest.approx(np.radians(2.0))
    assert {s.name: s.value for s in cases[1].sets} == {"hydraulics.supply_pressure_pa": 2.1e7, "load.thrust_n": 1.2e6}
    lin = linear_loop_at(None, None, "paper", (), cases[1])
    assert lin.setup.hydraulics.supply_pressure == 2.1e7 and lin.setup.config.load.thrust == 1.2e6
    assert [m[0] for m in lin.modes] == [m.omega_rad_s for m in plant_modes(lin.plant).composite_poles]


@pytest.mark.parametrize("text, what", [
    ('[[point]]\nname = "a"\nrod_position_m = 0.1\ngimbal_angle_deg = 1.0\n', "got both"),
    ('[[point]]\nname = "a"\nspeed = 1\n', "unknown key 'speed'"),
    ('[[point]]\nname = "a"\n[[point]]\nname = "a"\n', "unique names"),
    ('[[point]]\nname = "a"\nsupply_pa = 5.0\n', "hydraulics.supply_pressure_pa"),
    ('[[point]]\nname = "a"\nactual_supply_pa = 5.0\n', "actual supply"),
    ("title = 'x'\n", "expected one or more"),
])
def test_malformed_operating_points_are_refused(tmp_path, text, what):
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=what):
        read_operating_points(path)


def test_a_point_off_the_stroke_is_bad_input(setup6):
    from engine_gimbal.sim.linear.operating import OperatingCase

    with pytest.raises(InputError, match="stroke"):
        linear_loop_at(None, None, "paper", (), OperatingCase("far", OperatingPoint(rod_position_m=0.5)))


def test_a_sagging_supply_lowers_the_loop_gain_as_the_valve_flow_gain(setup6):
    """The valve sees 22 of the nominal 24 MPa, the controller keeps its nominal scaling: below the
    loop's crossover (1-5 rad/s, loop gain ~ K_q / s) the loop gain falls by the null flow-gain ratio
    K_q(22 MPa) / K_q(24 MPa) of hydraulics.null_point_coefficients, within 1e-4 (leakage and the
    pressure-flow coefficient move it by less); the nominal-supply parameter instead leaves the loop
    as it was (the current scaling follows it)."""
    from engine_gimbal.hydraulics import null_point_coefficients
    from engine_gimbal.sim.config import Setting
    from engine_gimbal.sim.linear.operating import OperatingCase, operating_point

    w = np.array([1.0, 2.0, 5.0])
    nominal = linear_loop_at(None, None, "uncompensated", (), OperatingCase("n", operating_point()))
    sag = linear_loop_at(None, None, "uncompensated", (), OperatingCase("s", operating_point(actual_supply_pa=2.2e7)))
    ratio = np.abs(sag.loop.at(w)[:, 0, 0] / nominal.loop.at(w)[:, 0, 0])
    h = setup6.hydraulics
    expected = null_point_coefficients(h, 2.2e7).flow_gain / null_point_coefficients(h).flow_gain
    assert np.allclose(ratio, expected, rtol=1e-4) and expected < 0.97
    renominal = linear_loop_at(None, None, "uncompensated", (Setting("hydraulics.supply_pressure_pa", 2.2e7, "test"),),
                               OperatingCase("p", operating_point()))
    assert np.allclose(np.abs(renominal.loop.at(w)[:, 0, 0] / nominal.loop.at(w)[:, 0, 0]), 1.0, rtol=1e-3)
