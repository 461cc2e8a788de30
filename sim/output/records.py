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
    """Every channel of a sweep, simulated, linearized (balanced at the amplitude) and small-signal, curve
    by curve (one per command amplitude, or the scheduled one) in the catalogue's channel order, at the
    frequencies that ran without a fatal fault (none at all if none did)."""
    ctx = result.context
    curves, n = ctx.amplitudes_deg.shape
    ok = result.ok
    if not np.any(ok):
        return ()
    rows = []
    for c in range(curves):
        part = slice(c * n, (c + 1) * n)
        keep = ok[part]
        if not np.any(keep):
            continue
        w, amp = result.omega_rad_s[part][keep], ctx.amplitudes_deg[c][keep]
        for ch in CHANNELS:
            if ch in result.responses:
                for source, values in (("simulated", result.responses), ("linearized", result.linearized),
                                       ("small_signal", result.small_signal)):
                    rows.append(FrequencyResponse.from_complex(w, values[ch][part][keep], ch, source, amp))
    return tuple(rows)


def sweep_limits(result: SweepResult) -> tuple:
    """Per instance: its omega, command amplitude and the limits reached while measured
    (frequency.sweep.window_limits); None for an instance whose result was lost."""
    ok = result.ok
    amps = result.context.instance_amplitude_deg
    return tuple({"omega_rad_s": float(w), "amplitude_deg": float(a), **lim} if ok[k] and lim is not None else None
                 for k, (w, a, lim) in enumerate(zip(result.omega_rad_s, amps, result.limits)))


def sweep_balance(result: SweepResult) -> tuple:
    """Per instance: its command amplitude and the harmonic balance behind its linearized twin (the
    amplitudes the loop runs at, their describing functions, whether it converged)."""
    amps = result.context.instance_amplitude_deg
    return tuple({"amplitude_deg": float(a), **b.as_dict()} for a, b in zip(amps, result.balance))


def balance_warnings(info: SweepInfo) -> list[str]:
    """One warning if a harmonic balance did not converge (its linearized point is then not trustworthy)."""
    off = [e for e in info.balance if not e["converged"]]
    if not off:
        return []
    where = ", ".join(f"{e['omega_rad_s']:g} rad/s at {e['amplitude_deg']:g} deg" for e in off)
    return [f"the harmonic balance did not converge at {where} (relative change left up to "
            f"{max(e['residual'] for e in off):.2g}): those linearized points are not balanced"]


def limit_warnings(info: SweepInfo) -> list[str]:
    """One warning per limit a sweep reached while measuring (the points are then not small-signal)."""
    out = []
    for key, what in LIMIT_WORDS.items():
        hit = [e for e in info.limits if e is not None and e[key] > 0.0]
        if hit:
            worst = max(e[key] / e["measure_s"] for e in hit)
            family = len(info.amplitudes_deg) > 1
            where = ", ".join(f"{e['omega_rad_s']:g}" + (f" ({e['amplitude_deg']:g} deg)" if family else "")
                              for e in hit)
            out.append(f"{what} while measuring at {where} rad/s (up to {100 * worst:.0f} % of the window): those "
                       "points are not small-signal")
    return out


LIMIT_WORDS = {"valve_current_beyond_rated_s": "valve current beyond its rating",
               "spool_on_stop_s": "spool on its stops", "rod_on_end_stop_s": "rod on its end stop",
               "cavitation_floor_s": "a chamber at the cavitation floor"}


def sweep_record(result: SweepResult) -> RunRecord:
    ctx = result.context
    job = ctx.job
    schedule = job.amplitude_deg if ctx.scheduled else None
    amplitudes = tuple(float(a) for a in (ctx.amplitudes_deg[0] if ctx.scheduled else ctx.amplitudes_deg[:, 0]))
    info = SweepInfo(tuple(float(w) for w in ctx.frequencies), amplitudes, job.measure_periods,
                     job.settle_periods, ctx.settle_s, dict(result.valid), ctx.direct, ctx.direct_reason,
                     result.wall_time_s, result.simulated_time_s, result.instance_steps,
                     {} if result.envelope is None else result.envelope.as_dict(), sweep_limits(result),
                     None if schedule is None else tuple(zip(schedule.omega_rad_s, schedule.amplitude_deg)),
                     sweep_balance(result))
    status = status_of(ctx.setup, result.faults)
    status.warnings.extend(limit_warnings(info))
    status.warnings.extend(balance_warnings(info))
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
