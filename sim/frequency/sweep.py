"""Stepped-sine sweeps of the co-simulation, the way a test engineer measures on the rig.

Each frequency is one engine instance; instances of similar duration run side by side in one
replicated MjModel (a batch), and batches run one after another, so the sweep pays for each
frequency roughly its own settling and measuring time, not the slowest one's.

Per instance: the command is X_c(t) = R sin(theta_a r(t) sin(omega t)) (gimbal angle through the real
geometry), r a half-cosine ramp over the first period.  After settling, amplitude and phase come from
a least-squares fit of [sin, cos, 1, t] over an integer number of periods of the 1 kHz samples
(single-bin correlation, exact also when the window is not a whole number of samples; the constant
and trend terms absorb drift of modes slower than the window, such as the integral path of the
`paper` preset).  Settling rule: at least `settle_periods` periods and at least the time in which
every oscillating closed-loop mode of the linearized loop has decayed to 0.5 % (see `settle_time`).

An instance is one frequency at one command amplitude: a family of amplitudes (or an amplitude
schedule over frequency) runs every (frequency, amplitude) pair as its own instance.  Beside the
simulated channels, two linear twins: `linearized`, the loop balanced at the instance's amplitude
(linear.balance: the describing functions of the gain band, limits, valve and friction at the amplitudes
the loop produces), and `small_signal`, the loop linearized at rest.

The pipeline: `resolve` (job -> SweepContext: setup, linearized plant, settle time, once) ->
`plan_batches` -> `run_batch` (phasors of each instance) -> `channels` (the responses) ->
`linearized`, `small_signal` (the twins).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from engine_gimbal.control import CommandLimiter, build_controller
from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.errors import InputError, wrap_parameter_errors
from engine_gimbal.sim.frequency.tables import AmplitudeSchedule
from engine_gimbal.sim.linear.balance import Balance, QuasiLinearLoop, gimbal_sine_fundamental
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.linear.loop import closed_loop_poles, linear_channels
from engine_gimbal.sim.linear.statespace import StateSpace, plant_modes
from engine_gimbal.sim.plant.mjcf import engine_qpos_columns
from engine_gimbal.sim.plant.setup import Setup, load_setup
from engine_gimbal.sim.sizing.budget import Capability, demand_of
from engine_gimbal.sim.timedomain.cosim import CoSimulation, CycleRecorder, Fault, TimeSeries
from engine_gimbal.sim.timedomain.measures import Envelope, envelope_of, limit_times, sine_fit
from engine_gimbal.sim.timedomain.sources import CurrentSine, GimbalSine, RampedSine, validate_frequencies

DEFAULT_FREQUENCIES = (2.0, 4.0, 6.28, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0,
                       110.0, 120.0, 130.0, 140.0, 150.0, 160.0)  # rad/s
DENSE_FREQUENCIES = tuple(float(w) for w in range(40, 251))  # rad/s, 1 rad/s steps for resonance work
CHANNELS = ("x_p", "x_l1", "structural", "open_loop", "open_loop_direct")
BATCH_SPREAD = 2.0  # within a batch the longest instance is at most this many times the shortest


@dataclass(frozen=True)
class SweepJob:
    """A picklable description of a sweep: the same job runs in-process or in worker processes.

    amplitude_deg: the command amplitude (gimbal angle, deg): one value, a tuple of values (a family: the
    whole grid at each, one curve per amplitude), or a tables.AmplitudeSchedule (one curve, the amplitude
    read off the schedule at each frequency).
    direct: run the current-injection twin of each frequency (open_loop_direct): True, False, or None
    for "when Eq. 29-32 cannot open the loop" (feedforward, gain switching, pressure feedback).
    sets: parameter values above the config (config.Setting: registered name, value, origin)."""

    model: str | None
    config: str | None
    preset: str | None
    frequencies_rad_s: tuple[float, ...] = DEFAULT_FREQUENCIES
    amplitude_deg: float | tuple[float, ...] | AmplitudeSchedule = 0.5
    measure_periods: int = 4
    settle_periods: int = 2
    direct: bool | None = None
    sets: tuple[Setting, ...] = ()


@dataclass(frozen=True)
class SweepContext:
    """A job resolved once: everything a batch, the linearized twins and the outputs need."""

    job: SweepJob
    setup: Setup
    frequencies: np.ndarray  # rad/s, the grid
    plant: StateSpace  # the linearized plant at rest (small signal), current -> X_p, X_L1, P_L
    settle_s: float  # the settling rule's least settling time
    direct: bool  # the current-injection twin runs
    direct_reason: str
    amplitudes_deg: np.ndarray  # (curves, frequencies): the command amplitude (gimbal angle, deg) of each instance
    loop: QuasiLinearLoop  # the loop with its describing functions (linear.balance), for the linearized twins

    @property
    def control_period(self) -> float:
        return self.setup.config.simulation.control_period

    @property
    def instance_omega(self) -> np.ndarray:
        """The frequency (rad/s) of each command-driven instance: the grid once per curve, curve by curve."""
        return np.tile(self.frequencies, self.amplitudes_deg.shape[0])

    @property
    def instance_amplitude_deg(self) -> np.ndarray:
        """The command amplitude (deg) of each command-driven instance (the order of instance_omega)."""
        return self.amplitudes_deg.ravel()

    @property
    def scheduled(self) -> bool:
        return isinstance(self.job.amplitude_deg, AmplitudeSchedule)

    def window(self, omega: float) -> tuple[float, float]:
        """(settle, measure) durations in s of the instance at omega (rad/s)."""
        period = 2 * np.pi / omega
        return max(self.job.settle_periods * period, self.settle_s), self.job.measure_periods * period

    def duration(self, omega: float) -> float:
        return sum(self.window(omega))


def resolve(job: SweepJob, setup: Setup | None = None) -> SweepContext:
    """Check the job and resolve it once: setup (unless given), grid, linearized plant, settle time."""
    setup = load_setup(job.model, job.config, job.preset, job.sets) if setup is None else setup
    h = setup.config.simulation.control_period
    freqs = np.array(validate_frequencies(job.frequencies_rad_s, h))
    amplitudes = _amplitudes(job.amplitude_deg, freqs)
    arm, stroke = setup.plant.arm, setup.plant.half_stroke
    limit = min(stroke, setup.config.command.stroke_limit)
    for amp in np.unique(amplitudes):
        amp_rad = np.radians(amp)
        if not (amp > 0 and arm * np.sin(min(amp_rad, np.pi / 2)) <= limit * (1 + 1e-9)):  # 8 deg itself
            raise InputError(f"sweep amplitude: expected 0 < amplitude with R sin(amplitude) within the "
                             f"{limit:.4f} m command stroke limit (half-stroke {stroke:.3f} m), got {float(amp)!r} deg")
    if job.measure_periods < 1 or job.settle_periods < 0:
        raise InputError(f"sweep periods: expected at least 1 measured and 0 settling periods, got "
                         f"{job.measure_periods} and {job.settle_periods}")
    plant = linear_plant(setup.plant, setup.hydraulics)
    ss = plant.small_signal
    pure = setup.preset.is_pure_error_feedback
    if job.direct is None:
        direct, why = (not pure, "asked for by default: Eq. 29-32 cannot open this preset's loop (feedforward, gain "
                                 "switching or pressure feedback)" if not pure else
                       "not run: Eq. 29-32 opens this preset's loop from X_p/X_c")
    else:
        direct, why = job.direct, "asked for" if job.direct else "turned off"
    with wrap_parameter_errors(f"control preset {setup.preset.name!r}"):
        loop = QuasiLinearLoop(setup, plant)
    return SweepContext(job, setup, freqs, ss, settle_time(ss, setup, h), direct, why, amplitudes, loop)


def _amplitudes(amplitude, freqs: np.ndarray) -> np.ndarray:
    """(curves, frequencies) command amplitudes (deg) of a job's amplitude_deg (see SweepJob)."""
    if isinstance(amplitude, AmplitudeSchedule):
        return amplitude.at(freqs)[None, :]
    values = amplitude if isinstance(amplitude, tuple) else (amplitude,)
    try:
        values = tuple(float(a) for a in values)
    except (TypeError, ValueError):
        raise InputError(f"sweep amplitude: expected a number of degrees, a tuple of them or an amplitude schedule, "
                         f"got {amplitude!r}") from None
    if not values or len(set(values)) != len(values) or not all(np.isfinite(values)):
        raise InputError(f"sweep amplitudes: expected distinct finite values, got {amplitude!r}")
    return np.repeat(np.array(values)[:, None], len(freqs), axis=1)


def settle_time(ss: StateSpace, setup: Setup, h: float, window_s: float = 0.1, residual: float = 0.005) -> float:
    """Settling time, s: every closed-loop mode decays to `residual` (0.5 %, i.e. 0.04 dB) of its start,
    5.3 time constants, except non-oscillating modes slower than the measuring window, whose drift the
    fit's constant and trend terms absorb (the integral path of `paper`).  Never less than 0.2 s.  A
    computation delay of a cycle or so moves these decay rates little and is left out."""
    z = closed_loop_poles(ss, setup.preset, setup.current_per_metre, h)
    sigma = -np.log(np.abs(z)) / h  # decay rates, 1/s
    omega_d = np.abs(np.angle(z)) / h  # oscillation frequencies, rad/s
    drift = (omega_d < 1e-6) & (sigma < 1.0 / window_s)
    rates = sigma[~drift]
    return float(max(0.2, np.log(1.0 / residual) / rates.min() if len(rates) else 0.2))


def plan_batches(durations: np.ndarray, spread: float = BATCH_SPREAD) -> list[np.ndarray]:
    """Group instance indices, longest first, so that within a batch the longest is at most `spread` x
    the shortest."""
    order = np.argsort(-durations, kind="stable")
    groups, current = [], [order[0]]
    for i in order[1:]:
        if durations[current[0]] <= spread * durations[i]:
            current.append(i)
        else:
            groups.append(np.array(current))
            current = [i]
    groups.append(np.array(current))
    return groups


@dataclass
class SweepTrace:
    """The time history of one command-driven instance of a sweep: signals of shape (n, 1) and qpos in
    the single-engine model's joint order (for a 3-D view); fitted over [settle_s, settle_s + measure_s)."""

    omega_rad_s: float
    series: TimeSeries
    settle_s: float
    measure_s: float


@dataclass
class BatchResult:
    """Phasors of one batch's instances (complex, by batch position) and its cost."""

    indices: np.ndarray
    phasors: dict  # "x_c", "x_p", "x_l1" (command-driven) and "u_before", "u_after" (injected twin)
    instance_steps: int
    trace: SweepTrace | None = None
    faults: tuple[tuple[str, Fault], ...] = ()  # (instance label, what went wrong); fatal ones leave NaN phasors
    limits: tuple[dict, ...] = ()  # by batch position: measures.limit_times over the measuring window (see
    # `window_limits`), the larger of the command-driven instance and its injection twin


class _Progress:
    """Turns a batch's cycle count into the sweep's done fraction (simulated time of all instances)."""

    def __init__(self, report: Callable[[float], None], done_s: float, total_s: float, durations: np.ndarray,
                 h: float):
        self.report, self.done_s, self.total_s, self.durations, self.h = report, done_s, total_s, durations, h

    def __call__(self, k: int, cycles: int) -> None:
        if k % 200 == 0:
            self.report(min((self.done_s + float(np.sum(np.minimum(self.durations, k * self.h)))) / self.total_s, 1.0))


def run_batch(ctx: SweepContext, idx: np.ndarray, trace_omega: float | None = None,
              on_cycle: Callable[[int, int], None] | None = None) -> BatchResult:
    """Run the instances ctx.frequencies[idx] side by side (each with its injection twin if ctx.direct)
    and fit their phasors; keep the whole history of the instance at trace_omega if it is in the batch."""
    setup, h = ctx.setup, ctx.control_period
    n, copies = len(idx), 2 if ctx.direct else 1
    freqs = ctx.instance_omega[idx]
    plant = setup.replicated(copies * n)
    with wrap_parameter_errors(f"control preset {setup.preset.name!r}"):
        controller = build_controller(setup.preset, n_instances=copies * n, dt=h)
    limiter = CommandLimiter(setup.config.command.stroke_limit, setup.config.command.rate_limit, h, copies * n)
    shape = RampedSine(np.tile(freqs, copies))
    driven = np.arange(copies * n) < n  # first n: command sines; next n: current injection
    amp_rad, arm = np.tile(np.radians(ctx.instance_amplitude_deg[idx]), copies), setup.plant.arm
    i_amp = injection_amplitude(arm, amp_rad, setup.current_per_metre)  # the current such a command error would ask for
    sim = CoSimulation(plant, setup.hydraulics, controller, setup.current_per_metre, h,
                       GimbalSine(shape, amp_rad, arm, driven), limiter=limiter,
                       injection=CurrentSine(shape, i_amp, ~driven) if ctx.direct else None,
                       delay=setup.config.control_delay, load=setup.config.load)
    durations = np.array([ctx.duration(w) for w in freqs])
    traced = None
    if trace_omega is not None:
        hits = np.flatnonzero(np.isclose(freqs, trace_omega, rtol=1e-9, atol=0.0))
        traced = int(hits[0]) if hits.size else None
    ts = sim.run(float(durations.max()), CycleRecorder(qpos=traced is not None), on_cycle=on_cycle)
    trace = None
    if traced is not None:
        cols = engine_qpos_columns(plant.model, f"e{traced}/", setup.plant.model) if copies * n > 1 else None
        settle, measure = ctx.window(float(freqs[traced]))
        trace = SweepTrace(float(freqs[traced]), ts.instance(traced, ts.time < durations[traced] - 1e-9, cols),
                           settle, measure)
    names = ("x_c", "x_p", "x_l1") + (("u_before", "u_after") if ctx.direct else ())
    phasors = {k: np.zeros(n, complex) for k in names}
    for j, w in enumerate(freqs):
        settle, measure = ctx.window(float(w))
        sel = (ts.time >= settle - 1e-9) & (ts.time < settle + measure - 1e-9)
        tt = ts.time[sel]
        for name in ("x_c", "x_p", "x_l1"):
            phasors[name][j] = sine_fit(tt, ts[name][sel, j], w)
        if ctx.direct:
            phasors["u_before"][j] = sine_fit(tt, ts["current_controller"][sel, n + j], w)
            phasors["u_after"][j] = sine_fit(tt, ts["current_demand"][sel, n + j], w)
    steps = copies * int(np.sum(np.round(durations / setup.plant.model.opt.timestep)))
    family = ctx.amplitudes_deg.shape[0] > 1
    amps = ctx.instance_amplitude_deg[idx]
    faults = tuple((f"{freqs[f.instance % n]:g} rad/s" + (f" at {amps[f.instance % n]:g} deg" if family else "")
                    + (" (current injection)" if f.instance >= n else ""), f) for f in sim.faults)
    for f in sim.faults:
        if f.fatal:  # the frequency's result is lost, whichever of its instances failed
            for v in phasors.values():
                v[f.instance % n] = np.nan
    limits = tuple(window_limits(ctx, ts, float(w), [j] + ([n + j] if ctx.direct else []))
                   for j, w in enumerate(freqs))
    return BatchResult(idx, phasors, steps, trace, faults, limits)


def window_limits(ctx: SweepContext, ts: TimeSeries, omega: float, columns: list[int]) -> dict:
    """Seconds at each limit (measures.limit_times) over the measuring window of the instance at omega,
    the largest over its `columns` (the command-driven instance and its twin), with the window's
    length `measure_s`: what the fitted phasor was measured under."""
    settle, measure = ctx.window(omega)
    sel = (ts.time >= settle - 1e-9) & (ts.time < settle + measure - 1e-9)
    env = envelope_of(ctx.setup)
    per = [limit_times({k: ts[k][sel, c] for k in ("current", "spool", "x_p", "p_a", "p_b")}, env, ctx.control_period)
           for c in columns]
    out = {k: max(p[k] for p in per) for k in per[0]}
    out["max_abs_current_a"] = float(max(np.nanmax(np.abs(ts["current"][sel, c]), initial=0.0) for c in columns))
    out["measure_s"] = float(measure)
    hyd = ctx.setup.hydraulics
    cap = Capability.of(hyd)
    demands = [demand_of(ts.time[sel], hyd.piston_area * (ts["p_a"][sel, c] - ts["p_b"][sel, c]),
                         ts["rod_velocity"][sel, c], cap) for c in columns if np.isfinite(ts["p_a"][sel, c]).all()]
    if demands:  # what the sizing of the worst frequency needs (sizing.budget.Demand)
        out["max_abs_rod_pressure_force_n"] = max(d.peak_force_n for d in demands)
        out["max_abs_rod_velocity_m_s"] = max(d.peak_velocity_m_s for d in demands)
        out["max_load_power_w"] = max(d.peak_load_power_w for d in demands)
        margin = min(d.load_line_margin for d in demands)
        out["load_line_margin"] = float(margin) if np.isfinite(margin) else None
    return out


def channels(phasors: dict) -> dict:
    """The sweep's complex responses from its instances' phasors (each over the sweep's grid); NaN where
    an instance failed."""
    with np.errstate(invalid="ignore", divide="ignore"):
        x_p, x_l1 = phasors["x_p"] / phasors["x_c"], phasors["x_l1"] / phasors["x_c"]
        out = {"x_p": x_p, "x_l1": x_l1, "structural": phasors["x_l1"] / phasors["x_p"],
               "open_loop": x_p / (1.0 - x_p)}  # Eq. 29-32
        if "u_before" in phasors:
            out["open_loop_direct"] = -phasors["u_before"] / phasors["u_after"]
    return out


@dataclass
class SweepResult:
    """Complex responses per channel over the instances (omega_rad_s and amplitude_deg of each: the grid
    once per curve), their linear twins and run statistics."""

    context: SweepContext
    omega_rad_s: np.ndarray  # rad/s, per instance
    responses: dict  # channel -> complex ndarray
    linearized: dict  # channel -> complex ndarray, the loop balanced at each instance's amplitude (linear.balance)
    valid: dict  # channel -> bool (open_loop needs pure error feedback)
    simulated_time_s: float  # sum over instances of their simulated time
    instance_steps: int  # physics steps the instances needed (each only its own duration)
    wall_time_s: float
    trace: SweepTrace | None = field(default=None)
    faults: tuple[tuple[str, Fault], ...] = ()  # (instance label, what went wrong)
    limits: tuple[dict, ...] = ()  # per instance: the limits reached while measured (window_limits)
    envelope: Envelope | None = None  # what the limits are
    small_signal: dict = field(default_factory=dict)  # channel -> complex ndarray, the loop linearized at rest
    amplitude_deg: np.ndarray | None = None  # per instance, the command amplitude (deg)
    balance: tuple[Balance, ...] = ()  # per instance, the command-driven balance behind `linearized`

    @property
    def ok(self) -> np.ndarray:
        """Frequencies whose instances ran without a fatal fault (their phasors are finite)."""
        return np.all([np.isfinite(r) for r in self.responses.values()], axis=0)


def injection_amplitude(arm_m: float, amplitude_rad, current_per_metre: float):
    """The injection twin's current amplitude (A): what a rod error R sin(theta_a) would ask for."""
    return arm_m * np.sin(amplitude_rad) * current_per_metre


def small_signal(ctx: SweepContext, names=CHANNELS) -> dict:
    """The channels of the sampled loop linearized at rest over the instances (inside the e_n band,
    gates open, no friction, the valve at null: amplitude -> 0)."""
    lin = linear_channels(ctx.plant, ctx.setup.preset, ctx.setup.current_per_metre, ctx.control_period,
                          ctx.frequencies, inner_band=True, delay=ctx.setup.config.control_delay)
    curves = ctx.amplitudes_deg.shape[0]
    return {k: np.tile(lin[k], curves) for k in names}


def linearized(ctx: SweepContext, names=CHANNELS) -> dict:
    """The channels of the loop balanced at each instance's amplitude (see `balanced`)."""
    return {k: v for k, v in balanced(ctx)[0].items() if k in names}


def balanced(ctx: SweepContext) -> tuple[dict, tuple[Balance, ...]]:
    """The channels of the loop balanced at each instance's amplitude (linear.balance.QuasiLinearLoop):
    x_p, x_l1, structural and open_loop under its command sine; open_loop_direct under the injection
    twin's current sine when the twin runs (else at the command's balance).  Returns the channels and
    the command-driven balances, per instance."""
    arm, amp_rad = ctx.setup.plant.arm, np.radians(ctx.instance_amplitude_deg)
    command = np.array([gimbal_sine_fundamental(a, arm) for a in amp_rad])
    injection = injection_amplitude(arm, amp_rad, ctx.setup.current_per_metre) if ctx.direct else None
    out, driven, _ = ctx.loop.channels(ctx.instance_omega, command, injection)
    return out, driven


def run_sweep(ctx: SweepContext, progress: Callable[[float], None] | None = None,
              trace_omega: float | None = None) -> SweepResult:
    """Run the stepped-sine sweep of a resolved job: simulated channels plus their linearized twins.

    trace_omega (rad/s, one of the sweep's frequencies) keeps that instance's whole time history as
    result.trace."""
    t0 = time.perf_counter()
    if trace_omega is not None and not np.isclose(ctx.frequencies, trace_omega, rtol=1e-9, atol=0.0).any():
        raise InputError(f"traced frequency: expected one of the sweep's frequencies "
                         f"({', '.join(f'{w:g}' for w in ctx.frequencies)} rad/s), got {trace_omega!r}")
    freqs = ctx.instance_omega
    durations = np.array([ctx.duration(w) for w in freqs])
    copies = 2 if ctx.direct else 1
    total, done = float(np.sum(durations)) * copies, 0.0
    phasors, steps, trace, faults, limits = {}, 0, None, [], [None] * len(freqs)
    for idx in plan_batches(durations):
        tick = None if progress is None else _Progress(progress, done, total, np.tile(durations[idx], copies),
                                                       ctx.control_period)
        batch = run_batch(ctx, idx, trace_omega, tick)
        for k, v in batch.phasors.items():
            phasors.setdefault(k, np.zeros(len(freqs), complex))[idx] = v
        steps += batch.instance_steps
        trace = batch.trace or trace
        faults += batch.faults
        for j, lim in zip(batch.indices, batch.limits):
            limits[int(j)] = lim
        done += float(np.sum(durations[idx])) * copies
        if progress is not None:
            progress(min(done / total, 1.0))
    responses = channels(phasors)
    valid = {ch: True for ch in responses}
    valid["open_loop"] = ctx.setup.preset.is_pure_error_feedback
    twins, balance = balanced(ctx)
    twins = {k: twins[k] for k in responses}
    return SweepResult(ctx, freqs, responses, twins, valid, total, steps, time.perf_counter() - t0, trace,
                       tuple(faults), tuple(limits), envelope_of(ctx.setup), small_signal(ctx, tuple(responses)),
                       ctx.instance_amplitude_deg.copy(), balance)


def default_trace_omega(ctx: SweepContext) -> float:
    """The grid frequency nearest the first composite rod-loop resonance of the linearized plant (rad/s):
    the instance a recording shows by default."""
    modes = plant_modes(ctx.plant).composite_poles
    target = modes[0].omega_rad_s if modes else float(np.median(ctx.frequencies))
    return float(ctx.frequencies[np.argmin(np.abs(np.log(ctx.frequencies / target)))])
