"""The static operating point: the engine at rest with the rod at mid-stroke (or at a given offset, or
where the gimbal stands at a given angle), everything else deflected under its loads (gravity, the
rod's weight, thrust and its misalignment, a held external hinge moment).

Unknowns: every joint of the model but the rod's, and the rod force; equations: zero generalized
force on every joint at zero velocity (MuJoCo's qfrc_smooth: passive + applied + actuator - bias).
A held external load enters as a constant generalized force (qfrc_applied).  A gimbal angle is met by
an outer secant iteration on the rod's offset.
Newton's method with a central-difference Jacobian; the structure is a set of linear springs with
small geometric nonlinearity, so it converges in two or three steps.  Unfired and aligned, the
answer is the model's qpos0 with the rod carrying its own weight (the engine's centre of mass sits
on the gimbal's vertical by design).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from engine_gimbal.sim.errors import ModelError


@dataclass(frozen=True)
class Equilibrium:
    """qpos of the model at rest (m, rad) and the rod force that holds it there (N, positive extends)."""

    qpos: np.ndarray
    rod_force: float
    applied: np.ndarray | None = None  # the held generalized force (qfrc_applied), if any


@dataclass(frozen=True)
class OperatingPoint:
    """Where the plant rests, beyond the configuration's loads (thrust and the nominal supply pressure
    are registered parameters and come through the configuration instead).

    rod_position_m: the rod's offset from mid-stroke, m; or gimbal_angle_rad: the gimbal joint's
    angle to rest at, rad (the rod offset that gives it is solved for); not both.  hinge_moment_nm: an
    external moment about the gimbal axis held by the actuator, N m, positive in the gimbal joint's
    positive sense (an aerodynamic or inertial side load, a duct reaction).  supply_pa: the supply
    pressure the valve actually sees, Pa (default: the nominal one), while the controller keeps its
    nominal scaling -- a sagging supply, unlike a changed nominal supply (hydraulics.supply_pressure_pa),
    to which the current scaling K_o A_p / K_qi is matched."""

    rod_position_m: float | None = None
    gimbal_angle_rad: float | None = None
    hinge_moment_nm: float = 0.0
    supply_pa: float | None = None

    def __post_init__(self):
        if self.rod_position_m is not None and self.gimbal_angle_rad is not None:
            raise ModelError(f"operating point: expected a rod position or a gimbal angle, got both "
                             f"({self.rod_position_m!r} m and {self.gimbal_angle_rad!r} rad)")
        for name in ("rod_position_m", "gimbal_angle_rad", "hinge_moment_nm", "supply_pa"):
            v = getattr(self, name)
            if v is not None and not np.isfinite(v):
                raise ModelError(f"operating point: expected a finite {name}, got {v!r}")
        if self.supply_pa is not None and self.supply_pa <= 0:
            raise ModelError(f"operating point: expected a supply pressure > 0 Pa, got {self.supply_pa!r}")

    @property
    def is_default(self) -> bool:
        """At mid-stroke with no held load (whatever the supply): the plain rest point of the structure."""
        return self.rod_position_m in (None, 0.0) and self.gimbal_angle_rad is None and self.hinge_moment_nm == 0.0

    def describe(self) -> str:
        """One line for tables: 'mid-stroke', 'rod +5 mm', 'gimbal 2 deg', with ', hinge moment M N m'."""
        if self.gimbal_angle_rad is not None:
            where = f"gimbal {np.degrees(self.gimbal_angle_rad):g} deg"
        elif self.rod_position_m:
            where = f"rod {1e3 * self.rod_position_m:+g} mm"
        else:
            where = "mid-stroke"
        return (where + (f", hinge moment {self.hinge_moment_nm:g} N m" if self.hinge_moment_nm else "")
                + (f", supply {self.supply_pa / 1e6:g} MPa" if self.supply_pa is not None else ""))


def _residual(model, data, x, free, rod_dof, act, qpos0, applied=None):
    data.qpos[:] = qpos0
    if applied is not None:
        data.qfrc_applied[:] = applied
    data.qpos[free] += x[:-1]
    data.qvel[:] = 0.0
    data.ctrl[:] = 0.0
    data.ctrl[act] = x[-1]
    mujoco.mj_forward(model, data)
    return data.qfrc_smooth.copy()


def static_equilibrium(model: mujoco.MjModel, rod_dof: int, actuator: int, tol: float = 1e-9,
                       max_iter: int = 20, rod_offset: float = 0.0,
                       applied: np.ndarray | None = None) -> Equilibrium:
    """The rest point of a single-engine model whose joints are hinges and slides (qpos = dofs).

    rod_offset: the rod's position from qpos0 (mid-stroke), m; applied: a held generalized force per
    dof (qfrc_applied: N or N m), default none.  tol: the largest generalized force left, relative to
    the largest one at the start (or 1 N)."""
    if model.nq != model.nv:
        raise ModelError(f"static equilibrium: expected hinge and slide joints only (nq = nv), got nq = {model.nq}, "
                         f"nv = {model.nv}")
    data = mujoco.MjData(model)
    qpos0 = model.qpos0.copy()
    qpos0[rod_dof] += rod_offset
    free = np.array([k for k in range(model.nv) if k != rod_dof], dtype=int)
    x = np.zeros(model.nv)
    f = _residual(model, data, x, free, rod_dof, actuator, qpos0, applied)
    x[-1] = -f[rod_dof]  # the rod force that zeroes the rod's own balance at the start
    f = _residual(model, data, x, free, rod_dof, actuator, qpos0, applied)
    scale = max(float(np.max(np.abs(f))), 1.0)
    for _ in range(max_iter):
        if np.max(np.abs(f)) <= tol * scale:
            return Equilibrium(data.qpos.copy(), float(x[-1]))
        jac = np.empty((model.nv, model.nv))
        for k in range(model.nv):
            step = np.zeros(model.nv)
            step[k] = 1e-6 if k < model.nv - 1 else 1.0  # rad or m; N (the force enters linearly)
            jac[:, k] = (_residual(model, data, x + step, free, rod_dof, actuator, qpos0, applied)
                         - _residual(model, data, x - step, free, rod_dof, actuator, qpos0, applied)) / (2 * step[k])
        x = x - np.linalg.solve(jac, f)
        f = _residual(model, data, x, free, rod_dof, actuator, qpos0, applied)
    raise ModelError(f"static equilibrium: expected Newton's method to converge in {max_iter} steps, the largest "
                     f"generalized force left is {np.max(np.abs(f)):.3g} (N or N m): the structure cannot hold its load")


def operating_equilibrium(model: mujoco.MjModel, rod_dof: int, actuator: int, gimbal_dof: int,
                          point: OperatingPoint, half_stroke: float, tol_rad: float = 1e-10,
                          max_iter: int = 30) -> Equilibrium:
    """The rest point at an operating point: the rod at its offset (or where the gimbal stands at the
    asked angle: secant steps on the offset, from the small-angle guess offset = angle x the rod's
    travel per radian at mid-stroke), holding the point's hinge moment.  The default point gives
    `static_equilibrium` itself."""
    applied = None
    if point.hinge_moment_nm:
        applied = np.zeros(model.nv)
        applied[gimbal_dof] = point.hinge_moment_nm

    def at(offset: float) -> Equilibrium:
        if abs(offset) >= half_stroke:
            raise ModelError(f"operating point: expected a rod position within the +-{half_stroke:.4g} m stroke, got "
                             f"{offset:.6g} m ({point.describe()})")
        e = static_equilibrium(model, rod_dof, actuator, rod_offset=offset, applied=applied)
        return Equilibrium(e.qpos, e.rod_force, applied)

    if point.gimbal_angle_rad is None:
        return at(point.rod_position_m or 0.0)
    target = point.gimbal_angle_rad
    x0, x1 = 0.0, 1e-4
    e0, e1 = at(x0), at(x1)
    g0, g1 = e0.qpos[gimbal_dof] - target, e1.qpos[gimbal_dof] - target
    for _ in range(max_iter):
        if abs(g1) <= tol_rad:
            return e1
        if g1 == g0:
            break
        x0, x1, g0 = x1, x1 - g1 * (x1 - x0) / (g1 - g0), g1
        e1 = at(x1)
        g1 = e1.qpos[gimbal_dof] - target
    raise ModelError(f"operating point: expected the gimbal at {np.degrees(target):g} deg within {max_iter} secant "
                     f"steps, got {np.degrees(e1.qpos[gimbal_dof]):.6g} deg")
