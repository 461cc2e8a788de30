"""Time-domain scenarios: a command and a supply-pressure history, run through the co-simulation.

Each scenario is a plain record (picklable) and the result is the recorded TimeSeries; the outputs
(CSV, plots, recording) only read it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine_gimbal.hydraulics import HydraulicParams
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.plant.setup import Setup
from engine_gimbal.sim.timedomain.batch import DEFAULT_ENGINE, instance_of, run_instances
from engine_gimbal.sim.timedomain.cosim import Fault, TimeSeries
from engine_gimbal.sim.timedomain.measures import (
    SETTLING_BAND,
    Envelope,
    limit_times,
    overshoot_pct,
    settling_time,
    tracking,
    whole_periods,
)
from engine_gimbal.sim.timedomain.sources import gimbal_sine, gimbal_step, validate_frequencies
from engine_gimbal.sim.timedomain.supply import ConstantSupply, startup_ramp, supply_loss

SCENARIOS = {
    "step": "a gimbal-angle step at t = 0 (default 1 deg)",
    "sine": "a gimbal-angle sine (default 0.5 deg at 10 rad/s)",
    "startup": "a step at t = 0 while the supply ramps from the reservoir pressure to nominal over 0.5 s (Eq. 23 gate)",
    "pressure-loss": "a sine while the supply drops to 40 % of nominal at mid-run (Eq. 23 gate)",
    "stroke-end": "a step beyond the 8 deg stroke (default 10 deg): the command limiter and the Eq. 24 gate",
}
MAX_DURATION_S = 600.0  # 6e5 samples of about 35 signals at 1 kHz: some 170 MB in memory; longer runs are refused
SINE_SCENARIOS = ("sine", "pressure-loss")  # the ones --frequency-rad-s applies to
END_STOP_SCENARIOS = ("stroke-end",)  # the ones that drive the rod onto its end stop on purpose
DEFAULT_AMPLITUDE_DEG = {"step": 1.0, "sine": 0.5, "startup": 1.0, "pressure-loss": 0.5, "stroke-end": 10.0}
DEFAULT_FREQUENCY_RAD_S = 10.0  # the sine scenarios'


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float
    amplitude_deg: float
    frequency_rad_s: float = DEFAULT_FREQUENCY_RAD_S

    def __post_init__(self):
        if self.name not in SCENARIOS:
            raise InputError(f"scenario: expected one of {', '.join(SCENARIOS)}, got {self.name!r}")
        if not 0 < self.duration_s <= MAX_DURATION_S:
            raise InputError(f"scenario duration: expected 0 < duration <= {MAX_DURATION_S:g} s, got {self.duration_s!r}")
        if not self.frequency_rad_s > 0:
            raise InputError(f"scenario frequency: expected > 0 rad/s, got {self.frequency_rad_s!r}")
        if not 0 < abs(self.amplitude_deg) < 90:
            raise InputError(f"scenario amplitude: expected 0 < |amplitude| < 90 deg, got {self.amplitude_deg!r}")


@dataclass
class ScenarioRun:
    """A scenario's result: the recorded TimeSeries of the one engine (signals of shape (n, 1), qpos
    if asked for)."""

    scenario: Scenario
    series: TimeSeries
    faults: tuple[Fault, ...] = ()  # what went wrong, if anything (cosim.Fault)
    engine: str = DEFAULT_ENGINE  # the co-simulation that ran it (timedomain.batch.ENGINES)


def supply_profile(sc: Scenario, hyd: HydraulicParams):
    """The scenario's supply history: a start-up ramp from the reservoir pressure over 0.5 s, a loss to
    40 % at mid-run, or constant at the nominal pressure."""
    nominal_pa = hyd.supply_pressure
    if sc.name == "startup":
        return startup_ramp(hyd.return_pressure, nominal_pa, 0.5)
    if sc.name == "pressure-loss":
        return supply_loss(nominal_pa, 0.5 * sc.duration_s, 0.4 * nominal_pa)
    return ConstantSupply(nominal_pa)


def check_scenario(sc: Scenario, control_period: float) -> None:
    """InputError unless the scenario fits the control cycle: at least one cycle long, a sine below Nyquist."""
    if sc.duration_s < control_period:
        raise InputError(f"scenario duration: expected at least one control cycle ({control_period} s), "
                         f"got {sc.duration_s!r}")
    if sc.name in SINE_SCENARIOS:
        validate_frequencies((sc.frequency_rad_s,), control_period)


def run_scenario(setup: Setup, sc: Scenario, record_qpos: bool = False, progress=None,
                 engine: str = DEFAULT_ENGINE) -> ScenarioRun:
    """Run one scenario on one engine of `setup` with `engine` ("compiled" or "reference",
    timedomain.batch); progress(fraction) is called now and then if given."""
    h = setup.config.simulation.control_period
    check_scenario(sc, h)
    theta, arm = np.radians(sc.amplitude_deg), setup.plant.arm
    sine = sc.name in SINE_SCENARIOS
    command = gimbal_sine(sc.frequency_rad_s, theta, arm, ramp=False) if sine else gimbal_step(theta, arm)
    inst = instance_of(setup, int(round(sc.duration_s / h)), command=command, supply=supply_profile(sc, setup.hydraulics),
                       end_stop_expected=sc.name in END_STOP_SCENARIOS, record_qpos=record_qpos)
    run = run_instances([inst], h, engine, progress=progress, workers=1)[0]
    if progress is not None:
        progress(1.0)
    return ScenarioRun(sc, run.series, run.faults, engine)


STEP_SCENARIOS = ("step", "startup", "stroke-end")  # a step command: settling and overshoot are measured


def scenario_summary(ts, sc: Scenario, env: Envelope | None = None) -> dict:
    """Headline figures of one scenario run (SI, the angles also in deg): what a reviewer checks first.
    With the run's Envelope also: the time at each limit (measures.LIMIT_KEYS), the command asked and
    let through, steps measured on the nozzle (X_L1 against R times the commanded angle) as well as on
    the rod, and a sine's tracking.  Measured over the samples before a fatal fault, if the run had one
    (later samples are NaN)."""
    keep = np.isfinite(ts["x_p"][:, 0])
    if not keep.any():
        return {}
    t, x_c, x_p = ts.time[keep], ts["x_c"][keep, 0], ts["x_p"][keep, 0]
    angle = ts["gimbal_angle"][keep, 0]
    p_load = ts["p_a"][keep, 0] - ts["p_b"][keep, 0]
    out = {}
    if sc.name not in SINE_SCENARIOS:  # a sine's last sample is just somewhere on it
        out["final_gimbal_angle_deg"] = float(np.degrees(angle[-1]))
    out.update({
        "peak_gimbal_angle_deg": float(np.degrees(angle[np.argmax(np.abs(angle))])),
        "max_abs_rod_error_m": float(np.max(np.abs(x_c - x_p))),
        "max_abs_load_pressure_pa": float(np.max(np.abs(p_load))),
        "max_abs_current_a": float(np.max(np.abs(ts["current"][keep, 0]))),
        "max_abs_rod_velocity_m_s": float(np.max(np.abs(ts["rod_velocity"][keep, 0]))),
        "min_supply_pressure_pa": float(np.min(ts["p_supply"][keep, 0])),
    })
    if sc.name in STEP_SCENARIOS:
        target = x_c[-1]  # what the limiter let through: the rod is asked for no more
        out["rod_settling_time_2pct_s"] = settling_time(t, x_p, target, SETTLING_BAND * abs(target))
        out["rod_overshoot_pct"] = overshoot_pct(x_p, target)
    if env is not None:
        out.update(_envelope_figures(ts, keep, sc, env))
    gate = ts["control/gate_supply"][keep, 0]
    if np.all(np.isfinite(gate)):
        out["supply_gate_closed_s"] = float(np.sum(gate == 0) * (t[1] - t[0] if len(t) > 1 else 0.0))
    return out


def _envelope_figures(ts, keep: np.ndarray, sc: Scenario, env: Envelope) -> dict:
    """The summary figures that need the Envelope (see scenario_summary)."""
    t, x_c = ts.time[keep], ts["x_c"][keep, 0]
    h = float(t[1] - t[0]) if len(t) > 1 else 0.0
    out = limit_times({k: ts[k][keep, 0] for k in ("current", "spool", "x_p", "p_a", "p_b")}, env, h)
    out["commanded_angle_deg"] = float(sc.amplitude_deg)
    out["limited_angle_deg"] = limited_angle_deg(sc.amplitude_deg, env)
    if sc.name in STEP_SCENARIOS:
        x_l1 = ts["x_l1"][keep, 0]
        target = env.arm_m * np.arcsin(np.clip(x_c[-1] / env.arm_m, -1.0, 1.0))  # R times the commanded angle
        out["nozzle_settling_time_2pct_s"] = settling_time(t, x_l1, target, SETTLING_BAND * abs(target))
        out["nozzle_overshoot_pct"] = overshoot_pct(x_l1, target)
    if sc.name in SINE_SCENARIOS:
        out.update(sine_tracking(t, x_c, ts["x_p"][keep, 0], ts["x_l1"][keep, 0], sc))
    return out


def limited_angle_deg(angle_deg: float, env: Envelope) -> float:
    """The largest gimbal angle (deg) of a command of `angle_deg` that the command limiter lets through:
    the angle itself, or the one whose R sin reaches the limiter's stroke."""
    ceiling = float(np.degrees(np.arcsin(min(env.stroke_limit_m / env.arm_m, 1.0))))
    return float(np.copysign(min(abs(angle_deg), ceiling), angle_deg))


def command_clipped(sc: Scenario, env: Envelope) -> bool:
    """Whether the limiter clips the scenario's command (more than 1e-9 relative)."""
    return abs(limited_angle_deg(sc.amplitude_deg, env)) < abs(sc.amplitude_deg) * (1 - 1e-9)


def sine_tracking(t, x_c, x_p, x_l1, sc: Scenario) -> dict:
    """A sine scenario's tracking: X_L1/X_c and X_p/X_c gain (dB) and phase (deg) at its frequency,
    fitted over the whole periods of the second half of the run (the settled part; for pressure-loss,
    the part at the lowered supply), with that window's start and end (s); None where not one whole
    period fits."""
    window = whole_periods(t, sc.frequency_rad_s, 0.5 * sc.duration_s)
    out = dict.fromkeys(("x_l1_tracking_gain_db", "x_l1_tracking_phase_deg", "x_p_tracking_gain_db",
                         "x_p_tracking_phase_deg", "tracking_window_start_s", "tracking_window_end_s"))
    if not window.any():
        return out
    tw = t[window]
    for name, y in (("x_l1", x_l1), ("x_p", x_p)):
        out[f"{name}_tracking_gain_db"], out[f"{name}_tracking_phase_deg"] = tracking(
            tw, x_c[window], y[window], sc.frequency_rad_s)
    out["tracking_window_start_s"] = float(tw[0])
    out["tracking_window_end_s"] = float(tw[-1] + (t[1] - t[0]))
    return out
