"""Loading the MJCF plant and looking up its named elements.

Every element the simulator touches is found by name; the names are declared here once.  The
model's <custom> section carries the arm R, the name of the measured body and the calibrated
hydraulic values.  A `Plant` keeps the MjSpec it was compiled from, so that copies of the very same
engine (`replicate`) can be made without reading any file again.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from engine_gimbal.jitable import atan2, jitable
from engine_gimbal.sim.errors import ModelError

ROD_JOINT = "rod_slide"
GIMBAL_JOINT = "gimbal"
ROD_TENDON = "rod_end"
PISTON_ACTUATOR = "piston"
CUSTOM_ARM = "arm_m"
CUSTOM_MEASURED = "measured_body"
CUSTOM_HYDRAULICS = {  # custom numeric -> HydraulicParams field (values calibrated per model)
    "hydraulics_dead_volume_m3": "dead_volume",
    "hydraulics_internal_leakage_m3_s_pa": "internal_leakage",
    "hydraulics_viscous_friction_n_s_m": "viscous_friction",
}


def _mujoco_says(exc: Exception) -> str:
    return " ".join(str(exc).split())


def load_spec(path: str | Path) -> mujoco.MjSpec:
    """Parse an MJCF file into an MjSpec, turning every failure into one ModelError line."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model: expected an MJCF file at {path}, found no such file")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise ModelError(f"model {path}: expected valid MJCF, MuJoCo says: {_mujoco_says(exc)}") from None


def compile_spec(spec: mujoco.MjSpec, source: str) -> mujoco.MjModel:
    """Compile an MjSpec, turning a failure into one ModelError line."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise ModelError(f"model {source}: expected a model MuJoCo can compile, MuJoCo says: {_mujoco_says(exc)}") from None


def load_mjcf(path: str | Path) -> mujoco.MjModel:
    """Compile an MJCF file (see load_spec for the errors)."""
    return compile_spec(load_spec(path), str(path))


def _custom_numeric(model: mujoco.MjModel, name: str, source: str) -> float:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if i < 0:
        raise ModelError(f"model {source}: expected a <numeric name=\"{name}\"> in <custom>, found none")
    return float(model.numeric_data[model.numeric_adr[i]])


def _custom_text(model: mujoco.MjModel, name: str, source: str) -> str:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, name)
    if i < 0:
        raise ModelError(f"model {source}: expected a <text name=\"{name}\"> in <custom>, found none")
    adr, size = model.text_adr[i], model.text_size[i]
    return bytes(model.text_data[adr:adr + size - 1]).decode()


def _require(model: mujoco.MjModel, objtype, name: str, what: str, source: str) -> int:
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        raise ModelError(f"model {source}: expected a {what} named {name!r}, found none")
    return i


@dataclass(frozen=True)
class EngineIndex:
    """Addresses of one engine's named elements in an MjModel (prefix '' for a single engine)."""

    rod_qpos: int
    rod_dof: int
    gimbal_qpos: int
    gimbal_dof: int
    measured_body: int
    actuator: int
    tendon: int


@dataclass(frozen=True)
class Plant:
    """A compiled model with its named look-ups and per-model constants."""

    model: mujoco.MjModel
    spec: mujoco.MjSpec  # what `model` was compiled from (one engine; its copies for a replicated plant)
    source: str
    arm: float  # R, m
    hydraulic_values: dict  # calibrated HydraulicParams fields from <custom>
    half_stroke: float  # rod travel from mid-stroke to the end stop, m (the rod joint range)
    engines: tuple[EngineIndex, ...]

    @property
    def n_engines(self) -> int:
        return len(self.engines)


def index_engine(model: mujoco.MjModel, prefix: str, measured: str, source: str) -> EngineIndex:
    rod = _require(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + ROD_JOINT, "slide joint", source)
    gim = _require(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + GIMBAL_JOINT, "hinge joint", source)
    if model.jnt_type[rod] != mujoco.mjtJoint.mjJNT_SLIDE:
        raise ModelError(f"model {source}: expected joint {prefix + ROD_JOINT!r} to be a slide joint, got another type")
    if model.jnt_type[gim] != mujoco.mjtJoint.mjJNT_HINGE:
        raise ModelError(f"model {source}: expected joint {prefix + GIMBAL_JOINT!r} to be a hinge joint, got another type")
    body = _require(model, mujoco.mjtObj.mjOBJ_BODY, prefix + measured, "body (the measured body)", source)
    act = _require(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + PISTON_ACTUATOR, "actuator", source)
    ten = _require(model, mujoco.mjtObj.mjOBJ_TENDON, prefix + ROD_TENDON, "tendon", source)
    return EngineIndex(int(model.jnt_qposadr[rod]), int(model.jnt_dofadr[rod]), int(model.jnt_qposadr[gim]),
                       int(model.jnt_dofadr[gim]), body, act, ten)


def plant_from_model(model: mujoco.MjModel, spec: mujoco.MjSpec, source: str, prefixes: tuple[str, ...] = ("",)) -> Plant:
    """Validate a compiled model and index its engines (one per name prefix; all copies of `spec`)."""
    first = prefixes[0]
    arm = _custom_numeric(model, first + CUSTOM_ARM, source)
    if not arm > 0:
        raise ModelError(f"model {source}: expected numeric {CUSTOM_ARM!r} > 0 m, got {arm!r}")
    measured = _custom_text(model, first + CUSTOM_MEASURED, source)
    hyd = {field: _custom_numeric(model, first + name, source) for name, field in CUSTOM_HYDRAULICS.items()}
    engines = tuple(index_engine(model, p, measured, source) for p in prefixes)
    rod = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, first + ROD_JOINT)
    if not model.jnt_limited[rod]:
        raise ModelError(f"model {source}: expected joint {ROD_JOINT!r} to have a range (the end stops), got none")
    lo, hi = model.jnt_range[rod]
    if not (lo < 0 < hi and np.isclose(-lo, hi)):
        raise ModelError(f"model {source}: expected a symmetric rod range about mid-stroke, got [{lo}, {hi}] m")
    return Plant(model, spec, source, arm, hyd, float(hi), engines)


def plant_from_spec(spec: mujoco.MjSpec, source: str) -> Plant:
    """Compile and validate a single-engine MjSpec."""
    return plant_from_model(compile_spec(spec, source), spec, source)


def load_plant(path: str | Path) -> Plant:
    """Load and validate the single-engine plant MJCF."""
    return plant_from_spec(load_spec(path), str(path))


def replicate(plant: Plant, n: int) -> Plant:
    """N copies of a single-engine plant in one MjModel (prefixes e0/, e1/, ...), all at the same
    placement, with the single model's timestep and options.

    The copies share no joint, tendon or contact (contacts are disabled), so each evolves exactly
    as a single engine would; stepping them together amortizes MuJoCo's per-call overhead.
    """
    if n < 1:
        raise ValueError(f"replicate: expected at least 1 engine, got {n}")
    if plant.n_engines != 1:
        raise ValueError(f"replicate: expected a single-engine plant, got {plant.n_engines} engines")
    if n == 1:
        return plant
    parent = mujoco.MjSpec()
    parent.compiler.degree = False
    opt = plant.model.opt
    parent.option.timestep = opt.timestep
    parent.option.integrator = opt.integrator
    parent.option.gravity = opt.gravity
    parent.option.disableflags = opt.disableflags
    prefixes = tuple(f"e{k}/" for k in range(n))
    for prefix in prefixes:
        child = plant.spec.copy()
        child.option.timestep = opt.timestep  # the step set on the compiled model (no attach conflict)
        parent.attach(child, prefix=prefix, frame=parent.worldbody.add_frame())
    return plant_from_model(compile_spec(parent, f"{plant.source} x{n}"), plant.spec, f"{plant.source} x{n}", prefixes)


_QPOS_SIZE = {mujoco.mjtJoint.mjJNT_FREE: 7, mujoco.mjtJoint.mjJNT_BALL: 4, mujoco.mjtJoint.mjJNT_SLIDE: 1,
              mujoco.mjtJoint.mjJNT_HINGE: 1}


def engine_qpos_columns(replicated: mujoco.MjModel, prefix: str, single: mujoco.MjModel) -> np.ndarray:
    """Indices into the replicated model's qpos that give one engine's qpos in the single-engine model's
    order (joints matched by name, `prefix` + name), so one instance can be posed on the single model."""
    cols = []
    for j in range(single.njnt):
        name = mujoco.mj_id2name(single, mujoco.mjtObj.mjOBJ_JOINT, j)
        k = mujoco.mj_name2id(replicated, mujoco.mjtObj.mjOBJ_JOINT, prefix + name)
        if k < 0:
            raise ModelError(f"replicated model: expected joint {prefix + name!r}, found none")
        adr = replicated.jnt_qposadr[k]
        cols.extend(range(adr, adr + _QPOS_SIZE[mujoco.mjtJoint(single.jnt_type[j])]))
    return np.array(cols, dtype=int)


@jitable
def pitch_of(r02, r22):
    """Pitch (rotation about the world y axis), rad, from the orientation's entries R[0, 2] and R[2, 2]."""
    return atan2(r02, r22)


def pitch_angle(xmat: np.ndarray):
    """Pitch (rotation about the world y axis), rad, from row-major 3x3 orientations: one 9-vector, or
    an (N, 9) array for N bodies."""
    return pitch_of(xmat[..., 2], xmat[..., 8])


# ---- the model's settable values (parameter registry names model.<kind>.<element>.<attribute>) ----

def _element(spec: mujoco.MjSpec, kind: str, name: str, full: str):
    getter = {"body": spec.body, "joint": spec.joint, "tendon": spec.tendon, "custom": spec.numeric}[kind]
    el = getter(name)
    if el is None:
        raise ModelError(f"{full}: expected a {'numeric' if kind == 'custom' else kind} named {name!r} in the model, "
                         f"found none")
    return el


def _moving_bodies(spec: mujoco.MjSpec):
    return [b for b in spec.bodies if b.name and b.joints]


def model_values(spec: mujoco.MjSpec) -> dict[str, float]:
    """Every settable value of the model, by registry name: moving bodies' mass, pitch inertia and centre
    of mass; joints' stiffness, damping and position; tendons' stiffness and damping; <custom> numerics."""
    out = {}
    for b in _moving_bodies(spec):
        out.update({f"model.body.{b.name}.mass": float(b.mass), f"model.body.{b.name}.pitch_inertia": float(b.inertia[1]),
                    f"model.body.{b.name}.com_x": float(b.ipos[0]), f"model.body.{b.name}.com_z": float(b.ipos[2])})
    for j in spec.joints:
        out.update({f"model.joint.{j.name}.stiffness": float(j.stiffness[0]),
                    f"model.joint.{j.name}.damping": float(j.damping[0]),
                    f"model.joint.{j.name}.pos_x": float(j.pos[0]), f"model.joint.{j.name}.pos_z": float(j.pos[2])})
    for t in spec.tendons:
        out.update({f"model.tendon.{t.name}.stiffness": float(t.stiffness[0]),
                    f"model.tendon.{t.name}.damping": float(t.damping[0])})
    for n in spec.numerics:
        if len(n.data) == 1:
            out[f"model.custom.{n.name}"] = float(n.data[0])
    return out


def set_model_value(spec: mujoco.MjSpec, name: str, value: float) -> None:
    """Change one model value in the MjSpec by its registry name (see model_values); the body's roll and
    yaw inertia scale with its pitch inertia, so the inertia stays physical."""
    parts = name.split(".")
    if len(parts) != 4 and not (len(parts) == 3 and parts[1] == "custom"):
        raise ModelError(f"{name}: expected model.<body|joint|tendon>.<element>.<attribute> or model.custom.<name>")
    kind, element = parts[1], parts[2]
    el = _element(spec, kind, element, name)
    if kind == "custom":
        el.data = [value]
        return
    attr = parts[3]
    setters = {
        ("body", "mass"): lambda: setattr(el, "mass", value),
        ("body", "pitch_inertia"): lambda: setattr(el, "inertia", el.inertia * (value / el.inertia[1])),
        ("body", "com_x"): lambda: setattr(el, "ipos", [value, el.ipos[1], el.ipos[2]]),
        ("body", "com_z"): lambda: setattr(el, "ipos", [el.ipos[0], el.ipos[1], value]),
        ("joint", "stiffness"): lambda: setattr(el, "stiffness", [value, *el.stiffness[1:]]),
        ("joint", "damping"): lambda: setattr(el, "damping", [value, *el.damping[1:]]),
        ("joint", "pos_x"): lambda: setattr(el, "pos", [value, el.pos[1], el.pos[2]]),
        ("joint", "pos_z"): lambda: setattr(el, "pos", [el.pos[0], el.pos[1], value]),
        ("tendon", "stiffness"): lambda: setattr(el, "stiffness", [value, *el.stiffness[1:]]),
        ("tendon", "damping"): lambda: setattr(el, "damping", [value, *el.damping[1:]]),
    }
    if (kind, attr) not in setters:
        raise ModelError(f"{name}: expected one of the {kind} attributes "
                         f"{', '.join(a for k, a in setters if k == kind)}, got {attr!r}")
    setters[(kind, attr)]()
