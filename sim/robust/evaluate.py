"""One sample's plant, evaluated: margins, the specification margin, the composite and structural modes,
the peak level and the response on the study's grid, by one of three routes.

* `linear`: the sample linearized at rest (linear.linearize, MuJoCo and the hydraulic ODE with the
  sample's values), the sampled loop closed by the controller's small-signal response (inside the e_n
  band, gates open: `gimbal margins`' default loop).  Margins on the exact loop gain.
* `balanced`: the same linearization balanced at the study's command amplitude through the describing
  functions (linear.balance: gain band, taper, current limit, orifice law, friction, rate limit) at every
  grid frequency: the sweep's `linearized` twin.  Margins read off the grid as `gimbal check` reads them
  off a sweep (the loop under the injection twin's current where the sweep would run it).
* `simulate`: a stepped-sine sweep of the co-simulation per sample (frequency.sweep), the samples of a
  job side by side in one batch of the compiled kernel, each instance with its own plant (per-copy model
  values), hydraulics and controller.  Margins off the measured loop gain, as `gimbal check` does.

The modes always come from the sample's own linearization.  `composite_1_fit_rad_s` is the first
composite resonance read off the route's own X_L1 per current demand on the grid (a local rational fit,
`local_resonance`, after the known integrator, valve lag and sampling delay are divided out; X_L1 rather
than X_p because X_p per current has a zero 2.5 % above that pole, the blocked-rod mode, which nearly
cancels it): for the simulated route the check that the sample's values reached the simulated plant.  A sample that raises is returned with its error (one line) and no figures.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from engine_gimbal.control import build_controller
from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.executor import Inline, Progress
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.spec import SpecCheck, Specification, check_margins, check_response
from engine_gimbal.sim.frequency.sweep import SweepJob, channels, fit_window, phasors, resolve, sweep_instances
from engine_gimbal.sim.linear.balance import QuasiLinearLoop, gimbal_sine_fundamental, injection_amplitude
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.linear.loop import SampledPlant, linear_channels
from engine_gimbal.sim.linear.loopgain import LoopResponse
from engine_gimbal.sim.linear.margins import margins
from engine_gimbal.sim.linear.statespace import StateSpace, plant_modes
from engine_gimbal.sim.plant.setup import Setup, load_setup
from engine_gimbal.sim.timedomain.batch import run_instances
from engine_gimbal.sim.timedomain.measures import sine_fit

METHODS = ("linear", "balanced", "simulate")
LOOP_POINTS = 600  # the linear route's loop gain tabulated on this many log-spaced frequencies, crossings solved exactly
LOWEST_RAD_S = 0.1  # its lowest frequency
FIT_SPAN = 1.1  # local_resonance fits the grid points within guess / 1.1 .. guess * 1.1 (twice: the second window
# centred on the first estimate)
FIT_MIN_POINTS = 6
FIGURES = ("gain_margin_db", "gain_margin_omega_rad_s", "phase_margin_deg", "phase_margin_omega_rad_s",
           "delay_margin_s", "modulus_margin", "disk_alpha", "mode_margin_db",
           "spec_score", "spec_amplitude_margin_db", "spec_phase_margin_deg", "spec_passed",
           "peak_db", "peak_omega_rad_s", "composite_1_fit_rad_s")


@dataclass(frozen=True)
class StudyBase:
    """What every sample shares (picklable): the run's model, configuration, preset and --set values,
    the grid (rad/s) and command amplitude (deg, balanced and simulated routes), the specification
    (None: none) and the response the study follows (the specification's channel, else x_l1)."""

    model: str | None
    config: str | None
    preset: str | None
    sets: tuple[Setting, ...]
    frequencies_rad_s: tuple[float, ...]
    amplitude_deg: float
    spec: Specification | None = None

    @property
    def channel(self) -> str:
        return "x_l1" if self.spec is None else self.spec.channel

    def setup(self, sets: tuple[Setting, ...] = ()) -> Setup:
        return load_setup(self.model, self.config, self.preset, self.sets + tuple(sets))

    def sweep_job(self, sets: tuple[Setting, ...] = ()) -> SweepJob:
        return SweepJob(self.model, self.config, self.preset, self.frequencies_rad_s, self.amplitude_deg,
                        sets=self.sets + tuple(sets))


@dataclass(frozen=True)
class Modes:
    """The sample's linearized modes (rad/s, zeta): composite rod-loop poles, structural poles, zeros."""

    composite: tuple[tuple[float, float], ...]
    structural_poles: tuple[tuple[float, float], ...]
    structural_zeros: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Evaluation:
    """One sample's result: its figures (FIGURES, SI and the named edge units; NaN where there is none),
    modes, the followed response on the grid (complex) and its error (None: it ran)."""

    figures: dict
    modes: Modes | None
    response: np.ndarray | None
    error: str | None = None

    @classmethod
    def failed(cls, error: BaseException | str) -> Evaluation:
        text = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
        return cls({k: math.nan for k in FIGURES}, None, None, " ".join(str(text).split()))


def modes_of(ss: StateSpace) -> Modes:
    """The modes of a small-signal plant (linear.statespace.plant_modes)."""
    m = plant_modes(ss)

    def pairs(ms):
        return tuple((float(x.omega_rad_s), float(x.zeta)) for x in ms)

    return Modes(pairs(m.composite_poles), pairs(m.structural_poles), pairs(m.structural_zeros))


def local_resonance(omega: np.ndarray, response: np.ndarray, guess_rad_s: float) -> float:
    """The natural frequency (rad/s) of the lightly damped pole pair near `guess_rad_s` of a response
    sampled on `omega`: a (2, 2) rational fit, H = (b0 + b1 s + b2 s^2) / (a0 + a1 s + s^2) in s / guess,
    over the points within guess / FIT_SPAN .. guess * FIT_SPAN (Levy's linear least squares, then
    Sanathanan-Koerner reweighting), the modulus of its complex pole.  NaN with fewer than FIT_MIN_POINTS
    points there or no complex pole pair."""
    first = _fit_pole(omega, response, guess_rad_s)
    return _fit_pole(omega, response, first) if math.isfinite(first) else first


def _fit_pole(omega, response, guess_rad_s: float) -> float:
    w = np.asarray(omega, float)
    sel = (w >= guess_rad_s / FIT_SPAN) & (w <= guess_rad_s * FIT_SPAN) & np.isfinite(response)
    if np.count_nonzero(sel) < FIT_MIN_POINTS:
        return math.nan
    s, h = 1j * w[sel] / guess_rad_s, np.asarray(response)[sel]
    weight = np.ones(len(s))
    a = np.array([1.0, 0.1])
    for _ in range(8):
        cols = np.column_stack([h, h * s, -np.ones_like(s), -s, -s * s]) * weight[:, None]
        rhs = -h * s * s * weight
        x, *_ = np.linalg.lstsq(np.vstack([cols.real, cols.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)
        a = x[:2]
        weight = 1.0 / np.abs(a[0] + a[1] * s + s * s)
    roots = np.roots([1.0, a[1], a[0]])
    roots = roots[np.abs(roots.imag) > 1e-9]
    return float(np.abs(roots[0]) * guess_rad_s) if len(roots) else math.nan


def _loop_figures(loop: LoopResponse, modes: Modes) -> dict:
    lm = margins(loop, modes.composite).loops[0]
    gm, pm = lm.gain_margin, lm.phase_margin
    return {"gain_margin_db": math.nan if gm is None else gm.margin,
            "gain_margin_omega_rad_s": math.nan if gm is None else gm.omega_rad_s,
            "phase_margin_deg": math.nan if pm is None else pm.margin,
            "phase_margin_omega_rad_s": math.nan if pm is None else pm.omega_rad_s,
            "delay_margin_s": math.nan if lm.delay_margin_s is None else lm.delay_margin_s,
            "modulus_margin": lm.modulus_margin, "disk_alpha": lm.disk_alpha,
            "mode_margin_db": min((g.margin_db for g in lm.mode_gains), default=math.nan)}


def _margin_figures(f: dict) -> dict:
    """The specification's margin names (frequency.spec.MARGIN_KEYS) -> value or None."""
    return {k: None if not math.isfinite(f[k]) else f[k]
            for k in ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "modulus_margin", "disk_alpha")}


def spec_check(spec: Specification, grid: np.ndarray, response: np.ndarray, figures: dict, source: str) -> SpecCheck:
    """A specification checked against a sample's response on the grid (complex, the spec's channel) and
    its margins against the sample's figures (FIGURES names, NaN where there is none)."""
    check = check_response(spec, FrequencyResponse.from_complex(grid, response, spec.channel, source))
    if spec.margins:
        check = dataclasses.replace(check, margins=check_margins(spec, _margin_figures(figures)))
    return check


def known_factors(setup: Setup, omega) -> np.ndarray:
    """What X_L1 per current demand has that is no structural mode: the valve's flow integrated into
    rod travel (1/s), the spool's first-order lag and the sampling delay (half a cycle of the hold plus
    the computation delay) -- its reciprocal, to multiply the response by before `local_resonance`."""
    w = np.asarray(omega, float)
    tau = 0.5 * setup.config.simulation.control_period + setup.config.control_delay
    return 1j * w * (1.0 + 1j * w / setup.hydraulics.spool_bandwidth) * np.exp(1j * w * tau)


def _figures(base: StudyBase, grid: np.ndarray, chans: dict, loop: LoopResponse, modes: Modes, source: str) -> dict:
    """Every figure of a sample from its channels on the grid (complex), its loop gain and its modes;
    chans["x_l1_per_current"] is X_L1 per current demand with the known factors divided out."""
    out = _loop_figures(loop, modes)
    r = chans[base.channel]
    amp = 20 * np.log10(np.abs(r))
    k = int(np.nanargmax(amp))
    out.update(peak_db=float(amp[k]), peak_omega_rad_s=float(grid[k]))
    out.update(spec_score=math.nan, spec_amplitude_margin_db=math.nan, spec_phase_margin_deg=math.nan,
               spec_passed=math.nan)
    if base.spec is not None:
        check = spec_check(base.spec, grid, r, out, source)
        am, pm = check.worst_amplitude_margin_db, check.worst_phase_margin_deg
        out.update(spec_score=float(check.score), spec_amplitude_margin_db=math.nan if am is None else am,
                   spec_phase_margin_deg=math.nan if pm is None else pm, spec_passed=1.0 if check.passed else 0.0)
    g = chans.get("x_l1_per_current")
    guess = modes.composite[0][0] if modes.composite else math.nan
    out["composite_1_fit_rad_s"] = (local_resonance(grid, g, guess) if g is not None and math.isfinite(guess)
                                    else math.nan)
    return out


def evaluate_linear(base: StudyBase, sets: tuple[Setting, ...]) -> Evaluation:
    """The linear route (see the module docstring)."""
    setup = base.setup(sets)
    plant = linear_plant(setup.plant, setup.hydraulics)
    ss, modes = plant.small_signal, modes_of(plant.small_signal)
    h, delay = setup.config.simulation.control_period, setup.config.control_delay
    sampled = SampledPlant.of(ss.a, ss.b[:, 0], h, delay)
    controller = build_controller(setup.preset, n_instances=1, dt=h)

    modal = sampled.modal(ss.c, ss.d[:, 0])  # the margins' root search evaluates the plant often
    plant_at = (lambda w: dict(zip(ss.output_names, modal(w)))) if modal is not None else None

    def chans(w):
        return linear_channels(ss, setup.preset, setup.current_per_metre, h, w, inner_band=True, delay=delay,
                               sampled=sampled, controller=controller, plant_at=plant_at)

    grid = np.asarray(base.frequencies_rad_s, float)
    on_grid = chans(grid)
    row = ss.output_row("x_l1")
    on_grid["x_l1_per_current"] = sampled.response(ss.c[[row]], ss.d[[row], 0], grid)[0] * known_factors(setup, grid)
    w = np.geomspace(LOWEST_RAD_S, 0.999 * np.pi / h, LOOP_POINTS)
    loop = LoopResponse.single(w, chans(w)["open_loop_direct"], "small-signal",
                               evaluate=lambda x: chans(np.asarray(x, float))["open_loop_direct"])
    return Evaluation(_figures(base, grid, on_grid, loop, modes, "small_signal"), modes, on_grid[base.channel])


def evaluate_balanced(base: StudyBase, sets: tuple[Setting, ...]) -> Evaluation:
    """The balanced route (see the module docstring)."""
    setup = base.setup(sets)
    plant = linear_plant(setup.plant, setup.hydraulics)
    modes = modes_of(plant.small_signal)
    loop = QuasiLinearLoop(setup, plant)
    grid = np.asarray(base.frequencies_rad_s, float)
    amp, arm = math.radians(base.amplitude_deg), setup.plant.arm
    injection = None if setup.preset.is_pure_error_feedback else injection_amplitude(arm, amp, setup.current_per_metre)
    chans, driven, _ = loop.channels(grid, gimbal_sine_fundamental(amp, arm), injection)
    chans["x_l1_per_current"] = (np.array([b.phasors["x_l1"] / b.phasors["current"] for b in driven])
                                 * known_factors(setup, grid))
    gain = LoopResponse.single(grid, chans["open_loop_direct"], "balanced")
    return Evaluation(_figures(base, grid, chans, gain, modes, "linearized"), modes, chans[base.channel])


@dataclass(frozen=True)
class SampleJob:
    """Executor job: some samples (index, their settings) evaluated by one route; returns
    [(index, Evaluation)] in the same order."""

    base: StudyBase
    method: str
    samples: tuple[tuple[int, tuple[Setting, ...]], ...]

    @property
    def cost(self) -> float:
        return float(len(self.samples))

    def __call__(self, report: Progress) -> list[tuple[int, Evaluation]]:
        if self.method == "simulate":
            return simulate_samples(self.base, self.samples, report)
        run = evaluate_linear if self.method == "linear" else evaluate_balanced
        out = []
        for k, (index, sets) in enumerate(self.samples):
            report(k / len(self.samples))
            try:
                out.append((index, run(self.base, sets)))
            except Exception as exc:  # noqa: BLE001  (the sample's error is its result; the study goes on)
                out.append((index, Evaluation.failed(exc)))
        return out


def simulate_samples(base: StudyBase, samples, report: Progress | None = None) -> list[tuple[int, Evaluation]]:
    """The simulated route for some samples: each sample's sweep instances, all in one batch of the
    compiled kernel (in this thread), then each sample's channels, loop gain and figures."""
    results: dict[int, Evaluation] = {}
    contexts, instances = [], []
    for index, sets in samples:
        try:
            ctx = resolve(base.sweep_job(sets))
            made = sweep_instances(ctx)
        except Exception as exc:  # noqa: BLE001
            results[index] = Evaluation.failed(exc)
            continue
        contexts.append((index, ctx, len(instances), len(made)))
        instances += made
    if instances:
        h = contexts[0][1].control_period
        try:
            runs = run_instances(instances, h, executor=Inline(), progress=report)
        except Exception as exc:  # noqa: BLE001  (the whole batch failed: each of its samples says why)
            runs = None
            for index, *_ in contexts:
                results[index] = Evaluation.failed(exc)
        for index, ctx, start, count in contexts if runs is not None else ():
            try:
                results[index] = _simulated(base, ctx, runs[start:start + count])
            except Exception as exc:  # noqa: BLE001
                results[index] = Evaluation.failed(exc)
    return [(index, results[index]) for index, _ in samples]


def _simulated(base: StudyBase, ctx, runs) -> Evaluation:
    fatal = [(k, f) for k, r in enumerate(runs) for f in r.faults if f.fatal]
    if fatal:
        k, f = fatal[0]
        n = len(ctx.instance_omega)
        return Evaluation.failed(f"simulation failed at {ctx.instance_omega[k % n]:g} rad/s"
                                 f"{' (current injection)' if k >= n else ''}, t = {f.time_s:.4g} s: {f.reason}")
    found = phasors(ctx, runs)
    chans = channels(found)
    demand = np.array([sine_fit(r.series.time[sel], r.series["current_demand"][sel, 0], w)
                       for r, w in zip(runs, ctx.instance_omega)
                       for sel in [fit_window(ctx, r.series, float(w))]])
    chans["x_l1_per_current"] = found["x_l1"] / demand * known_factors(ctx.setup, ctx.frequencies)
    gain = chans["open_loop_direct"] if ctx.direct else chans["open_loop"]
    loop = LoopResponse.single(ctx.frequencies, gain, "simulated")
    modes = modes_of(ctx.plant)
    return Evaluation(_figures(base, ctx.frequencies, chans, loop, modes, "simulated"), modes, chans[base.channel])


def evaluate(base: StudyBase, method: str, sets: tuple[Setting, ...]) -> Evaluation:
    """One sample by `method` in this thread (the jobs' own code path)."""
    return SampleJob(base, method, ((0, tuple(sets)),))(lambda fraction: None)[0][1]
