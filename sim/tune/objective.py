"""What a tuning run maximizes: the specification's scalar margin of a candidate controller, subject to
minimum stability margins and a stable sampled loop, on the nominal plant or over plant samples.

Per plant (the nominal, or each sample of a tolerance file: its values above the run's), with the
candidate's preset:

* the amplitude-aware loop (linear.balance): the plant's linearization balanced through the describing
  functions at the command amplitude on the run's grid, the loop gain under the injection twin's
  current where a sweep would measure it -- the `linearized` twin of the sweep the specification is
  checked on.  Each specification's envelope is checked on its channel there (frequency.spec, the
  check `gimbal check` makes of a sweep) and its own [margins] on that loop gain;
* the small-signal loop (inside the e_n band, exact at any frequency): the required minimum margins;
* the sampled loop's poles at both gains of the band (linear.stability): strictly inside |z| = 1.

The minimum margins (defaults 6 dB, 40 deg, a delay margin of one control period) apply to both loops,
each specification's [margins] to the amplitude-aware one.  A candidate that meets them all is feasible
and its objective is the smallest specification score (frequency.spec: min margin / tolerance; > 0
passes); an infeasible one scores -PENALTY minus its normalized violations, so it ranks below every
feasible candidate and closer to feasibility ranks higher (Deb's rule as one number).  Over plant
samples the objective is the worst case, or a lower quantile of the per-plant objectives.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from engine_gimbal.control import build_controller, select_preset
from engine_gimbal.sim.config import Setting, load_config
from engine_gimbal.sim.errors import InputError, wrap_parameter_errors
from engine_gimbal.sim.executor import Progress
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.spec import Specification, check_margins, check_response
from engine_gimbal.sim.linear.balance import QuasiLinearLoop, gimbal_sine_fundamental, injection_amplitude
from engine_gimbal.sim.linear.linearize import LinearPlant, linear_plant
from engine_gimbal.sim.linear.loop import SampledPlant, linear_channels
from engine_gimbal.sim.linear.loopgain import LoopResponse
from engine_gimbal.sim.linear.margins import margins
from engine_gimbal.sim.linear.stability import STABLE_RADIUS, sampled_loop_stability
from engine_gimbal.sim.plant.setup import Setup, load_setup
from engine_gimbal.sim.tune.space import Space

PENALTY = 100.0  # an infeasible candidate's objective is below -PENALTY (scores of sane designs are > -10)
LOOP_POINTS = 600  # the small-signal loop gain tabulated on this many log-spaced frequencies, crossings exact
LOWEST_RAD_S = 0.1


@dataclass(frozen=True)
class Requirements:
    """The minimum stability margins every candidate must keep (dB, deg, s; None delay: one control period)."""

    gain_margin_db: float = 6.0
    phase_margin_deg: float = 40.0
    delay_margin_s: float | None = None

    def delay_for(self, h: float) -> float:
        return h if self.delay_margin_s is None else self.delay_margin_s


@dataclass(frozen=True)
class Problem:
    """Everything an evaluation needs (picklable): the start run (model, configuration, preset, --set
    values), the space, the specifications, the grid (rad/s) and command amplitude (deg), the
    requirements, the plant samples (settings above the run's; the nominal alone by default) and how
    they are aggregated (quantile None: the worst case)."""

    model: str | None
    config: str | None
    preset: str
    sets: tuple[Setting, ...]
    space: Space
    specs: tuple[Specification, ...]
    frequencies_rad_s: tuple[float, ...]
    amplitude_deg: float
    requirements: Requirements = Requirements()
    samples: tuple[tuple[Setting, ...], ...] = ((),)
    quantile: float | None = None


@dataclass(frozen=True)
class PlantFigures:
    """One plant's figures under a candidate: each specification's score and pass (envelope and its
    margins), the amplitude-aware and small-signal margins, the sampled loop's pole radius, the
    objective and the normalized violation (0: feasible)."""

    scores: tuple[float, ...]
    passed: tuple[bool, ...]
    amplitude_margins: dict  # gain_margin_db, phase_margin_deg, delay_margin_s, modulus_margin, disk_alpha
    small_signal_margins: dict
    pole_radius: float
    violation: float
    objective: float


@dataclass(frozen=True)
class Assessment:
    """A candidate's result: its objective (aggregated), whether every plant is feasible, and per plant."""

    objective: float
    feasible: bool
    plants: tuple[PlantFigures, ...]
    error: str | None = None


_PLANTS: dict = {}  # (model, config, preset, sets) -> (Setup, LinearPlant), per process


def plant_of(problem: Problem, sample: tuple[Setting, ...]) -> tuple[Setup, LinearPlant]:
    """The sample's setup and linearization (computed once per process)."""
    key = (problem.model, problem.config, problem.preset, problem.sets + sample)
    if key not in _PLANTS:
        setup = load_setup(problem.model, problem.config, problem.preset, problem.sets + sample)
        _PLANTS[key] = (setup, linear_plant(setup.plant, setup.hydraulics))
    return _PLANTS[key]


def candidate_preset(problem: Problem, sets: tuple[Setting, ...]):
    """The candidate's validated preset: the run's configuration with the candidate's values above it."""
    config = load_config(problem.config, problem.sets + tuple(sets))
    with wrap_parameter_errors("candidate"):
        return select_preset(config.control, problem.preset)


def _shortfall(value, minimum: float, unreadable_passes: bool = False) -> float:
    """How far a figure falls short of its minimum, relative to it (0 when it holds)."""
    if value is None:
        return 0.0 if unreadable_passes else 1.0
    return max(0.0, (minimum - value) / max(abs(minimum), 1e-12))


def _required(figures: dict, req: Requirements, h: float) -> float:
    return (_shortfall(figures["gain_margin_db"], req.gain_margin_db, unreadable_passes=True)
            + _shortfall(figures["phase_margin_deg"], req.phase_margin_deg)
            + _shortfall(figures["delay_margin_s"], req.delay_for(h)))


def small_signal_loop(setup: Setup, plant: LinearPlant) -> LoopResponse:
    """The exact small-signal loop gain of the setup's preset (inside the e_n band), as `gimbal margins`."""
    ss = plant.small_signal
    h, delay = setup.config.simulation.control_period, setup.config.control_delay
    sampled = SampledPlant.of(ss.a, ss.b[:, 0], h, delay)
    controller = build_controller(setup.preset, n_instances=1, dt=h)
    modal = sampled.modal(ss.c, ss.d[:, 0])
    plant_at = (lambda w: dict(zip(ss.output_names, modal(w)))) if modal is not None else None

    def gain(w):
        return linear_channels(ss, setup.preset, setup.current_per_metre, h, np.asarray(w, float), inner_band=True,
                               delay=delay, sampled=sampled, controller=controller, plant_at=plant_at)["open_loop_direct"]

    w = np.geomspace(LOWEST_RAD_S, 0.999 * np.pi / h, LOOP_POINTS)
    return LoopResponse.single(w, gain(w), "small-signal", evaluate=gain)


def balanced_channels(setup: Setup, plant: LinearPlant, grid: np.ndarray, amplitude_deg: float) -> dict:
    """The sweep's channels on the grid from the amplitude-aware loop (robust.evaluate's balanced route)."""
    loop = QuasiLinearLoop(setup, plant)
    amp, arm = math.radians(amplitude_deg), setup.plant.arm
    injection = None if setup.preset.is_pure_error_feedback else injection_amplitude(arm, amp, setup.current_per_metre)
    chans, _, _ = loop.channels(grid, gimbal_sine_fundamental(amp, arm), injection)
    return chans


def assess_plant(problem: Problem, setup: Setup, plant: LinearPlant) -> PlantFigures:
    """One plant's figures under the setup's (candidate) preset; see the module docstring."""
    h, delay = setup.config.simulation.control_period, setup.config.control_delay
    req = problem.requirements
    stability = sampled_loop_stability(plant.small_signal, setup.preset, setup.current_per_metre, h, delay)
    violation = 0.0 if stability.stable else 1.0 + (stability.radius - STABLE_RADIUS) / 1e-3
    small = margins(small_signal_loop(setup, plant)).loops[0].figures()
    grid = np.asarray(problem.frequencies_rad_s, float)
    chans = balanced_channels(setup, plant, grid, problem.amplitude_deg)
    loop = margins(LoopResponse.single(grid, chans["open_loop_direct"], "balanced")).loops[0].figures()
    violation += _required(small, req, h) + _required(loop, req, h)
    scores, passed = [], []
    for spec in problem.specs:
        check = check_response(spec, FrequencyResponse.from_complex(grid, chans[spec.channel], spec.channel,
                                                                    "linearized"))
        found = check_margins(spec, loop)
        violation += sum(_shortfall(m.value, m.minimum, unreadable_passes=m.name == "gain_margin_db") for m in found)
        check = dataclasses.replace(check, margins=found)
        scores.append(float(check.score))
        passed.append(bool(check.passed))
    objective = min(scores) if violation == 0.0 else -PENALTY - violation
    return PlantFigures(tuple(scores), tuple(passed), loop, small, stability.radius, float(violation), float(objective))


def aggregate(values, quantile: float | None) -> float:
    """The worst case (quantile None) or the lower `quantile` of per-plant objectives."""
    v = np.asarray(values, float)
    return float(v.min() if quantile is None else np.quantile(v, quantile, method="inverted_cdf"))


def assess(problem: Problem, u) -> Assessment:
    """The candidate at u (the space's unit cube) on every plant of the problem."""
    try:
        preset = candidate_preset(problem, problem.space.settings(u))
    except InputError as exc:  # a combination the preset's validation refuses (such as a notch's ordering)
        return Assessment(-2 * PENALTY, False, (), " ".join(str(exc).split()))
    plants = []
    for sample in problem.samples:
        setup, plant = plant_of(problem, sample)
        candidate = dataclasses.replace(setup, preset=preset)
        try:
            plants.append(assess_plant(problem, candidate, plant))
        except (ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:  # a loop too unstable to balance, a
            # filter the controller's own checks refuse (control's errors are ValueErrors, as InputError is)
            return Assessment(-2 * PENALTY, False, tuple(plants), f"{type(exc).__name__}: {exc}")
    objective = aggregate([p.objective for p in plants], problem.quantile)
    return Assessment(objective, all(p.violation == 0.0 for p in plants), tuple(plants))


@dataclass(frozen=True)
class AssessJob:
    """Executor job: some candidates (rows of the unit cube) assessed in turn; returns their Assessments."""

    problem: Problem
    candidates: tuple[tuple[float, ...], ...]

    @property
    def cost(self) -> float:
        return float(len(self.candidates))

    def __call__(self, report: Progress) -> list[Assessment]:
        out = []
        for k, u in enumerate(self.candidates):
            report(k / len(self.candidates))
            out.append(assess(self.problem, np.asarray(u, float)))
        return out
