"""A batch of engine instances: each one engine's whole run described as data, run by either engine.

An `Instance` holds everything that may differ from one engine to the next: its plant (a PlantRecipe,
so per-instance structural values and thrust are model values of its own), hydraulic parameters,
controller preset, computation delay, command and injection sources, supply history, command limits
and length in control cycles.  `run_instances` runs a list of them and returns, per instance, what a
`CycleRecorder` (and, if asked, a `StepRecorder`) would have kept of it alone:

* engine "compiled" (default): the compiled kernel (sim.timedomain.compiled): engines in lanes of one
  replicated model, a finished instance's slot taken by the next, per-copy structural values;
* engine "reference": the numpy loop (cosim.CoSimulation), instances with equal parameters side by side
  in batches of similar length (`plan_batches`); it also runs any Python source callable.

Both give the same numbers (tests/test_kernel.py checks them bit for bit), and an instance's result
does not depend on which others share its batch, its lane or its worker.  Jobs go to an executor
(sim.executor): the compiled kernel releases the GIL and runs on threads, the numpy loop on processes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from engine_gimbal.control import CommandLimiter, ControllerSpec, build_controller
from engine_gimbal.hydraulics import HydraulicParams
from engine_gimbal.sim.config import CommandLimits
from engine_gimbal.sim.errors import wrap_parameter_errors
from engine_gimbal.sim.executor import Executor, Progress, local_executor
from engine_gimbal.sim.plant.mjcf import replicate
from engine_gimbal.sim.plant.setup import PlantRecipe, Setup, current_per_metre
from engine_gimbal.sim.timedomain.cosim import CoSimulation, CycleRecorder, Fault, StepRecorder, TimeSeries
from engine_gimbal.sim.timedomain.sources import Waveform, off
from engine_gimbal.sim.timedomain.supply import ConstantSupply, SupplyChange

ENGINES = ("compiled", "reference")
DEFAULT_ENGINE = "compiled"
BATCH_SPREAD = 2.0  # the numpy loop's batches: the longest instance at most this many times the shortest


@dataclass(frozen=True)
class Instance:
    """One engine's run (picklable).  command: X_c (m) and injection: current added to the controller's
    (A), each a one-instance Waveform or None (off); supply: None for the nominal supply pressure;
    limits: the command limiter (None: none); delay_s: the computation delay (s); gimbal_torque_nm: a
    steady external torque on the gimbal joint (a hinge-moment test load, N m); end_stop_expected: the
    command drives the rod onto its end stop on purpose (not reported); record_qpos: keep the engine's
    joint state per cycle; record_steps: also keep the StepRecorder's signals after every physics step."""

    plant: PlantRecipe
    hydraulics: HydraulicParams
    controller: ControllerSpec
    cycles: int
    command: Waveform | None = None
    injection: Waveform | None = None
    supply: ConstantSupply | SupplyChange | None = None
    limits: CommandLimits | None = None
    delay_s: float = 0.0
    end_stop_expected: bool = False
    gimbal_torque_nm: float = 0.0
    record_qpos: bool = False
    record_steps: bool = False

    def __post_init__(self):
        if not (isinstance(self.cycles, (int, np.integer)) and self.cycles >= 1):
            raise ValueError(f"instance: expected at least one control cycle, got {self.cycles!r}")
        for name in ("command", "injection"):
            w = getattr(self, name)
            if w is not None and (not isinstance(w, Waveform) or len(w) != 1):
                raise ValueError(f"instance {name}: expected a one-instance Waveform or None, got {w!r}")
        if not (self.delay_s >= 0.0 and math.isfinite(self.delay_s)):
            raise ValueError(f"instance: expected a computation delay >= 0 s, got {self.delay_s!r}")

    @property
    def current_per_metre(self) -> float:
        """A per metre of controller output (plant.setup.current_per_metre) of this preset and valve."""
        return current_per_metre(self.hydraulics, self.controller.open_loop_gain_rad_s)

    @property
    def supply_profile(self):
        return ConstantSupply(self.hydraulics.supply_pressure) if self.supply is None else self.supply


def instance_of(setup: Setup, cycles: int, **values) -> Instance:
    """An instance with a setup's plant, hydraulics, preset, command limits and delay; `values` are
    the other Instance fields (command, injection, supply, ...) or replace these."""
    base = dict(plant=setup.recipe, hydraulics=setup.hydraulics, controller=setup.preset, cycles=int(cycles),
                limits=setup.config.command, delay_s=setup.config.control_delay)
    return Instance(**{**base, **values})


@dataclass
class InstanceRun:
    """One instance's result: `series` what a CycleRecorder keeps (signals of shape (cycles, 1); qpos
    (cycles, the engine's nq) if asked), `steps` a StepRecorder's (if asked), and its faults (instance
    = its index in the batch).  Samples from a fatal fault's cycle on are NaN."""

    series: TimeSeries
    steps: TimeSeries | None = None
    faults: tuple[Fault, ...] = field(default=())


def plan_batches(durations: np.ndarray, spread: float = BATCH_SPREAD) -> list[np.ndarray]:
    """Group instance indices, longest first, so that within a batch the longest is at most `spread` x
    the shortest."""
    order = np.argsort(-np.asarray(durations, float), kind="stable")
    groups, current = [], [order[0]]
    for i in order[1:]:
        if durations[current[0]] <= spread * durations[i]:
            current.append(i)
        else:
            groups.append(np.array(current))
            current = [i]
    groups.append(np.array(current))
    return groups


def check_batch(instances, control_period: float) -> None:
    """ValueError unless the instances can share a run: one physics step, a whole number of steps per
    control period."""
    if not instances:
        raise ValueError("instances: expected at least one, got none")
    steps = {i.plant.physics_step for i in instances}
    if len(steps) != 1:
        raise ValueError(f"instances: expected one physics step for the batch, got {sorted(map(str, steps))}")


@dataclass(frozen=True)
class InstancesJob:
    """Executor job: some of a batch's instances on one engine (`indices` into the batch)."""

    indices: tuple[int, ...]
    instances: tuple[Instance, ...]
    control_period: float
    engine: str
    lanes: int | None = None

    @property
    def cost(self) -> float:
        return float(sum(i.cycles for i in self.instances))

    def __call__(self, report: Progress) -> list[InstanceRun]:
        if self.engine == "compiled":
            from engine_gimbal.sim.timedomain.compiled import run_compiled

            return run_compiled(list(self.instances), self.control_period, report, self.lanes)
        return run_reference(list(self.instances), self.control_period, report)


def run_instances(instances, control_period: float, engine: str = DEFAULT_ENGINE, executor: Executor | None = None,
                  progress: Progress | None = None, workers: int | None = None) -> list[InstanceRun]:
    """Run a batch of instances on `engine` (see the module docstring), spread over the executor's
    workers (default: a local executor with `workers`, default the machine's cores); results in the
    instances' order, their faults numbered by batch index."""
    instances = list(instances)
    if engine not in ENGINES:
        raise ValueError(f"engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
    check_batch(instances, control_period)
    if executor is None:
        executor = local_executor(workers, threads=engine == "compiled")
    jobs = plan_jobs(instances, control_period, engine, executor.workers)
    out: list[InstanceRun | None] = [None] * len(instances)
    for job, runs in zip(jobs, executor.map(jobs, progress)):
        for k, run in zip(job.indices, runs):
            run.faults = tuple(Fault(k, f.time_s, f.reason, f.fatal) for f in run.faults)
            out[k] = run
    return out


def plan_jobs(instances: list[Instance], control_period: float, engine: str, workers: int) -> list[InstancesJob]:
    """The jobs of a batch: for the compiled kernel one per worker (balanced by the lane plan), for the
    numpy loop one per batch of equal parameters and similar length (longest first)."""
    if engine == "compiled":
        from engine_gimbal.sim.timedomain.compiled.plan import plan_workers

        parts = plan_workers([i.cycles for i in instances], workers)
        return [InstancesJob(tuple(p.indices), tuple(instances[k] for k in p.indices), control_period, engine, p.lanes)
                for p in parts]
    jobs = []
    for group in _reference_groups(instances):
        for batch in plan_batches(np.array([instances[k].cycles for k in group], float)):
            idx = tuple(int(group[k]) for k in batch)
            jobs.append(InstancesJob(idx, tuple(instances[k] for k in idx), control_period, engine))
    return sorted(jobs, key=lambda j: -max(i.cycles for i in j.instances))


def _reference_key(inst: Instance) -> tuple:
    """What instances must share to run side by side in one CoSimulation."""
    return (inst.plant, inst.hydraulics, inst.controller, inst.supply_profile, inst.limits, inst.delay_s,
            inst.end_stop_expected, inst.gimbal_torque_nm, inst.record_steps)


def _reference_groups(instances: list[Instance]) -> list[list[int]]:
    groups: dict[tuple, list[int]] = {}
    for k, inst in enumerate(instances):
        groups.setdefault(_reference_key(inst), []).append(k)
    return list(groups.values())


class _BothRecorder:
    """A CycleRecorder and a StepRecorder over one run."""

    per_step = True

    def __init__(self, qpos: bool):
        self.cycles, self.steps = CycleRecorder(qpos), StepRecorder()

    def start(self, sim, cycles):
        self.cycles.start(sim, cycles)
        self.steps.start(sim, cycles)

    def cycle(self, sim):
        self.cycles.cycle(sim)
        self.steps.cycle(sim)

    def step(self, sim, p_supply):
        self.steps.step(sim, p_supply)

    def result(self, sim):
        return self.cycles.result(sim), self.steps.result(sim)


def run_reference(instances: list[Instance], control_period: float, report: Progress | None = None) -> list[InstanceRun]:
    """The numpy loop over a batch: instances with equal parameters side by side in one CoSimulation,
    batches of similar length one after another."""
    out: list[InstanceRun | None] = [None] * len(instances)
    batches = [[group[k] for k in batch] for group in _reference_groups(instances)
               for batch in plan_batches(np.array([instances[k].cycles for k in group], float))]
    total, done = float(sum(max(instances[k].cycles for k in b) * len(b) for b in batches)), 0.0
    for batch in batches:
        width = len(batch)
        tick = None if report is None else (lambda k, n, d=done, w=width: report((d + k * w) / total) if k % 200 == 0
                                             else None)
        for k, run in zip(batch, _reference_batch([instances[k] for k in batch], control_period, tick)):
            out[k] = run
        done += max(instances[k].cycles for k in batch) * width
    return out


def _reference_batch(instances: list[Instance], h: float, on_cycle) -> list[InstanceRun]:
    """Instances sharing their parameters (`_reference_key`) side by side in one CoSimulation."""
    first, n = instances[0], len(instances)
    plant = replicate(first.plant.build(), n)
    with wrap_parameter_errors(f"control preset {first.controller.name!r}"):
        controller = build_controller(first.controller, n, h)
    lim = first.limits
    limiter = None if lim is None else CommandLimiter(lim.stroke_limit, lim.rate_limit, h, n)
    command = Waveform.stack([i.command or off() for i in instances])
    injection = None
    if any(i.injection is not None for i in instances):
        injection = Waveform.stack([i.injection or off() for i in instances])
    sim = CoSimulation(plant, first.hydraulics, controller, first.current_per_metre, h, command,
                       supply=first.supply_profile, limiter=limiter, injection=injection,
                       end_stop_expected=first.end_stop_expected, delay=first.delay_s, load=first.plant.load)
    if first.gimbal_torque_nm:
        sim.data.qfrc_applied[[e.gimbal_dof for e in plant.engines]] = first.gimbal_torque_nm
    keep_qpos = any(i.record_qpos for i in instances)
    recorder = _BothRecorder(keep_qpos) if first.record_steps else CycleRecorder(qpos=keep_qpos)
    cycles = max(i.cycles for i in instances)
    result = sim.run(cycles * h, recorder, on_cycle=on_cycle)
    series, steps = result if first.record_steps else (result, None)
    nq = plant.model.nq // n
    runs = []
    for j, inst in enumerate(instances):
        c = inst.cycles
        qpos = series.qpos[:c, j * nq:(j + 1) * nq].copy() if inst.record_qpos else None
        own = TimeSeries(series.time[:c].copy(), {k: v[:c, j:j + 1].copy() for k, v in series.signals.items()}, qpos)
        own_steps = None
        if steps is not None:
            rows = c * sim.substeps + 1
            own_steps = TimeSeries(steps.time[:rows].copy(), {k: v[:rows, j:j + 1].copy()
                                                              for k, v in steps.signals.items()})
        end = c * h * (1 + 1e-12)  # a fault after the instance's own end is not its run's
        faults = tuple(Fault(0, f.time_s, f.reason, f.fatal) for f in sim.faults if f.instance == j and f.time_s <= end)
        runs.append(InstanceRun(own, own_steps, faults))
    return runs
