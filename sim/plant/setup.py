"""One entry point from files to a ready plant: model + config + preset -> Setup, resolved once.

A `Setup` is what every run needs and nothing re-reads: the validated configuration, the compiled
plant (with the config's physics step), the hydraulic parameters (config values merged with the
model's calibrated ones), the controller preset and the resolved parameter set (every registered
value with the layer that set it: defaults < model file < config overlay < --set).  Model values set
above the file go into the MjSpec before it is compiled.  Functions here derive plant constants.
"""

from __future__ import annotations

import hashlib
import json
import threading
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from engine_gimbal import resources
from engine_gimbal.control import ControllerSpec, select_preset
from engine_gimbal.hydraulics import HydraulicParams, null_point_coefficients
from engine_gimbal.sim import params
from engine_gimbal.sim.config import MODEL_FILE, Config, Load, Setting, load_config
from engine_gimbal.sim.errors import InputError, wrap_parameter_errors
from engine_gimbal.sim.plant.load import apply_thrust
from engine_gimbal.sim.plant.mjcf import (
    GIMBAL_JOINT,
    Plant,
    engine_qpos_columns,
    load_spec,
    model_values,
    plant_from_spec,
    replicate,
    set_model_value,
)
from engine_gimbal.sim.plant.statics import Equilibrium, OperatingPoint, operating_equilibrium, static_equilibrium


@dataclass(frozen=True)
class ParameterSet:
    """Every registered value of a run, resolved: value (SI), the layer that set it, and what that implies."""

    values: dict  # name -> value
    origins: dict  # name -> layer
    layers: tuple[str, ...]  # lowest first
    warnings: tuple[str, ...]  # values set above the defaults outside their plausible range
    modified_model: tuple[str, ...]  # model values changed from the model file's

    @property
    def sha256(self) -> str:
        """Hash of the resolved set (names and values), so runs can be told apart by what they ran."""
        return hashlib.sha256(json.dumps(self.values, sort_keys=True).encode()).hexdigest()

    def overridden(self) -> dict:
        """name -> layer of the values set above the defaults and the model file."""
        return {k: o for k, o in self.origins.items() if not o.startswith(("defaults", MODEL_FILE))}


@dataclass(frozen=True)
class Setup:
    config: Config
    plant: Plant  # one engine
    hydraulics: HydraulicParams
    preset: ControllerSpec
    parameters: ParameterSet

    @property
    def current_per_metre(self) -> float:
        """k_i = K_o A_p / K_qi of the preset, A per metre of controller output."""
        return current_per_metre(self.hydraulics, self.preset.open_loop_gain_rad_s)

    def replicated(self, n: int) -> Plant:
        """n copies of the engine in one model (see plant.mjcf.replicate)."""
        return replicate(self.plant, n)

    @property
    def recipe(self) -> PlantRecipe:
        """How to build this setup's plant again (in a worker process, or with per-instance values)."""
        return PlantRecipe(self.plant.source, self.config.model_settings, self.config.load,
                           self.config.simulation.physics_step)


@dataclass(frozen=True)
class PlantRecipe:
    """How to build a single-engine plant, anywhere and as often as needed (picklable, hashable): the
    model file, the model values set above it (in order), the load (its thrust goes into the MjSpec;
    its bearing friction is the co-simulation's) and the physics step (s).  `build` compiles it once
    per process; the plant it returns is shared, so whoever changes its model puts it back."""

    source: str
    model_settings: tuple[Setting, ...] = ()
    load: Load = Load()
    physics_step: float | None = None

    def build(self) -> Plant:
        with _PLANTS_LOCK:
            if self not in _PLANTS:
                plant, _, _ = _model_with(Path(self.source), self.model_settings, self.load)
                if self.physics_step is not None:
                    plant.model.opt.timestep = self.physics_step
                _PLANTS[self] = plant
            return _PLANTS[self]

    def with_values(self, settings: tuple[Setting, ...] = (), load: Load | None = None) -> PlantRecipe:
        """This recipe with more model values (applied after its own) and optionally another load."""
        return PlantRecipe(self.source, self.model_settings + tuple(settings), self.load if load is None else load,
                           self.physics_step)


_PLANTS: dict[PlantRecipe, Plant] = {}  # PlantRecipe.build's plants, by recipe
_PLANTS_LOCK = threading.Lock()


def hydraulics_for(config: Config, plant: Plant) -> HydraulicParams:
    """Config values merged with the model's calibrated ones (each chosen in exactly one place)."""
    clash = sorted(set(config.hydraulics) & set(plant.hydraulic_values))
    if clash:
        raise InputError(f"config [hydraulics]: {clash[0]!r} is calibrated per model and lives in the MJCF <custom>, "
                         f"not in the config")
    with wrap_parameter_errors(""):
        return HydraulicParams(**config.hydraulics, half_stroke=plant.half_stroke, **plant.hydraulic_values)


def _model_with(path: Path, settings: tuple[Setting, ...], load: Load) -> tuple[Plant, dict, tuple[str, ...]]:
    """The model file with `settings` and the load's thrust applied through its MjSpec: the compiled
    plant, the layer of every model value, and the names of the values changed."""
    spec = load_spec(path)
    known = model_values(spec)
    origins = dict.fromkeys(known, MODEL_FILE)
    for s in settings:
        if s.name not in known:
            raise InputError(f"{s.origin} {s.name}: expected a value this model has ({path.name} has no such element "
                             f"or attribute; `--show-config` lists them)")
        set_model_value(spec, s.name, s.value)
        origins[s.name] = s.origin
    changed = tuple(dict.fromkeys(s.name for s in settings))
    apply_thrust(spec, load, str(path))
    return plant_from_spec(spec, str(path)), origins, changed


def load_setup(model_path: str | Path | None = None, config_path: str | Path | None = None,
               preset: str | None = None, sets: tuple[Setting, ...] = ()) -> Setup:
    """Read, validate and join the model, the configuration (defaults, overlay, `sets`) and a controller
    preset (default: the config's [control] preset); the config's physics step governs, not the MJCF's."""
    config = load_config(config_path, tuple(sets))
    path = Path(resources.model_path() if model_path is None else model_path)
    plant, model_origins, changed = _model_with(path, config.model_settings, config.load)
    hyd = hydraulics_for(config, plant)
    plant.model.opt.timestep = config.simulation.physics_step
    with _PLANTS_LOCK:  # the recipe of this very plant builds it again only in another process
        _PLANTS.setdefault(PlantRecipe(plant.source, config.model_settings, config.load,
                                       config.simulation.physics_step), plant)
    with wrap_parameter_errors(""):
        spec = select_preset(config.control, preset)
    values = {**config.values, **model_values(plant.spec)}
    origins = {**config.origins, **model_origins}
    warnings = tuple(w for name, origin in origins.items() if not origin.startswith(("defaults", MODEL_FILE))
                     for w in [params.implausible(name, values[name])] if w)
    return Setup(config, plant, hyd, spec, ParameterSet(values, origins, config.layers, warnings, changed))


def current_per_metre(hyd: HydraulicParams, open_loop_gain: float) -> float:
    """k_i = K_o A_p / K_qi, A per metre of controller output: the rod velocity is K_o v at null."""
    return open_loop_gain * hyd.piston_area / null_point_coefficients(hyd).flow_gain_per_current


def total_inertia(plant: Plant) -> float:
    """Rigid-body inertia of everything the gimbal carries, about the gimbal axis, kg m^2 (mass matrix entry)."""
    m = plant.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    gimbal_dof = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, GIMBAL_JOINT)]
    return float(full[gimbal_dof, gimbal_dof])


def hydraulic_natural_frequency(plant: Plant, hyd: HydraulicParams) -> float:
    """sqrt(K_h / M), K_h = beta A_p^2 (1/V_A + 1/V_B) at mid-stroke, M = J / R^2 (rad/s)."""
    mass = total_inertia(plant) / plant.arm**2
    return float(np.sqrt(null_point_coefficients(hyd).oil_column_stiffness / mass))


def equilibrium(plant: Plant, point: OperatingPoint | None = None) -> Equilibrium:
    """The plant at rest with its rods at mid-stroke (plant.statics): every engine's joints deflected
    under its loads and the rod force holding it.  A replicated plant's copies are identical, so one
    engine is solved and its qpos placed in every copy.  `point` (one engine only): rest at an
    operating point instead (an offset rod or gimbal angle, a held hinge moment)."""
    if point is not None and not point.is_default:
        if plant.n_engines != 1:
            raise ValueError(f"an operating point: expected a single-engine plant, got {plant.n_engines} engines")
        e = plant.engines[0]
        return operating_equilibrium(plant.model, e.rod_dof, e.actuator, e.gimbal_dof, point, plant.half_stroke)
    if plant.n_engines == 1:
        e = plant.engines[0]
        return static_equilibrium(plant.model, e.rod_dof, e.actuator)
    single = plant_from_spec(plant.spec, plant.source)
    one = equilibrium(single)
    qpos = plant.model.qpos0.copy()
    prefixes = [f"e{k}/" for k in range(plant.n_engines)]
    for prefix in prefixes:
        qpos[engine_qpos_columns(plant.model, prefix, single.model)] = one.qpos
    return Equilibrium(qpos, one.rod_force)


def static_rod_force(plant: Plant) -> float:
    """Rod force that holds the engine at rest at mid-stroke, N (positive extends): its own weight,
    plus what the thrust's misalignment asks for."""
    return equilibrium(plant).rod_force
