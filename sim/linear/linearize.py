"""Continuous-time linear model of the plant: MuJoCo mechanics joined with the linearized hydraulics.

The mechanics come from MuJoCo two independent ways:
  * route "qacc": central differences of qacc from mj_forward with respect to qpos (tangent
    perturbations through mj_integratePos), qvel and the piston force;
  * route "transition": mjd_transitionFD at a tiny time step, converted to continuous time by the
    matrix logarithm of the zero-order-hold block [[A_d, B_d], [0, I]] divided by the step.
The hydraulics come from hydraulics.linearize (central differences of the chamber ODE).  State:
[dq (nv), qvel (nv), spool(, spool_rate), p_a, p_b]; input: valve current (A); outputs: X_p and
X_L1 (m) and P_L (Pa).  Nothing here is a typed-in transfer function.  `linear_plant` keeps apart what
an amplitude changes (the valve's load-flow coefficients, frictions as viscous damping), so that the
same linearization serves the harmonic balance (linear.balance).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np
import scipy.linalg as sla

from engine_gimbal.hydraulics import HydraulicInputs, HydraulicParams, holding_state
from engine_gimbal.hydraulics import linearize as linearize_hydraulics
from engine_gimbal.hydraulics.describing import ValveGains
from engine_gimbal.sim.linear.statespace import StateSpace
from engine_gimbal.sim.plant.mjcf import Plant, pitch_angle
from engine_gimbal.sim.plant.setup import equilibrium
from engine_gimbal.sim.plant.statics import OperatingPoint

OUTPUTS = ("x_p", "x_l1", "p_load")  # m, m, Pa (P_A - P_B)
AMPLITUDE_OUTPUTS = ("spool", "rod_velocity", "gimbal_rate")  # -, m/s, rad/s: what the describing functions read
ROUTES = ("qacc", "transition")


def _operating_data(model: mujoco.MjModel, ctrl: np.ndarray | None = None,
                    qpos: np.ndarray | None = None, applied: np.ndarray | None = None) -> mujoco.MjData:
    """MjData at the operating point: `qpos` (default qpos0) at rest, actuator forces `ctrl` (N) and the
    held generalized force `applied` (qfrc_applied, default none) holding it."""
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    if qpos is not None:
        data.qpos[:] = qpos
    if applied is not None:
        data.qfrc_applied[:] = applied
    if ctrl is not None:
        data.ctrl[:] = ctrl
    mujoco.mj_forward(model, data)
    return data


def _perturbed_qacc(model, data, qpos0, qvel0, ctrl0, dq=None, dv=None, du=None):
    data.qpos[:] = qpos0
    if dq is not None:
        mujoco.mj_integratePos(model, data.qpos, dq, 1.0)
    data.qvel[:] = qvel0 if dv is None else qvel0 + dv
    data.ctrl[:] = ctrl0 if du is None else ctrl0 + du
    mujoco.mj_forward(model, data)
    return data.qacc.copy()


def mechanics_qacc_route(model: mujoco.MjModel, ctrl: np.ndarray | None = None, eps: float = 1e-6,
                         qpos: np.ndarray | None = None, applied: np.ndarray | None = None):
    """(A_m, B_m) of [dq, qvel]' from central differences of qacc (route "qacc") about `qpos` (default qpos0)."""
    nv, nu = model.nv, model.nu
    data = _operating_data(model, ctrl, qpos, applied)
    q0, v0, u0 = data.qpos.copy(), data.qvel.copy(), data.ctrl.copy()
    dadq, dadv, dadu = np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros((nv, nu))
    for k in range(nv):
        e = np.zeros(nv)
        e[k] = eps
        dadq[:, k] = (_perturbed_qacc(model, data, q0, v0, u0, dq=e) - _perturbed_qacc(model, data, q0, v0, u0, dq=-e)) / (2 * eps)
        dadv[:, k] = (_perturbed_qacc(model, data, q0, v0, u0, dv=e) - _perturbed_qacc(model, data, q0, v0, u0, dv=-e)) / (2 * eps)
    for k in range(nu):
        e = np.zeros(nu)
        e[k] = 1.0  # qacc is affine in the motor force, so a unit step is exact
        dadu[:, k] = (_perturbed_qacc(model, data, q0, v0, u0, du=e) - _perturbed_qacc(model, data, q0, v0, u0, du=-e)) / 2.0
    a = np.block([[np.zeros((nv, nv)), np.eye(nv)], [dadq, dadv]])
    b = np.vstack([np.zeros((nv, nu)), dadu])
    return a, b


def mechanics_transition_route(model: mujoco.MjModel, ctrl: np.ndarray | None = None, step: float = 1e-7,
                               eps: float = 1e-6, qpos: np.ndarray | None = None,
                               applied: np.ndarray | None = None):
    """(A_m, B_m) from mjd_transitionFD at a tiny step, converted by logm (route "transition"), about
    `qpos` (default qpos0)."""
    nv, nu = model.nv, model.nu
    saved = model.opt.timestep
    try:
        model.opt.timestep = step
        data = _operating_data(model, ctrl, qpos, applied)
        ad = np.zeros((2 * nv + model.na, 2 * nv + model.na))
        bd = np.zeros((2 * nv + model.na, nu))
        mujoco.mjd_transitionFD(model, data, eps, True, ad, bd, None, None)
    finally:
        model.opt.timestep = saved
    n = 2 * nv
    block = np.zeros((n + nu, n + nu))
    block[:n, :n], block[:n, n:], block[n:, n:] = ad[:n, :n], bd[:n], np.eye(nu)
    logged = np.real(sla.logm(block)) / step
    return logged[:n, :n], logged[:n, n:]


def output_rows(plant: Plant, engine: int = 0, eps: float = 1e-7, qpos: np.ndarray | None = None) -> np.ndarray:
    """C rows (2 x 2nv) of X_p (rod joint position) and X_L1 = R * pitch(measured body), about `qpos`."""
    model = plant.model
    nv = model.nv
    idx = plant.engines[engine]
    data = _operating_data(model, qpos=qpos)
    q0 = data.qpos.copy()
    c = np.zeros((2, 2 * nv))
    c[0, idx.rod_dof] = 1.0
    for k in range(nv):
        vals = []
        for sgn in (1.0, -1.0):
            e = np.zeros(nv)
            e[k] = sgn * eps
            data.qpos[:] = q0
            mujoco.mj_integratePos(model, data.qpos, e, 1.0)
            mujoco.mj_kinematics(model, data)
            vals.append(pitch_angle(data.xmat[idx.measured_body]))
        c[1, k] = plant.arm * (vals[0] - vals[1]) / (2 * eps)
    return c


def generalized_force_response(model: mujoco.MjModel, dof: int, ctrl: np.ndarray, qpos: np.ndarray) -> np.ndarray:
    """d qacc / d qfrc_applied[dof] (1/(kg m^2) or 1/kg) at rest at `qpos` with actuator forces `ctrl`:
    M^-1 e_dof, exact (qacc is affine in an applied force)."""
    data = _operating_data(model, ctrl, qpos)
    out = []
    for sign in (1.0, -1.0):
        data.qfrc_applied[:] = 0.0
        data.qfrc_applied[dof] = sign
        mujoco.mj_forward(model, data)
        out.append(data.qacc.copy())
    return (out[0] - out[1]) / 2.0


@dataclass(frozen=True)
class LinearPlant:
    """The plant's linear model at rest (`small_signal`) and how its matrix changes with the coefficients
    that an amplitude sets (hydraulics.describing): the valve's load-flow coefficients K_q, K_c, and a
    friction's describing function as viscous damping on the rod (N s/m) and on the gimbal (N m s).
    State, input and outputs as `small_signal`'s; `amplitude_rows` add the outputs the describing
    functions read (AMPLITUDE_OUTPUTS)."""

    small_signal: StateSpace
    valve: ValveGains  # the valve's coefficients inside small_signal (the null point)
    rest_pressures: tuple[float, float]  # P_A, P_B at the operating point, Pa
    d_a_flow_gain: np.ndarray  # dA/dK_q
    d_a_flow_pressure: np.ndarray  # dA/dK_c
    d_a_seal_damping: np.ndarray  # dA/dc, c the rod's extra viscous friction
    d_a_bearing_damping: np.ndarray  # dA/dc_g, c_g the gimbal's extra viscous friction
    amplitude_rows: np.ndarray  # C rows of AMPLITUDE_OUTPUTS

    def a_at(self, valve: ValveGains | None = None, seal_damping: float = 0.0, bearing_damping: float = 0.0):
        """The state matrix with the valve at `valve` (default: its null point) and the frictions' describing
        functions (N s/m on the rod, N m s on the gimbal) added."""
        a = self.small_signal.a
        if valve is not None:
            a = (a + (valve.flow_gain - self.valve.flow_gain) * self.d_a_flow_gain
                 + (valve.flow_pressure - self.valve.flow_pressure) * self.d_a_flow_pressure)
        return a + seal_damping * self.d_a_seal_damping + bearing_damping * self.d_a_bearing_damping

    def a_at_many(self, valve: ValveGains, seal_damping, bearing_damping) -> np.ndarray:
        """`a_at` for k sets of coefficients at once (the valve's and the dampings as arrays (k,)): the
        stack (k, n, n).  A is affine in the four coefficients, so the stack is one product of their
        offsets from the small signal with the basis of d_a_* matrices."""
        offsets = np.stack(np.broadcast_arrays(np.asarray(valve.flow_gain, float) - self.valve.flow_gain,
                                               np.asarray(valve.flow_pressure, float) - self.valve.flow_pressure,
                                               np.asarray(seal_damping, float), np.asarray(bearing_damping, float)),
                           axis=-1)
        n = self.small_signal.a.shape[0]
        return self.small_signal.a + (offsets.reshape(-1, 4) @ self._affine_basis).reshape(-1, n, n)

    @cached_property
    def _affine_basis(self) -> np.ndarray:
        """(4, n n): dA/dK_q, dA/dK_c, dA/dc, dA/dc_g, flattened, in `a_at_many`'s order."""
        return np.stack([self.d_a_flow_gain, self.d_a_flow_pressure, self.d_a_seal_damping,
                         self.d_a_bearing_damping]).reshape(4, -1)

    def state_space_at(self, valve: ValveGains | None = None, seal_damping: float = 0.0,
                       bearing_damping: float = 0.0) -> StateSpace:
        """`a_at` as a state-space model whose outputs are OUTPUTS then AMPLITUDE_OUTPUTS."""
        ss = self.small_signal
        c = np.vstack([ss.c, self.amplitude_rows])
        return StateSpace(self.a_at(valve, seal_damping, bearing_damping), ss.b, c, np.zeros((c.shape[0], 1)),
                          ss.state_names, ss.input_names, OUTPUTS + AMPLITUDE_OUTPUTS)


def plant_state_space(plant: Plant, hyd: HydraulicParams, route: str = "qacc",
                      point: OperatingPoint | None = None) -> StateSpace:
    """The linear plant from valve current (A) to X_p and X_L1 (m), at rest at mid-stroke or at the
    operating `point`: the small signal of `linear_plant`."""
    return linear_plant(plant, hyd, route, point).small_signal


def linear_plant(plant: Plant, hyd: HydraulicParams, route: str = "qacc",
                 point: OperatingPoint | None = None) -> LinearPlant:
    """The linear plant from valve current (A) to X_p and X_L1 (m), at rest at mid-stroke (or at the
    operating `point`: an offset rod or gimbal angle, a held hinge moment, the supply the valve sees;
    the nominal supply and thrust come with `hyd` and the plant), with the parts an amplitude changes
    (`LinearPlant`).

    The operating point is an exact equilibrium (plant.statics): the rod at mid-stroke, the structure
    deflected under its loads (none but gravity unfired; thrust and its misalignment fired), the rod
    force carried by a small pressure difference, and the spool just off null so that the chamber
    flows balance.  The thrust is a follower force, so its moment as the structure moves is in the
    mechanics' derivatives.
    """
    if route not in ROUTES:
        raise ValueError(f"linearization route: expected one of {ROUTES}, got {route!r}")
    model = plant.model
    if plant.n_engines != 1:
        raise ValueError(f"linearization: expected a single-engine model, got {plant.n_engines} engines")
    idx = plant.engines[0]
    rest = equilibrium(plant, point)
    load = rest.rod_force
    ctrl = np.zeros(model.nu)
    ctrl[idx.actuator] = load
    am, bm = (mechanics_qacc_route(model, ctrl, qpos=rest.qpos, applied=rest.applied) if route == "qacc"
              else mechanics_transition_route(model, ctrl, qpos=rest.qpos, applied=rest.applied))
    nv = model.nv
    bf = bm[:, idx.actuator]  # response to the piston force
    supply = hyd.supply_pressure if point is None or point.supply_pa is None else point.supply_pa
    hold, current = holding_state(hyd, load, supply)
    rod = float(rest.qpos[idx.rod_qpos] - model.qpos0[idx.rod_qpos])  # m from mid-stroke: the chamber volumes
    h = linearize_hydraulics(hyd, hold, HydraulicInputs(np.array([current]), np.array([rod]), np.zeros(1),
                                                        np.array([supply])))
    nh = len(h.state_names)
    col = {n: k for k, n in enumerate(("current", "rod_position", "rod_velocity"))}
    pos, vel = idx.rod_dof, nv + idx.rod_dof
    a = np.zeros((2 * nv + nh, 2 * nv + nh))
    a[:2 * nv, :2 * nv] = am
    a[:2 * nv, 2 * nv:] = np.outer(bf, h.force_state)
    a[:2 * nv, vel] += bf * h.force_input[col["rod_velocity"]]
    a[:2 * nv, pos] += bf * h.force_input[col["rod_position"]]
    a[2 * nv:, 2 * nv:] = h.a
    a[2 * nv:, pos] += h.b[:, col["rod_position"]]
    a[2 * nv:, vel] += h.b[:, col["rod_velocity"]]
    b = np.zeros((2 * nv + nh, 1))
    b[:2 * nv, 0] = bf * h.force_input[col["current"]]
    b[2 * nv:, 0] = h.b[:, col["current"]]
    c = np.zeros((3, 2 * nv + nh))
    c[:2, :2 * nv] = output_rows(plant, qpos=rest.qpos)
    c[2, 2 * nv + h.state_names.index("p_a")] = 1.0
    c[2, 2 * nv + h.state_names.index("p_b")] = -1.0
    joint_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.dof_jntid[k]) for k in range(nv)]
    names = tuple([f"dq_{n}" for n in joint_names] + [f"v_{n}" for n in joint_names] + list(h.state_names))
    ss = StateSpace(a, b, c, np.zeros((3, 1)), names, ("current",), OUTPUTS)
    n = a.shape[0]
    d_gain, d_pressure = np.zeros((n, n)), np.zeros((n, n))
    d_gain[2 * nv:, 2 * nv:], d_pressure[2 * nv:, 2 * nv:] = h.d_a_flow_gain, h.d_a_flow_pressure
    d_seal, d_bearing = np.zeros((n, n)), np.zeros((n, n))
    d_seal[:2 * nv, vel] = -bf  # a viscous force -c v on the rod
    gimbal = generalized_force_response(model, idx.gimbal_dof, ctrl, rest.qpos)
    d_bearing[nv:2 * nv, nv + idx.gimbal_dof] = -gimbal  # a viscous torque -c_g omega on the gimbal
    rows = np.zeros((len(AMPLITUDE_OUTPUTS), n))
    rows[0, 2 * nv + h.state_names.index("spool")] = 1.0
    rows[1, vel] = 1.0
    rows[2, nv + idx.gimbal_dof] = 1.0
    return LinearPlant(ss, h.valve, (float(hold.p_a[0]), float(hold.p_b[0])), d_gain, d_pressure, d_seal, d_bearing,
                       rows)
