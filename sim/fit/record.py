"""A fit as data for its outputs: the JSON record (fit.json), the residual per frequency (residuals.csv)
and the held-out verdict."""

from __future__ import annotations

import numpy as np

from engine_gimbal.sim.fit.estimate import CONDITION_LIMIT, CORRELATION_LIMIT, FitResult, deviations

PREDICTION_LIMIT = 1.5  # held-out rms over the noise level below which the model predicts (explains) the data
RESIDUAL_COLUMNS = ("omega_rad_s", "used", "measured_db", "measured_deg", "fitted_db", "fitted_deg", "residual_db",
                    "residual_deg", "residual_db_over_noise", "residual_deg_over_noise")


def held_out_ratios(result: FitResult) -> tuple[float, float] | None:
    """The held-out rms deviation over the noise level (amplitude, phase), None without held-out frequencies."""
    if not result.data.holdout.any():
        return None
    db, deg = result.rms(held=True)
    return db / result.final.noise.amplitude_db, deg / result.final.noise.phase_deg


def verdict(result: FitResult) -> str:
    """One sentence: whether the held-out frequencies are predicted within PREDICTION_LIMIT x the noise."""
    ratios = held_out_ratios(result)
    if ratios is None:
        return "no frequencies held out: the residual shows how well the model fits, not whether it predicts"
    worst = max(ratios)
    if worst <= PREDICTION_LIMIT:
        return (f"the model predicts the held-out frequencies within {worst:.2f} x the noise (limit "
                f"{PREDICTION_LIMIT:g}): it explains the data")
    return (f"the held-out frequencies deviate {worst:.2f} x the noise (limit {PREDICTION_LIMIT:g}): the model fits "
            f"the data it saw but does not predict the others")


def residual_rows(result: FitResult) -> list[tuple]:
    """Per frequency: omega, used ('fit' or 'holdout'), measured, fitted and residual amplitude (dB) and
    phase (deg), and the residuals over the noise levels."""
    data, noise = result.data, result.final.noise
    db, deg = deviations(result.final.response, data.response)
    measured_db, measured_deg = data.amplitude_db, data.phase_deg
    return [(float(w), "holdout" if h else "fit", float(a), float(p), float(a + d), float(p + e), float(d), float(e),
             float(d / noise.amplitude_db), float(e / noise.phase_deg))
            for w, h, a, p, d, e in zip(data.omega_rad_s, data.holdout, measured_db, measured_deg, db, deg)]


def residual_csv(result: FitResult) -> str:
    lines = [",".join(RESIDUAL_COLUMNS)]
    for row in residual_rows(result):
        lines.append(",".join(row[1] if k == 1 else repr(v) for k, v in enumerate(row)))
    return "\n".join(lines) + "\n"


def _floats(a) -> list:
    return [float(v) for v in np.asarray(a).ravel()]


def _finite(x) -> float | None:
    """A number for JSON: None where it is not finite (an infinite standard error)."""
    return float(x) if np.isfinite(x) else None


def fit_record(result: FitResult, run: dict) -> dict:
    """fit.json: `run` (what was run: data file, model, config, preset, options), the free parameters
    with both stages' values, the standard errors, correlations, condition number, noise, residuals,
    held-out prediction and warnings."""
    fit_db, fit_deg = result.rms(held=False)
    ratios = held_out_ratios(result)
    held = None
    if ratios is not None:
        hd, hp = result.rms(held=True)
        held = {"frequencies_rad_s": _floats(result.data.omega_rad_s[result.data.holdout]), "rms_db": hd,
                "rms_deg": hp, "rms_db_over_noise": ratios[0], "rms_deg_over_noise": ratios[1],
                "limit_over_noise": PREDICTION_LIMIT}
    final, linear = result.final, result.linear
    return {
        "run": run,
        "data": {"channel": result.data.channel, "amplitude_deg": result.data.amplitude_deg,
                 "frequencies": int(len(result.data.omega_rad_s)), "fitted": int(result.data.fitted.sum()),
                 "held_out": int(result.data.holdout.sum())},
        "parameters": [{"name": f.name, "unit": f.unit, "start": f.start, "lower": f.lower, "upper": f.upper,
                        "bounds_from": f.bounds_from, "linearized": float(lv), "fitted": float(v), "sigma": _finite(s),
                        "relative_sigma": _finite(s / abs(v)) if v else None}
                       for f, lv, v, s in zip(result.free, linear.point, final.point, result.sigma)],
        "correlation": [_floats(row) for row in result.correlation],
        "condition_number": _finite(result.condition),
        "limits": {"correlation": CORRELATION_LIMIT, "condition_number": CONDITION_LIMIT},
        "noise": final.noise.as_dict(),
        "stages": [{"name": s.name, "iterations": s.iterations, "model_evaluations": s.evaluations,
                    "converged": s.converged, "message": s.message} for s in (linear, final)],
        "settle_s": result.settle_s,
        "fit_residual": {"rms_db": fit_db, "rms_deg": fit_deg,
                         "rms_db_over_noise": fit_db / final.noise.amplitude_db,
                         "rms_deg_over_noise": fit_deg / final.noise.phase_deg},
        "held_out": held,
        "verdict": verdict(result),
        "warnings": list(result.warnings),
        "residuals": [dict(zip(RESIDUAL_COLUMNS, row)) for row in residual_rows(result)],
    }
