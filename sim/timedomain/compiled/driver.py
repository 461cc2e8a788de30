"""The compiled kernel's driver: lanes, slots, per-copy model values, the shrinking tail, the results.

A worker owns replicated models of its own (`Lanes`: a model of L engines, its data and each lane's
addresses).  Its instances queue longest first; each lane runs one at a time.  When the kernel
reports an instance finished (or failed), the driver collects it, resets that lane's engine alone
(its joint state, forces, its own model values) and hands it the next instance -- MuJoCo never steps
a finished engine for long: once the queue is empty and at most half the lanes run, the running
engines move, state and all, to a model of just that many engines.

Per-instance structural values live in the replicated model: each lane's copy gets the values of its
instance's own plant (the body, joint, dof, tendon and actuator arrays and qpos0 of that engine's
block, copied from the instance's compiled single-engine model) and `mj_setConst` brings the derived
constants along; the copy then steps exactly as that single-engine model would (checked when a
variant first enters a model).  Instances whose plants differ in anything else (a geometry) run in
separate groups.  An idle lane holds its engine at rest.
"""

from __future__ import annotations

import copy
import dataclasses
import threading
from collections import deque

import mujoco
import numpy as np

from engine_gimbal.sim.executor import Progress
from engine_gimbal.sim.plant.mjcf import Plant, replicate
from engine_gimbal.sim.plant.setup import PlantRecipe
from engine_gimbal.sim.timedomain.batch import Instance, InstanceRun, check_batch
from engine_gimbal.sim.timedomain.cosim import (
    END_STOP_REASON,
    FAULT_REASONS,
    MUJOCO_FAULTS,
    Fault,
    TimeSeries,
    _mujoco_warnings_muted,
    mujoco_reason,
    step_times,
    whole_rate,
)

from . import layout as L
from .encode import instance_row, max_sections, rest_of
from .kernel import advance
from .plan import best_lanes, shrinks_to

PER_COPY = ("body", "jnt", "dof", "tendon", "actuator")  # element kinds whose arrays a lane's copy has of its own
QPOS_FIELDS = ("qpos0", "qpos_spring")
FREE_FIELDS = ("numeric_data",)  # model data MuJoCo does not read (the <custom> values: per-instance in the rows)
CHUNK_CYCLES = 500  # the kernel returns at least this often (progress, Ctrl-C)
REASONS = {L.ANGLE: FAULT_REASONS["angle"], L.PRESSURE: FAULT_REASONS["pressure"], L.VELOCITY: FAULT_REASONS["velocity"],
           L.NON_FINITE: FAULT_REASONS["non_finite"], L.CONTROL: FAULT_REASONS["control"]}


def _count(model: mujoco.MjModel, kind: str) -> int:
    return {"body": model.nbody, "jnt": model.njnt, "dof": model.nv, "tendon": model.ntendon, "actuator": model.nu,
            "qpos": model.nq}[kind]


def _float_fields(model: mujoco.MjModel) -> dict[str, str]:
    """Every float array of the model -> its element kind ('' for none of PER_COPY / qpos)."""
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        try:
            value = getattr(model, name)
        except Exception:  # noqa: BLE001  (properties that need arguments or are not arrays)
            continue
        if not isinstance(value, np.ndarray) or value.dtype.kind != "f" or value.ndim == 0:
            continue
        kind = next((k for k in PER_COPY if name.startswith(k + "_") and value.shape[0] == _count(model, k)), "")
        out[name] = "qpos" if name in QPOS_FIELDS else kind
    return out


def signature(plant: Plant) -> bytes:
    """Everything of a single-engine model that must be equal for two plants to share lanes: its
    structure (every integer array) and every float array that is not a lane's own (PER_COPY, qpos)."""
    m = plant.model
    own = _float_fields(m)
    parts = []
    for name in sorted(dir(m)):
        if name.startswith("_") or name in FREE_FIELDS:
            continue
        try:
            value = getattr(m, name)
        except Exception:  # noqa: BLE001
            continue
        if isinstance(value, np.ndarray) and value.dtype.kind in "iuf" and value.size:
            if not own.get(name, ""):
                parts.append(name.encode() + np.ascontiguousarray(value).tobytes())
    for group in ("opt",):
        opt = getattr(m, group)
        parts.append(repr([(k, getattr(opt, k)) for k in dir(opt) if not k.startswith("_")
                           and isinstance(getattr(opt, k), (int, float))]).encode())
    return b"".join(parts)


class Lanes:
    """A private replicated model of n engines (lanes), its data, and each lane's addresses and blocks."""

    def __init__(self, base: Plant, n: int, base_recipe: PlantRecipe):
        if n == 1:
            plant = dataclasses.replace(base, model=copy.deepcopy(base.model))
        else:
            plant = replicate(base, n)
        self.plant, self.n, self.model = plant, n, plant.model
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.data, self.scratch = mujoco.MjData(self.model), mujoco.MjData(self.model)
        single = base.model
        self.blocks = {kind: [self._start(kind, k, single) for k in range(n)] for kind in (*PER_COPY, "qpos")}
        self.sizes = {kind: _count(single, kind) - (1 if kind == "body" else 0) for kind in (*PER_COPY, "qpos")}
        lane = np.zeros((n, L.NLANE), np.int64)
        for k, e in enumerate(plant.engines):
            q0, v0 = self.blocks["qpos"][k], self.blocks["dof"][k]
            lane[k] = (e.rod_qpos, e.rod_dof, e.actuator, e.measured_body, e.gimbal_dof, q0, q0 + single.nq, v0,
                       v0 + single.nv)
        self.lane = lane
        self.variant = [base_recipe] * n  # whose model values each lane's copy holds
        self.fields = _float_fields(self.model)
        self.warn_seen = np.zeros(len(MUJOCO_FAULTS), np.int64)
        # the copies start as the base model's own replicas: nothing to check until another variant enters (and a
        # running lane's rod and gimbal damping carry the friction's implicit slope, which no check could match)
        self.dirty, self.checked = False, {(k, base_recipe) for k in range(n)}

    def _start(self, kind: str, k: int, single: mujoco.MjModel) -> int:
        """The first index of engine k's block of `kind` (bodies: after the world)."""
        if self.n == 1:
            return 1 if kind == "body" else 0
        prefix = f"e{k}/"
        obj = {"body": mujoco.mjtObj.mjOBJ_BODY, "jnt": mujoco.mjtObj.mjOBJ_JOINT, "tendon": mujoco.mjtObj.mjOBJ_TENDON,
               "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR}
        if kind in ("dof", "qpos"):
            j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, prefix + mujoco.mj_id2name(single, obj["jnt"], 0))
            return int(self.model.jnt_dofadr[j] if kind == "dof" else self.model.jnt_qposadr[j])
        first = 1 if kind == "body" else 0
        count = _count(single, kind)
        start = mujoco.mj_name2id(self.model, obj[kind], prefix + mujoco.mj_id2name(single, obj[kind], first))
        for i in range(first, count):  # the copy's block is contiguous and in the single model's order
            assert mujoco.mj_name2id(self.model, obj[kind], prefix + mujoco.mj_id2name(single, obj[kind], i)) == start + i - first
        return start

    def _slices(self, kind: str, k: int) -> tuple[slice, slice]:
        start, size = self.blocks[kind][k], self.sizes[kind]
        first = 1 if kind == "body" else 0
        return slice(start, start + size), slice(first, first + size)

    def hold_variant(self, k: int, recipe: PlantRecipe) -> None:
        """Give lane k's copy the model values of `recipe`'s plant (mj_setConst follows in `settle`)."""
        if self.variant[k] == recipe:
            return
        single = recipe.build().model
        for name, kind in self.fields.items():
            if kind:
                here, there = self._slices(kind, k)
                getattr(self.model, name)[here] = getattr(single, name)[there]
        self.variant[k] = recipe
        self.dirty = True

    def settle(self) -> None:
        """mj_setConst after per-copy values changed (on scratch data: it overwrites qpos), and on a
        variant's first entry a check that its copies now equal its own compiled model."""
        if not self.dirty:
            return
        mujoco.mj_setConst(self.model, self.scratch)
        self.dirty = False
        for k, recipe in enumerate(self.variant):
            if (k, recipe) in self.checked:
                continue
            single = recipe.build().model
            for name, kind in self.fields.items():
                if kind:
                    here, there = self._slices(kind, k)
                    if not np.array_equal(getattr(self.model, name)[here], getattr(single, name)[there]):
                        raise RuntimeError(f"compiled engine: per-copy model value {name} of lane {k} differs from "
                                           f"its own model after mj_setConst")
            self.checked.add((k, recipe))

    def place(self, k: int, qpos: np.ndarray, rod_force: float, gimbal_torque: float, p_row: np.ndarray) -> None:
        """Lane k's engine at a joint state `qpos` at rest, its own forces and dampings."""
        d, m = self.data, self.model
        q, v = self._slices("qpos", k)[0], self._slices("dof", k)[0]
        d.qpos[q] = qpos
        d.qvel[v] = 0.0
        d.qacc_warmstart[v] = 0.0
        d.qfrc_applied[v] = 0.0
        a = self._slices("actuator", k)[0]
        d.ctrl[a] = 0.0
        lane = self.lane[k]
        d.ctrl[lane[L.ACT]] = rod_force
        d.qfrc_applied[lane[L.GIMBAL_V]] = gimbal_torque
        m.dof_damping[lane[L.ROD_V]] = p_row[L.ROD_DAMPING]
        m.dof_damping[lane[L.GIMBAL_V]] = p_row[L.GIMBAL_DAMPING]

    def move_from(self, other: Lanes, k_other: int, k: int) -> None:
        """Lane k takes over lane k_other's engine of another model: its values, its whole state."""
        self.hold_variant(k, other.variant[k_other])
        for kind, names in (("qpos", ("qpos",)), ("dof", ("qvel", "qacc_warmstart", "qfrc_applied"))):
            here, there = self._slices(kind, k)[0], other._slices(kind, k_other)[0]
            for name in names:
                getattr(self.data, name)[here] = getattr(other.data, name)[there]
        here, there = self._slices("actuator", k)[0], other._slices("actuator", k_other)[0]
        self.data.ctrl[here] = other.data.ctrl[there]
        here, there = self._slices("dof", k)[0], other._slices("dof", k_other)[0]
        self.model.dof_damping[here] = other.model.dof_damping[there]

    def arrays(self) -> tuple:
        m, d = self.model, self.data
        warn = d.warning
        return (m._address, d._address, d.qpos, d.qvel, d.ctrl, d.xmat, d.qfrc_applied, m.dof_damping, warn.number,
                warn.lastinfo, self.warn_seen)


def _warn_widths(lanes: Lanes) -> np.ndarray:
    """Per MUJOCO_FAULTS warning, the width of one engine's block its info indexes (cosim's rule)."""
    single_nq, single_nv = lanes.sizes["qpos"], lanes.sizes["dof"]
    nu = lanes.model.nu // lanes.n
    return np.array([single_nq if w == mujoco.mjtWarning.mjWARN_BADQPOS else nu if w == mujoco.mjtWarning.mjWARN_BADCTRL
                     else single_nv for w in MUJOCO_FAULTS], np.int64)


class _Batch:
    """The encoded instances of one group and their record buffers."""

    def __init__(self, instances: list[Instance], h: float, dt: float, substeps: int):
        n = len(instances)
        self.instances, self.h, self.dt, self.substeps = instances, h, dt, substeps
        depth = max_sections(instances, h)
        self.sos = np.zeros((n, 4, depth, L.SOS_WIDTH))
        self.nsos = np.zeros((n, 4), np.int64)
        self.P = np.array([instance_row(inst, h, dt, substeps, self.sos[i], self.nsos[i])
                           for i, inst in enumerate(instances)])
        self.cycles = np.array([i.cycles for i in instances], np.int64)
        self.row0 = np.concatenate([[0], np.cumsum(self.cycles)[:-1]]).astype(np.int64)
        self.rec = np.empty((int(self.cycles.sum()), L.NSIG))
        self.qrow0, self.qrec = self._rows([i.record_qpos for i in instances], self.cycles,
                                           instances[0].plant.build().model.nq)
        self.srow0, self.srec = self._rows([i.record_steps for i in instances], self.cycles * substeps + 1, L.NSTEP)
        self.rest = [rest_of(i.plant) for i in instances]

    @staticmethod
    def _rows(wanted, rows, width):
        start, total = np.full(len(wanted), -1, np.int64), 0
        for k, w in enumerate(wanted):
            if w:
                start[k], total = total, total + int(rows[k])
        return start, np.full((total, width), np.nan)

    def args(self) -> tuple:
        return (self.P, self.sos, self.nsos, self.cycles, self.rec, self.row0, self.qrec, self.qrow0, self.srec,
                self.srow0)


class _Run:
    """One group's run through its lanes (see the module docstring)."""

    def __init__(self, batch: _Batch, base: Plant, base_recipe: PlantRecipe, lanes: int):
        self.b = batch
        self.base, self.base_recipe = base, base_recipe
        self.models: dict[int, Lanes] = {}
        self.lanes = self._model(lanes)
        n = lanes
        self.li = np.zeros((n, L.NLI), np.int64)
        self.li[:, L.INST] = -1
        self.lf = np.zeros((n, L.NLF))
        self.ss = np.zeros((n, 4, batch.sos.shape[2], 2))
        self.ring = np.zeros((n, int(batch.P[:, L.LAG].max()) + 2))
        self.faults: list[list[Fault]] = [[] for _ in batch.instances]
        self.ended = np.zeros(len(batch.instances), np.int64)  # cycles run by each finished instance
        self.fatal = np.zeros(len(batch.instances), bool)

    def _model(self, n: int) -> Lanes:
        if n not in self.models:
            self.models[n] = Lanes(self.base, n, self.base_recipe)
        return self.models[n]

    def start(self, k: int, i: int) -> None:
        """Lane k takes instance i."""
        b, lanes = self.b, self.lanes
        inst, p = b.instances[i], b.P[i]
        lanes.hold_variant(k, inst.plant)
        lanes.place(k, b.rest[i].qpos, 0.0, inst.gimbal_torque_nm, p)
        self.li[k] = 0
        self.li[k, L.INST] = i
        for c in range(4):
            self.li[k, L.PRIMED + c] = 0 if p[L.START + c] else 1
        self.lf[k] = 0.0
        self.lf[k, L.SPOOL:L.PB + 1] = p[L.INIT:L.INIT + 4]
        self.ss[k] = 0.0
        self.ring[k] = 0.0
        if b.srow0[i] >= 0:
            d = lanes.data
            b.srec[b.srow0[i]] = (p[L.INIT], p[L.INIT + 2], p[L.INIT + 3], d.qpos[lanes.lane[k, L.ROD_Q]], 0.0,
                                  inst.supply_profile(0.0), 0.0)

    def idle(self, k: int) -> None:
        """Lane k holds its engine at rest (its copy's own static equilibrium)."""
        recipe = self.lanes.variant[k]
        rest = rest_of(recipe)
        row = np.zeros(L.NP)
        single = recipe.build()
        row[L.ROD_DAMPING] = single.model.dof_damping[single.engines[0].rod_dof]
        row[L.GIMBAL_DAMPING] = single.model.dof_damping[single.engines[0].gimbal_dof]
        self.lanes.place(k, rest.qpos, rest.rod_force, 0.0, row)
        self.li[k] = 0
        self.li[k, L.INST] = -1

    def events(self, rate: int) -> list[int]:
        """Faults and finished instances after a kernel return; returns the lanes that came free."""
        h, freed = self.b.h, []
        for k in np.flatnonzero(self.li[:, L.EVENT]):
            i, event, cyc = int(self.li[k, L.INST]), int(self.li[k, L.EVENT]), int(self.li[k, L.CYC])
            t = cyc / rate if rate else cyc * h
            if event & L.FATAL:
                why = int(self.li[k, L.REASON])
                text = (mujoco_reason(MUJOCO_FAULTS[why - L.MUJOCO], int(self.li[k, L.INFO])) if why >= L.MUJOCO
                        else REASONS[why])
                self.faults[i].append(Fault(0, t, text, True))
                self.fatal[i] = True
            elif event & L.END_STOP:
                self.faults[i].append(Fault(0, t, END_STOP_REASON, False))
            self.li[k, L.EVENT] = 0
            if event & (L.FATAL | L.FINISHED):
                self.ended[i] = cyc
                self.li[k, L.INST] = -1
                freed.append(int(k))
        return freed

    def shrink(self) -> None:
        """Move the running engines to a model of just that many."""
        active = np.flatnonzero(self.li[:, L.INST] >= 0)
        old, new = self.lanes, self._model(len(active))
        for kn in range(new.n):
            new.hold_variant(kn, old.variant[active[kn]])
        new.settle()
        mujoco.mj_resetData(new.model, new.data)
        new.warn_seen[:] = 0
        for kn, ko in enumerate(active):
            new.move_from(old, int(ko), kn)
        self.lanes = new
        self.li, self.lf, self.ss, self.ring = (a[active].copy() for a in (self.li, self.lf, self.ss, self.ring))

    def go(self, order: list[int], report: Progress | None, share: float, offset: float) -> None:
        b = self.b
        queue = deque(order)
        lanes = self.lanes
        mujoco.mj_resetData(lanes.model, lanes.data)
        for k in range(lanes.n):
            if queue:
                self.start(k, queue.popleft())
            else:
                self.idle(k)
        lanes.settle()
        rate = whole_rate(b.h) or 0
        total = float(b.cycles.sum())
        kinds = np.array([int(w) for w in MUJOCO_FAULTS], np.int64)
        while (self.li[:, L.INST] >= 0).any():
            if not queue and shrinks_to(int((self.li[:, L.INST] >= 0).sum()), self.lanes.n):
                self.shrink()
            lanes = self.lanes
            advance(*lanes.arrays(), kinds, _warn_widths(lanes), lanes.lane, self.li, self.lf, self.ss, self.ring,
                    *b.args(), b.substeps, b.h, b.dt, rate, CHUNK_CYCLES)
            for k in self.events(rate):
                if queue:
                    self.start(k, queue.popleft())
                else:
                    self.idle(k)
            self.lanes.settle()
            if report is not None:
                running = self.li[self.li[:, L.INST] >= 0, L.CYC].sum()
                report(offset + share * (float(self.ended.sum()) + float(running)) / total)

    def results(self) -> list[InstanceRun]:
        b = self.b
        out = []
        for i, inst in enumerate(b.instances):
            c = inst.cycles
            rows = b.rec[b.row0[i]:b.row0[i] + c]
            if self.fatal[i]:
                rows[max(int(self.ended[i]) - 1, 0):] = np.nan  # from the cycle in which it went wrong
            series = TimeSeries(step_times(0, c, b.h), {name: rows[:, k:k + 1].copy() for k, name in enumerate(L.SIGNALS)},
                                b.qrec[b.qrow0[i]:b.qrow0[i] + c].copy() if b.qrow0[i] >= 0 else None)
            steps = None
            if b.srow0[i] >= 0:
                n = c * b.substeps + 1
                s = b.srec[b.srow0[i]:b.srow0[i] + n]
                steps = TimeSeries(step_times(0, n, b.dt), {name: s[:, k:k + 1].copy()
                                                            for k, name in enumerate(L.STEP_SIGNALS)})
            out.append(InstanceRun(series, steps, tuple(self.faults[i])))
        return out


def _groups(instances: list[Instance]) -> list[list[int]]:
    """Instances whose plants can share lanes (equal `signature`), in order of first appearance."""
    keys: dict[PlantRecipe, bytes] = {}
    groups: dict[bytes, list[int]] = {}
    for k, inst in enumerate(instances):
        if inst.plant not in keys:
            keys[inst.plant] = signature(inst.plant.build())
        groups.setdefault(keys[inst.plant], []).append(k)
    return list(groups.values())


def run(instances: list[Instance], control_period: float, report: Progress | None = None,
        lanes: int | None = None) -> list[InstanceRun]:
    """The compiled co-simulation of a batch (sim.timedomain.batch.run_instances' engine "compiled")."""
    check_batch(instances, control_period)
    dt = instances[0].plant.build().model.opt.timestep
    ratio = control_period / dt
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ValueError(f"co-simulation: expected the control period to be a whole number of physics steps, "
                         f"got {control_period} s / {dt} s = {ratio:.6g}")
    substeps = round(ratio)
    out: list[InstanceRun | None] = [None] * len(instances)
    groups = _groups(instances)
    weights = [sum(instances[k].cycles for k in g) for g in groups]
    offset = 0.0
    for group, weight in zip(groups, weights):
        part = [instances[k] for k in group]
        recipes = [i.plant for i in part]
        base_recipe = max(set(recipes), key=recipes.count)
        order = sorted(range(len(part)), key=lambda k: -part[k].cycles)
        n_lanes = best_lanes([i.cycles for i in part])[0] if lanes is None else max(1, min(lanes, len(part)))
        r = _Run(_Batch(part, control_period, dt, substeps), base_recipe.build(), base_recipe, n_lanes)
        share = weight / sum(weights)
        if threading.current_thread() is threading.main_thread():
            with _mujoco_warnings_muted():
                r.go(order, report, share, offset)
        else:  # the caller mutes MuJoCo's warning lines (process-wide) around its threads
            r.go(order, report, share, offset)
        offset += share
        for k, res in zip(group, r.results()):
            out[k] = res
    return out
