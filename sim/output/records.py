"""Run records of finished runs: a sweep's or a scenario's result turned into a RunRecord."""

from __future__ import annotations

import numpy as np

from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.sweep import CHANNELS, SweepResult
from engine_gimbal.sim.output.run import (
    Failure,
    FileRef,
    Inputs,
    RunRecord,
    RunStatus,
    ScenarioInfo,
    SweepInfo,
    versions,
)
from engine_gimbal.sim.plant.setup import Setup
from engine_gimbal.sim.sizing.basis import basis_of
from engine_gimbal.sim.timedomain.measures import envelope_of
from engine_gimbal.sim.timedomain.scenarios import (
    END_STOP_SCENARIOS,
    SCENARIOS,
    SINE_SCENARIOS,
    ScenarioRun,
    command_clipped,
    limited_angle_deg,
    scenario_summary,
)


def inputs_of(setup: Setup, engine: str) -> Inputs:
    """The files and preset a run was made from, with the files' hashes, its resolved parameters and the
    co-simulation engine that ran it."""
    ps, cfg = setup.parameters, setup.config
    return Inputs(FileRef.of(setup.plant.source), FileRef.of(cfg.path), setup.preset.name, dict(ps.values), ps.sha256,
                  None if cfg.overlay is None else FileRef.of(cfg.overlay), ps.overridden(), ps.modified_model, engine)


def status_of(setup: Setup, faults=()) -> RunStatus:
    """A run's status: the parameter warnings (values set outside their plausible range), then each
    fault (instance label, cosim.Fault): fatal ones fail the run, the others are warnings."""
    warnings = list(setup.parameters.warnings)
    failures = []
    for label, f in faults:
        if f.fatal:
            failures.append(Failure(label, f.time_s, f.reason))
        else:
            warnings.append(f"{label} at {f.time_s:.4g} s: {f.reason}")
    return RunStatus(warnings, failures)


def sweep_rows(result: SweepResult) -> tuple[FrequencyResponse, ...]:
    """Every channel of a sweep, simulated and linearized, in the catalogue's channel order, at the
    frequencies that ran without a fatal fault (none at all if none did)."""
    ok = result.ok
    if not np.any(ok):
        return ()
    w = result.omega_rad_s[ok]
    rows = []
    for ch in CHANNELS:
        if ch in result.responses:
            rows.append(FrequencyResponse.from_complex(w, result.responses[ch][ok], ch, "simulated"))
            rows.append(FrequencyResponse.from_complex(w, result.linearized[ch][ok], ch, "linearized"))
    return tuple(rows)


def sweep_limits(result: SweepResult) -> tuple:
    """Per frequency: its omega and the limits reached while measured (frequency.sweep.window_limits);
    None for a frequency whose result was lost."""
    ok = result.ok
    return tuple({"omega_rad_s": float(w), **lim} if ok[k] and lim is not None else None
                 for k, (w, lim) in enumerate(zip(result.omega_rad_s, result.limits)))


def limit_warnings(info: SweepInfo) -> list[str]:
    """One warning per limit a sweep reached while measuring (the points are then not small-signal)."""
    out = []
    for key, what in LIMIT_WORDS.items():
        hit = [e for e in info.limits if e is not None and e[key] > 0.0]
        if hit:
            worst = max(e[key] / e["measure_s"] for e in hit)
            where = ", ".join(f"{e['omega_rad_s']:g}" for e in hit)
            out.append(f"{what} while measuring at {where} rad/s (up to {100 * worst:.0f} % of the window): those "
                       "points are not small-signal")
    return out


LIMIT_WORDS = {"valve_current_beyond_rated_s": "valve current beyond its rating",
               "spool_on_stop_s": "spool on its stops", "rod_on_end_stop_s": "rod on its end stop",
               "cavitation_floor_s": "a chamber at the cavitation floor"}


def sweep_record(result: SweepResult) -> RunRecord:
    ctx = result.context
    job = ctx.job
    info = SweepInfo(tuple(float(w) for w in ctx.frequencies), (float(job.amplitude_deg),), job.measure_periods,
                     job.settle_periods, ctx.settle_s, dict(result.valid), ctx.direct, ctx.direct_reason,
                     result.wall_time_s, result.simulated_time_s, result.instance_steps,
                     {} if result.envelope is None else result.envelope.as_dict(), sweep_limits(result))
    status = status_of(ctx.setup, result.faults)
    status.warnings.extend(limit_warnings(info))
    return RunRecord("sweep", inputs_of(ctx.setup, result.engine), status, sweep=info, versions=versions(),
                     sizing=basis_of(ctx.setup), responses=sweep_rows(result))


def scenario_record(setup: Setup, run: ScenarioRun) -> RunRecord:
    sc, ts = run.scenario, run.series
    env = envelope_of(setup)
    info = ScenarioInfo(sc.name, SCENARIOS[sc.name], sc.duration_s, sc.amplitude_deg,
                        sc.frequency_rad_s if sc.name in SINE_SCENARIOS else None, len(ts.time),
                        scenario_summary(ts, sc, env), env.as_dict())
    faults = tuple(("the scenario", f) for f in run.faults)
    status = status_of(setup, faults)
    if command_clipped(sc, env) and sc.name not in END_STOP_SCENARIOS:  # stroke-end clips on purpose
        status.warnings.append(
            f"the command limiter clipped the {sc.amplitude_deg:g} deg command to "
            f"{limited_angle_deg(sc.amplitude_deg, env):.3g} deg (command stroke limit {env.stroke_limit_m:g} m); "
            f"settling and overshoot are measured against what it let through")
    return RunRecord("scenario", inputs_of(setup, run.engine), status, scenario=info, versions=versions(),
                     sizing=basis_of(setup), series=ts)
