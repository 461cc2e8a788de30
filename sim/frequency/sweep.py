"""Stepped-sine sweeps of the co-simulation, the way a test engineer measures on the rig.

Each frequency is one engine instance (and, for the loop gain, a current-injection twin); all of them
run as one batch (timedomain.batch.run_instances): on the compiled engine in lanes of replicated
models with slot reuse, spread over the workers; on the numpy loop side by side in batches of similar
length.  Either way each instance runs exactly its own settling and measuring time, and its result
does not depend on which others share its batch.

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
`sweep_instances` -> run_instances -> `phasors` of each instance -> `channels` (the responses) ->
`linearized`, `small_signal` (the twins).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.errors import InputError, wrap_parameter_errors
from engine_gimbal.sim.executor import Executor
from engine_gimbal.sim.frequency.tables import AmplitudeSchedule
from engine_gimbal.sim.linear.balance import Balance, QuasiLinearLoop, gimbal_sine_fundamental, injection_amplitude
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.linear.loop import closed_loop_poles, linear_channels
from engine_gimbal.sim.linear.statespace import StateSpace, plant_modes
from engine_gimbal.sim.plant.setup import Setup, load_setup
from engine_gimbal.sim.sizing.budget import Capability, demand_of
from engine_gimbal.sim.timedomain.batch import DEFAULT_ENGINE, Instance, InstanceRun, instance_of, run_instances
from engine_gimbal.sim.timedomain.cosim import Fault, TimeSeries, step_times
from engine_gimbal.sim.timedomain.measures import Envelope, envelope_of, limit_times, sine_fit
from engine_gimbal.sim.timedomain.sources import current_sine, gimbal_sine, validate_frequencies

FIT_EDGE_S = 1e-9  # a sample at t is in the fit window [settle, settle + measure) if t >= settle - edge, t < end - edge

DEFAULT_FREQUENCIES = (2.0, 4.0, 6.28, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0,
                       110.0, 120.0, 130.0, 140.0, 150.0, 160.0)  # rad/s
DENSE_FREQUENCIES = tuple(float(w) for w in range(40, 251))  # rad/s, 1 rad/s steps for resonance work
CHANNELS = ("x_p", "x_l1", "structural", "open_loop", "open_loop_direct")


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

    def cycles(self, omega: float) -> int:
        """Control cycles the instance at omega runs: every sample of its fit window (t < settle + measure -
        FIT_EDGE_S), so its result never depends on which instances share its batch."""
        end = self.duration(omega) - FIT_EDGE_S
        h = self.control_period
        n = max(int(math.ceil(end / h)), 1)
        while n > 1 and step_times(n - 1, 1, h)[0] >= end:
            n -= 1
        while step_times(n, 1, h)[0] < end:
            n += 1
        return n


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


@dataclass
class SweepTrace:
    """The time history of one command-driven instance of a sweep: signals of shape (n, 1) and qpos in
    the single-engine model's joint order (for a 3-D view); fitted over [settle_s, settle_s + measure_s)."""

    omega_rad_s: float
    series: TimeSeries
    settle_s: float
    measure_s: float


def sweep_instances(ctx: SweepContext, trace_omega: float | None = None) -> list[Instance]:
    """The sweep's instances: the command-driven one of each (frequency, amplitude) in the order of
    ctx.instance_omega, then, if ctx.direct, each one's current-injection twin (command off, a current sine
    at the plant input whose size is what such a command's error would ask for).  The first at trace_omega
    keeps its joint state."""
    setup, arm = ctx.setup, ctx.setup.plant.arm
    omegas, amps = ctx.instance_omega, np.radians(ctx.instance_amplitude_deg)
    hits = [] if trace_omega is None else np.flatnonzero(np.isclose(omegas, trace_omega, rtol=1e-9, atol=0.0))
    traced = int(hits[0]) if len(hits) else None
    out = [instance_of(setup, ctx.cycles(float(w)), command=gimbal_sine(w, a, arm), record_qpos=j == traced)
           for j, (w, a) in enumerate(zip(omegas, amps))]
    if ctx.direct:
        i_amp = injection_amplitude(arm, amps, setup.current_per_metre)
        out += [instance_of(setup, ctx.cycles(float(w)), injection=current_sine(w, i))
                for w, i in zip(omegas, i_amp)]
    return out


def fit_window(ctx: SweepContext, ts: TimeSeries, omega: float) -> np.ndarray:
    """The samples of an instance's fit window [settle, settle + measure) (boolean mask)."""
    settle, measure = ctx.window(omega)
    return (ts.time >= settle - FIT_EDGE_S) & (ts.time < settle + measure - FIT_EDGE_S)


def phasors(ctx: SweepContext, runs: list[InstanceRun]) -> dict:
    """Per command-driven instance (ctx.instance_omega) the fitted phasors: "x_c", "x_p", "x_l1" and
    "u_before", "u_after" (the controller's current and the coil demand of its injection twin); NaN where an
    instance failed."""
    n = len(ctx.instance_omega)
    names = ("x_c", "x_p", "x_l1") + (("u_before", "u_after") if ctx.direct else ())
    out = {k: np.zeros(n, complex) for k in names}
    for j, w in enumerate(ctx.instance_omega):
        ts = runs[j].series
        sel = fit_window(ctx, ts, float(w))
        for name in ("x_c", "x_p", "x_l1"):
            out[name][j] = sine_fit(ts.time[sel], ts[name][sel, 0], w)
        if ctx.direct:
            twin = runs[n + j].series
            sel = fit_window(ctx, twin, float(w))
            out["u_before"][j] = sine_fit(twin.time[sel], twin["current_controller"][sel, 0], w)
            out["u_after"][j] = sine_fit(twin.time[sel], twin["current_demand"][sel, 0], w)
    for k, run in enumerate(runs):
        if any(f.fatal for f in run.faults):  # the frequency's result is lost, whichever of its instances failed
            for v in out.values():
                v[k % n] = np.nan
    return out


def window_limits(ctx: SweepContext, series: list[TimeSeries], omega: float) -> dict:
    """Seconds at each limit (measures.limit_times) over the measuring window of the instance at omega,
    the largest over its instances' `series` (the command-driven one and its twin), with the window's
    length `measure_s`: what the fitted phasor was measured under."""
    _, measure = ctx.window(omega)
    env = envelope_of(ctx.setup)
    windows = [(ts, fit_window(ctx, ts, omega)) for ts in series]
    per = [limit_times({k: ts[k][sel, 0] for k in ("current", "spool", "x_p", "p_a", "p_b")}, env, ctx.control_period)
           for ts, sel in windows]
    out = {k: max(p[k] for p in per) for k in per[0]}
    out["max_abs_current_a"] = float(max(np.nanmax(np.abs(ts["current"][sel, 0]), initial=0.0) for ts, sel in windows))
    out["measure_s"] = float(measure)
    hyd = ctx.setup.hydraulics
    cap = Capability.of(hyd)
    demands = [demand_of(ts.time[sel], hyd.piston_area * (ts["p_a"][sel, 0] - ts["p_b"][sel, 0]),
                         ts["rod_velocity"][sel, 0], cap) for ts, sel in windows if np.isfinite(ts["p_a"][sel, 0]).all()]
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
    instance_steps: int  # physics steps the instances ran (each only its own cycles)
    wall_time_s: float
    trace: SweepTrace | None = field(default=None)
    faults: tuple[tuple[str, Fault], ...] = ()  # (instance label, what went wrong)
    limits: tuple[dict, ...] = ()  # per instance: the limits reached while measured (window_limits)
    envelope: Envelope | None = None  # what the limits are
    small_signal: dict = field(default_factory=dict)  # channel -> complex ndarray, the loop linearized at rest
    amplitude_deg: np.ndarray | None = None  # per instance, the command amplitude (deg)
    balance: tuple[Balance, ...] = ()  # per instance, the command-driven balance behind `linearized`
    engine: str = DEFAULT_ENGINE  # the co-simulation that ran it (timedomain.batch.ENGINES)

    @property
    def ok(self) -> np.ndarray:
        """Frequencies whose instances ran without a fatal fault (their phasors are finite)."""
        return np.all([np.isfinite(r) for r in self.responses.values()], axis=0)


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


def run_sweep(ctx: SweepContext, progress: Callable[[float], None] | None = None, trace_omega: float | None = None,
              engine: str = DEFAULT_ENGINE, executor: Executor | None = None, workers: int | None = None) -> SweepResult:
    """Run the stepped-sine sweep of a resolved job: simulated channels plus their linearized twins.

    trace_omega (rad/s, one of the sweep's frequencies) keeps that instance's whole time history as
    result.trace.  engine: "compiled" or "reference" (timedomain.batch); executor (or a local one with
    `workers`, default the machine's cores): where the instances run -- the results are the same."""
    t0 = time.perf_counter()
    if trace_omega is not None and not np.isclose(ctx.frequencies, trace_omega, rtol=1e-9, atol=0.0).any():
        raise InputError(f"traced frequency: expected one of the sweep's frequencies "
                         f"({', '.join(f'{w:g}' for w in ctx.frequencies)} rad/s), got {trace_omega!r}")
    freqs, amps = ctx.instance_omega, ctx.instance_amplitude_deg
    instances = sweep_instances(ctx, trace_omega)
    runs = run_instances(instances, ctx.control_period, engine, executor, progress, workers)
    if progress is not None:
        progress(1.0)
    n = len(freqs)
    found = phasors(ctx, runs)
    responses = channels(found)
    valid = {ch: True for ch in responses}
    valid["open_loop"] = ctx.setup.preset.is_pure_error_feedback
    trace = None
    for j, w in enumerate(freqs):
        if instances[j].record_qpos:
            settle, measure = ctx.window(float(w))
            trace = SweepTrace(float(w), runs[j].series, settle, measure)
    family = ctx.amplitudes_deg.shape[0] > 1
    faults = tuple((f"{freqs[k % n]:g} rad/s" + (f" at {amps[k % n]:g} deg" if family else "")
                    + (" (current injection)" if k >= n else ""), f)
                   for k, run in enumerate(runs) for f in run.faults)
    limits = tuple(window_limits(ctx, [runs[j].series] + ([runs[n + j].series] if ctx.direct else []), float(w))
                   for j, w in enumerate(freqs))
    substeps = round(ctx.control_period / ctx.setup.plant.model.opt.timestep)
    steps = int(sum(i.cycles for i in instances)) * substeps
    simulated = float(sum(ctx.duration(float(w)) for w in freqs)) * (2 if ctx.direct else 1)
    twins, balance = balanced(ctx)
    twins = {k: twins[k] for k in responses}
    return SweepResult(ctx, freqs, responses, twins, valid, simulated, steps, time.perf_counter() - t0, trace,
                       faults, limits, envelope_of(ctx.setup), small_signal(ctx, tuple(responses)), amps.copy(),
                       balance, engine)


def default_trace_omega(ctx: SweepContext) -> float:
    """The grid frequency nearest the first composite rod-loop resonance of the linearized plant (rad/s):
    the instance a recording shows by default."""
    modes = plant_modes(ctx.plant).composite_poles
    target = modes[0].omega_rad_s if modes else float(np.median(ctx.frequencies))
    return float(ctx.frequencies[np.argmin(np.abs(np.log(ctx.frequencies / target)))])
