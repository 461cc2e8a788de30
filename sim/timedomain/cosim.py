"""Co-simulation: MuJoCo mechanics, hydraulic ODE and a digital controller, N engines in lockstep.

Timing: the controller runs every control period h (1 ms by default).  At each cycle the rod
sensor (X_p), the chamber pressures and the supply pressure are sampled, the controller computes
its output v (m), and the valve current i = v K_o A_p / K_qi (plus any injected current) is held
(zero-order hold) for the `substeps` physics steps of the cycle.  Each physics step: rod force from
the current pressures and rod velocity -> MuJoCo mj_step (implicitfast) -> hydraulic step with the
new rod position and velocity (hydraulics.Stepper: exact spool update, explicit Euler pressures;
together a symplectic split of the oil-column oscillator, stable for omega dt < 2 for the fastest
rod mode, see configs/default.toml for the figure at the default step).

Seal friction is linearly implicit: its slope c = dF_f/dv >= 0 at the step's velocity goes to MuJoCo
as the rod joint's damping (which implicitfast integrates implicitly), the rest F_f(v) - c v as force.
So a kilonewton of Coulomb friction regularized over millimetres per second -- a slope of 1e6 N s/m on
a 14 kg rod, far beyond what an explicit force survives at 1e-4 s -- neither chatters nor diverges.
The gimbal bearing's friction under thrust (plant.load) goes the same way onto the gimbal joint.
The run starts from the plant's static equilibrium (plant.statics: the structure deflected under
thrust and misalignment, the rod force that holds it).

Instances are the N engines of one replicated MjModel (plant.mjcf.replicate); the hydraulics and
the controller are numpy arrays over N, so one engine is simply N = 1.  The sources -- command X_c(t),
supply P_s(t), injected current i(t) -- are given to the constructor; what is kept of the run is a
`Recorder`'s business.  Times are exact: cycle k starts at k h.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Protocol

import mujoco
import numpy as np

from engine_gimbal.hydraulics import HydraulicParams, HydraulicState, Stepper, holding_state, rest_state
from engine_gimbal.hydraulics.actuator import piston_force, pressure_force, seal_friction
from engine_gimbal.jitable import jitable
from engine_gimbal.sim.config import Load
from engine_gimbal.sim.plant.load import bearing_friction
from engine_gimbal.sim.plant.mjcf import Plant, pitch_angle
from engine_gimbal.sim.plant.setup import equilibrium
from engine_gimbal.sim.signals import controller_key
from engine_gimbal.sim.timedomain.measures import END_STOP_FRACTION
from engine_gimbal.sim.timedomain.supply import ConstantSupply, SupplyProfile

Source = Callable[[float], np.ndarray]  # t (s) -> values of shape (N,)

# A state beyond these bounds is diverging, whatever the physics: the no-load rod velocity is ~0.7 m/s,
# the chambers never exceed the supply by much, the gimbal moves by degrees.
MAX_ROD_SPEED_M_S = 50.0
MAX_PRESSURE_OVER_SUPPLY = 10.0
MAX_ANGLE_RAD = 1.0
MUJOCO_HUGE = 1e10  # MuJoCo's own "huge value" (mjMAXVAL): a control or state beyond it is refused by mj_step
W = mujoco.mjtWarning
MUJOCO_FAULTS = (W.mjWARN_BADQPOS, W.mjWARN_BADQVEL, W.mjWARN_BADQACC, W.mjWARN_BADCTRL)
# why an instance failed (the watchdog's checks, in the order a later one overrides an earlier one)
FAULT_REASONS = {
    "angle": f"gimbal angle beyond {MAX_ANGLE_RAD:g} rad (diverging)",
    "pressure": f"chamber pressure beyond {MAX_PRESSURE_OVER_SUPPLY:g}x supply (diverging)",
    "velocity": f"rod velocity beyond {MAX_ROD_SPEED_M_S:g} m/s (diverging)",
    "non_finite": "non-finite state (NaN or inf)",
    "control": f"rod force beyond {MUJOCO_HUGE:g} N or non-finite (diverging)",
}
END_STOP_REASON = "rod on its end stop (the command did not ask for it)"


def mujoco_reason(warning, info: int) -> str:
    """The fault text of one of MuJoCo's MUJOCO_FAULTS warnings with its info (the offending index)."""
    return f"MuJoCo: {mujoco.mju_warningText(warning, info)}"


def step_times(first: int, n: int, step: float) -> np.ndarray:
    """The times k step (s) of steps k = first .. first + n - 1, each one rounding from the exact value:
    k / rate when the rate 1/step is a whole number of Hz (so the 2999th millisecond is 2.999, not
    2.9990000000000001 as k * 0.001 gives), else k * step.  Never a running sum."""
    k = first + np.arange(n)
    rate = whole_rate(step)
    return k * step if rate is None else k / rate


def whole_rate(step: float) -> int | None:
    """1/step (Hz) if it is a whole number, else None."""
    rate = round(1.0 / step)
    return rate if rate >= 1 and abs(rate * step - 1.0) < 1e-12 else None


def delay_split(delay: float, control_period: float, dt: float, substeps: int) -> tuple[int, int, float]:
    """A computation delay (s) as (whole control cycles queued, the physics step of the cycle in which the
    current switches, the time into that step, s; 0: at its start)."""
    whole = int(np.floor(delay / control_period + 1e-12))
    rest = max(delay - whole * control_period, 0.0)
    step = min(int(np.floor(rest / dt + 1e-12)), substeps - 1)
    tau = rest - step * dt
    return whole, step, 0.0 if tau <= 1e-12 * dt else tau


@jitable
def implicit_friction(base, friction, slope, velocity):
    """(force, c): the explicit force base - F(v) + c v and the slope c = max(dF/dv, 0) that MuJoCo
    integrates implicitly as joint damping (seal and bearing friction, see the module docstring)."""
    c = np.maximum(slope, 0.0)
    return base - friction + c * velocity, c


@dataclass(frozen=True)
class Fault:
    """Something that went wrong in one instance: when (s), why, and whether its result is lost (fatal:
    a diverging or non-finite state, MuJoCo's own instability warnings) or only to be reported (a rod on
    its end stop the command did not ask for)."""

    instance: int
    time_s: float
    reason: str
    fatal: bool


class Controller(Protocol):
    """What the co-simulation calls once per control cycle (engine_gimbal.control's controllers)."""

    signals: dict

    def reset(self) -> None: ...

    def step(self, x_c, x_p, p_load, p_supply) -> np.ndarray: ...


@dataclass
class TimeSeries:
    """Recorded signals, each an array of shape (n_samples, N) (names: sim.signals); `time` shape
    (n_samples,), s.  qpos (n_samples, model nq), when recorded, is the whole model's joint state at
    each sample: what a 3-D view needs to pose every body."""

    time: np.ndarray
    signals: dict
    qpos: np.ndarray | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    def instance(self, j: int, rows=slice(None), qpos_columns=None) -> TimeSeries:
        """Instance j alone (signals of shape (n, 1)), optionally a range of rows and the qpos columns
        of that engine."""
        qpos = None
        if self.qpos is not None:
            qpos = self.qpos[rows] if qpos_columns is None else self.qpos[rows][:, qpos_columns]
        return TimeSeries(self.time[rows], {k: v[rows, j:j + 1] for k, v in self.signals.items()}, qpos)


class CoSimulation:
    """N engines, their hydraulics and one vectorized controller, stepped together."""

    def __init__(self, plant: Plant, hyd: HydraulicParams, controller: Controller, current_per_metre: float,
                 control_period: float, command: Source, *, supply: SupplyProfile | None = None, limiter=None,
                 injection: Source | None = None, end_stop_expected: bool = False, delay: float = 0.0,
                 load: Load | None = None):
        """command(t): X_c (m); injection(t): current added to the controller's output (A), a test signal
        the DSP adds before its output stage; limiter: an optional control.CommandLimiter applied to X_c
        before the controller; current_per_metre: A per metre of controller output
        (plant.setup.current_per_metre); end_stop_expected: the command drives the rod onto its end stop
        on purpose (not reported); delay: the computation delay (s) from the cycle's sampling instant to
        the moment its current reaches the coil (any value >= 0: whole cycles are queued, the fraction
        switches inside a physics step, split there exactly); load: the fired engine's bearing friction
        (the thrust itself is in the plant's model)."""
        model = plant.model
        dt = model.opt.timestep
        ratio = control_period / dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(f"co-simulation: expected the control period to be a whole number of physics steps, "
                             f"got {control_period} s / {dt} s = {ratio:.6g}")
        self.plant, self.hyd, self.controller, self.limiter = plant, hyd, controller, limiter
        self.command, self.injection = command, injection
        self.n = plant.n_engines
        self.substeps = round(ratio)
        self.dt, self.h = dt, control_period
        self._rate = whole_rate(control_period)
        self.supply = supply or ConstantSupply(hyd.supply_pressure)
        self.stepper = Stepper(hyd, dt)
        self.current_per_metre = current_per_metre
        if not (delay >= 0.0 and np.isfinite(delay)):
            raise ValueError(f"co-simulation: expected a computation delay >= 0 s, got {delay!r}")
        self.delay = delay
        # cycles between a demand and the cycle in which it reaches the coil; the step and the time (s) into
        # it at which the current switches (0: at its start)
        self._lag, self._switch_step, self._switch_tau = delay_split(delay, control_period, dt, self.substeps)
        self.data = mujoco.MjData(model)
        self._rod_q = np.array([e.rod_qpos for e in plant.engines])
        self._rod_v = np.array([e.rod_dof for e in plant.engines])
        self._act = np.array([e.actuator for e in plant.engines])
        self._rod_damping = model.dof_damping[self._rod_v].copy()  # the model's; the friction's slope goes on top
        self.load = Load() if load is None else load
        self._gimbal_v = np.array([e.gimbal_dof for e in plant.engines])
        self._gimbal_damping = model.dof_damping[self._gimbal_v].copy()
        self._bearing = self.load.bearing_torque > 0.0
        self._body = np.array([e.measured_body for e in plant.engines])
        self._rest = equilibrium(plant)
        self._rod_load = self._rest.rod_force
        n = self.n
        self._qpos_blocks = np.arange(model.nq).reshape(n, model.nq // n)  # replicate's copies are contiguous
        self._dof_blocks = np.arange(model.nv).reshape(n, model.nv // n)
        self.end_stop_expected = end_stop_expected
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)  # a diverging copy must not reset all
        self.reset()

    def reset(self) -> None:
        mujoco.mj_resetData(self.plant.model, self.data)
        self.data.qpos[:] = self._rest.qpos
        mujoco.mj_forward(self.plant.model, self.data)
        p_s0 = self.supply(0.0)
        if p_s0 >= 0.5 * self.hyd.supply_pressure:  # start at the equilibrium that holds the rod's weight
            hold, _ = holding_state(self.hyd, self._rod_load, p_s0)
            self.hstate = HydraulicState(*(np.repeat(getattr(hold, k), self.n) for k in HydraulicState.NAMES))
        else:  # unpowered start (supply ramp): pressures at rest of whatever supply there is
            self.hstate = rest_state(self.hyd, self.n, p_s0)
        self.current = np.zeros(self.n)
        self.current_controller = np.zeros(self.n)
        self.current_demand = np.zeros(self.n)
        self._demands = [np.zeros(self.n)] * (self._lag + 2)  # the last demands, oldest first
        self.x_c = np.zeros(self.n)
        self.p_supply = np.full(self.n, p_s0)
        self.cycle = 0  # control cycles done since reset; the time is cycle * h
        self.faults: list[Fault] = []
        self.dead = np.zeros(self.n, bool)  # instances isolated after a fatal fault
        self._on_stop = np.zeros(self.n, bool)
        self._warnings_seen = [int(self.data.warning[w].number) for w in MUJOCO_FAULTS]
        self.controller.reset()
        if self.limiter is not None:
            self.limiter.reset()

    @property
    def time(self) -> float:
        """The start of the current control cycle, s (exact, see step_times)."""
        return self.cycle * self.h if self._rate is None else self.cycle / self._rate

    def measured_pitch(self) -> np.ndarray:
        """Pitch of each engine's measured body at the current qpos, rad."""
        mujoco.mj_kinematics(self.plant.model, self.data)
        return pitch_angle(self.data.xmat[self._body])

    def signals(self) -> dict:
        """The recorded signals at this instant (sim.signals names), arrays of shape (N,)."""
        d, hs = self.data, self.hstate
        vel = d.qvel[self._rod_v].copy()
        pitch = self.measured_pitch()
        out = {"x_c": self.x_c, "x_p": d.qpos[self._rod_q].copy(), "x_l1": self.plant.arm * pitch,
               "gimbal_angle": pitch, "current": self.current, "current_controller": self.current_controller,
               "current_demand": self.current_demand,
               "spool": hs.spool, "p_a": hs.p_a, "p_b": hs.p_b, "p_supply": self.p_supply,
               "rod_force": piston_force(hs.p_a, hs.p_b, vel, self.hyd), "rod_velocity": vel}
        out.update({controller_key(k): v for k, v in self.controller.signals.items()})
        return out

    def run(self, duration: float, recorder: Recorder | None = None,
            on_cycle: Callable[[int, int], None] | None = None) -> TimeSeries:
        """Advance by `duration` s (a whole number of control cycles); returns what `recorder` kept
        (default: every signal once per cycle, sampled at the start of the cycle)."""
        cycles = int(round(duration / self.h))
        recorder = CycleRecorder() if recorder is None else recorder
        recorder.start(self, cycles)
        qpos, rq, kpm = self.data.qpos, self._rod_q, self.current_per_metre
        damping = self.plant.model.dof_damping
        self._applied = self.data.qfrc_applied[self._gimbal_v].copy()  # any torque set from outside stays
        try:
            with _mujoco_warnings_muted():
                for k in range(cycles):
                    self._cycle(qpos, rq, kpm, recorder)
                    if on_cycle is not None:
                        on_cycle(k + 1, cycles)
        finally:  # the model is shared (linearization): leave it as found
            damping[self._rod_v] = self._rod_damping
            damping[self._gimbal_v] = self._gimbal_damping
            self.data.qfrc_applied[self._gimbal_v] = self._applied
        return recorder.result(self)

    def _cycle(self, qpos, rq, kpm, recorder) -> None:
        """One control cycle: sample, control, hold the current over the physics steps, watch the state."""
        t = self.time
        x_p = qpos[rq].copy()
        self.p_supply = np.full(self.n, self.supply(t))
        x_c = np.broadcast_to(np.asarray(self.command(t), float), (self.n,))
        self.x_c = x_c if self.limiter is None else self.limiter.step(x_c)
        v = self.controller.step(self.x_c, x_p, self.hstate.p_a - self.hstate.p_b, self.p_supply)
        self.current_controller = np.asarray(v, float) * kpm
        demand = self.current_controller if self.injection is None else self.current_controller + self.injection(t)
        if self.dead.any():
            demand = np.where(self.dead, 0.0, demand)
        self.current_demand = demand
        self._demands = [*self._demands[1:], demand]
        self._before, self._after = self._demands[-self._lag - 2], self._demands[-self._lag - 1]
        at_start = self._switch_step == 0 and self._switch_tau == 0.0
        self.current = self._after if at_start else self._before  # the coil current as the cycle starts
        recorder.cycle(self)
        self._physics(t, recorder.step if recorder.per_step else None)
        self.cycle += 1
        self._watch()

    def _rod_drive(self, p_a, p_b, v) -> tuple[np.ndarray, np.ndarray]:
        """(force, c): the explicit rod force A_p (P_A - P_B) - B_v v - (F_f(v) - c v) and the friction
        slope c >= 0 MuJoCo integrates implicitly as rod damping (see the module docstring)."""
        hyd = self.hyd
        f, slope = seal_friction(v, hyd)
        return implicit_friction(pressure_force(p_a, p_b, v, hyd.piston_area, hyd.viscous_friction), f, slope, v)

    def _watch(self) -> None:
        """Per-instance faults at the end of a cycle: a non-finite or diverging state or a MuJoCo
        instability warning (fatal: the instance is isolated, so its state cannot spread into the
        others through the shared solver), a rod on its end stop (reported once)."""
        d, hs, n = self.data, self.hstate, self.n
        qp, qv, vel = d.qpos[self._qpos_blocks], d.qvel[self._dof_blocks], d.qvel[self._rod_v]
        p_max = MAX_PRESSURE_OVER_SUPPLY * max(self.hyd.supply_pressure, float(np.max(self.p_supply)))
        why = np.full(n, "", dtype=object)
        why[np.abs(self.measured_pitch()) > MAX_ANGLE_RAD] = FAULT_REASONS["angle"]
        why[(hs.p_a > p_max) | (hs.p_b > p_max)] = FAULT_REASONS["pressure"]
        why[np.abs(vel) > MAX_ROD_SPEED_M_S] = FAULT_REASONS["velocity"]
        finite = (np.isfinite(qp).all(1) & np.isfinite(qv).all(1) & np.isfinite(hs.p_a) & np.isfinite(hs.p_b)
                  & np.isfinite(hs.spool))
        why[~finite] = FAULT_REASONS["non_finite"]
        why[~(np.abs(d.ctrl[self._act]) < MUJOCO_HUGE)] = FAULT_REASONS["control"]
        widths = {W.mjWARN_BADQPOS: self._qpos_blocks.shape[1], W.mjWARN_BADCTRL: self.plant.model.nu // n}
        for k, w in enumerate(MUJOCO_FAULTS):
            info = d.warning[w]
            if info.number > self._warnings_seen[k]:
                self._warnings_seen[k] = int(info.number)
                engine = min(int(info.lastinfo) // widths.get(w, self._dof_blocks.shape[1]), n - 1)
                why[engine] = mujoco_reason(w, info.lastinfo)
        new = (why != "") & ~self.dead
        for j in np.flatnonzero(new):
            self.faults.append(Fault(int(j), self.time, str(why[j]), True))
            self._isolate(int(j))
        if not self.end_stop_expected:
            stop = (np.abs(d.qpos[self._rod_q]) >= END_STOP_FRACTION * self.plant.half_stroke) & ~self._on_stop & ~self.dead
            for j in np.flatnonzero(stop):
                self.faults.append(Fault(int(j), self.time, END_STOP_REASON, False))
            self._on_stop |= stop

    def _isolate(self, j: int) -> None:
        """Take instance j out of the run: its engine back to rest and its current to zero from now on."""
        d = self.data
        d.qpos[self._qpos_blocks[j]] = self._rest.qpos[self._qpos_blocks[j]]
        d.qvel[self._dof_blocks[j]] = 0.0
        d.qacc_warmstart[self._dof_blocks[j]] = 0.0
        rest = rest_state(self.hyd, 1)
        for name in HydraulicState.NAMES:
            getattr(self.hstate, name)[j] = getattr(rest, name)[0]
        self.dead[j] = True

    def _physics(self, t0: float, after_step: Callable[[CoSimulation, float], None] | None) -> None:
        """The substeps of one control cycle: force -> mj_step -> hydraulics, the coil current held at the
        previous demand until the delay's switching instant and at this cycle's after it."""
        m, d, supply, dt = self.plant.model, self.data, self.supply, self.dt
        qpos, qvel, ctrl, damping = d.qpos, d.qvel, d.ctrl, m.dof_damping
        rq, rv, act, advance = self._rod_q, self._rod_v, self._act, self.stepper.advance
        before, after, js, tau = self._before, self._after, self._switch_step, self._switch_tau
        own = self._rod_damping
        hs = self.hstate
        spool, rate, p_a, p_b = hs.spool, hs.spool_rate, hs.p_a, hs.p_b
        bearing, gv, applied = self._bearing, self._gimbal_v, d.qfrc_applied
        for j in range(self.substeps):
            ctrl[act], c = self._rod_drive(p_a, p_b, qvel[rv])
            damping[rv] = own + c
            if bearing:  # linearly implicit like the seal: slope as damping, the rest as torque
                torque, slope = bearing_friction(self.load, qvel[gv])
                applied[gv], cg = implicit_friction(self._applied, torque, slope, qvel[gv])
                damping[gv] = self._gimbal_damping + cg
            mujoco.mj_step(m, d)
            p_s = supply(t0 + (j + 1) * dt)
            current = after if j > js or (j == js and tau == 0.0) else before
            switch = (tau, after) if j == js and tau > 0.0 else None
            spool, rate, p_a, p_b = advance(spool, rate, p_a, p_b, current, qpos[rq], qvel[rv], p_s, switch)
            if after_step is not None:
                self.hstate = HydraulicState(spool, rate, p_a, p_b)
                after_step(self, p_s)
        self.hstate = HydraulicState(spool, rate, p_a, p_b)


@contextmanager
def _mujoco_warnings_muted():
    """MuJoCo's own warning lines (and its MUJOCO_LOG.TXT) stay quiet during a run: the watchdog reads
    the warning counters and reports each fault once, in the run's status."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


class Recorder(Protocol):
    """What a run keeps: `cycle` is called at the start of every control cycle, `step` (if per_step)
    after every physics step, `result` once at the end."""

    per_step: bool

    def start(self, sim: CoSimulation, cycles: int) -> None: ...

    def cycle(self, sim: CoSimulation) -> None: ...

    def step(self, sim: CoSimulation, p_supply: float) -> None: ...

    def result(self, sim: CoSimulation) -> TimeSeries: ...


class CycleRecorder:
    """Every signal once per control cycle, sampled at the start of the cycle; optionally the whole
    model's qpos (for a 3-D view)."""

    per_step = False

    def __init__(self, qpos: bool = False):
        self.keep_qpos = qpos

    def start(self, sim: CoSimulation, cycles: int) -> None:
        first = sim.signals()
        self._rows = {k: np.empty((cycles, sim.n)) for k in first}
        self._qpos = np.empty((cycles, sim.plant.model.nq)) if self.keep_qpos else None
        self._t0, self._row = sim.cycle, 0

    def cycle(self, sim: CoSimulation) -> None:
        row = self._row
        for k, v in sim.signals().items():
            self._rows[k][row] = v
        if self._qpos is not None:
            self._qpos[row] = sim.data.qpos
        self._row = row + 1

    def step(self, sim: CoSimulation, p_supply: float) -> None:
        raise NotImplementedError("CycleRecorder records per cycle only")

    def result(self, sim: CoSimulation) -> TimeSeries:
        """The samples; an instance's samples from a fatal fault on are NaN (what it did then is lost)."""
        n = self._row
        time = step_times(self._t0, n, sim.h)
        signals = {k: v[:n] for k, v in self._rows.items()}
        for f in sim.faults:
            if f.fatal:
                lost = time >= f.time_s - sim.h - 1e-12  # the cycle in which it went wrong
                for v in signals.values():
                    v[lost, f.instance] = np.nan
        return TimeSeries(time, signals, None if self._qpos is None else self._qpos[:n])


class StepRecorder:
    """The hydraulic state, the rod's position and velocity and the supply after every physics step
    (and at the start): what an independent oil balance needs.  Signals: spool, p_a, p_b, x_p,
    rod_velocity, p_supply, current, each of shape (n_steps + 1, N); time exact (s)."""

    per_step = True
    NAMES = ("spool", "p_a", "p_b", "x_p", "rod_velocity", "p_supply", "current")

    def start(self, sim: CoSimulation, cycles: int) -> None:
        self._rows = {k: np.empty((cycles * sim.substeps + 1, sim.n)) for k in self.NAMES}
        self._t0, self._row = sim.cycle * sim.substeps, 0
        self._put(sim, sim.p_supply)

    def _put(self, sim: CoSimulation, p_supply) -> None:
        d, hs, row = sim.data, sim.hstate, self._row
        for k, v in (("spool", hs.spool), ("p_a", hs.p_a), ("p_b", hs.p_b), ("x_p", d.qpos[sim._rod_q]),
                     ("rod_velocity", d.qvel[sim._rod_v]), ("p_supply", p_supply), ("current", sim.current)):
            self._rows[k][row] = v
        self._row = row + 1

    def cycle(self, sim: CoSimulation) -> None:
        self._rows["current"][self._row - 1] = sim.current  # the current held over the steps that follow

    def step(self, sim: CoSimulation, p_supply: float) -> None:
        self._put(sim, p_supply)

    def result(self, sim: CoSimulation) -> TimeSeries:
        n = self._row
        return TimeSeries(step_times(self._t0, n, sim.dt), {k: v[:n] for k, v in self._rows.items()})
