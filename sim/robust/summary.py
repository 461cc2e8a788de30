"""A finished study's summary (summary.json and the printed table): counts, the nominal plant's figures,
each figure's spread, the pass probability with its interval, what drives the results, the worst
samples and, with --verify, the simulated check of the worst linear ones.  Computed from the table's
rows (study.study_arrays), so a resumed study summarizes exactly like an uninterrupted one."""

from __future__ import annotations

import math

import numpy as np

from engine_gimbal.sim.robust.evaluate import FIGURES
from engine_gimbal.sim.robust.statistics import bands, pass_probability, rank_correlations, sobol_indices
from engine_gimbal.sim.robust.study import Study, number, study_arrays

SPREAD = (0.0, 5.0, 50.0, 95.0, 100.0)  # percentiles of each figure over the samples


def objective_name(study: Study) -> str:
    return "spec_score" if study.base.spec is not None else "gain_margin_db"


def _finite(x):
    return None if x is None or not math.isfinite(x) else float(x)


def summarize(study: Study, rows: dict, verify: dict | None = None) -> dict:
    d = study.design
    arrays = study_arrays(study, rows)
    stat = d.statistical if d.kind != "corners" else np.array([r == "corner" for r in d.role])
    errors = [(k, arrays["error"][k]) for k in range(len(d)) if arrays["error"][k]]
    out = {"samples": len(d), "evaluated": len(d) - len(errors), "failed": len(errors),
           "errors": [{"sample": k, "error": e} for k, e in errors[:20]],
           "nominal": {f: _finite(arrays[f][0]) for f in FIGURES}}
    out["spread"] = {f: {f"p{p:g}": _finite(np.nanpercentile(arrays[f][stat], p)) if np.isfinite(arrays[f][stat]).any()
                         else None for p in SPREAD} for f in FIGURES}
    objective = objective_name(study)
    passed = arrays["spec_passed"] if study.base.spec is not None else None
    if passed is not None:
        p = np.nan_to_num(passed, nan=0.0)
        if d.kind == "corners":
            out["pass"] = {"fraction": float(p[stat].mean()), "all_corners_pass": bool(np.all(p[stat] == 1.0)),
                           "note": "corners are not a probability sample: the fraction of corners passing"}
        else:
            out["pass"] = pass_probability(p[stat], d.replicate[stat])
    out["objective"] = objective
    out["rank_correlations"] = rank_correlations(d.values[stat], d.names, arrays[objective][stat],
                                                 None if passed is None else passed[stat])
    if d.kind == "saltelli":
        out["sobol"] = _sobol(study, arrays[objective])
    worst = sorted(((arrays[objective][k], k) for k in range(1, len(d)) if math.isfinite(arrays[objective][k])))[:5]
    out["worst"] = [{"sample": k, objective: float(v), **{n: float(d.values[k, i]) for i, n in enumerate(d.names)}}
                    for v, k in worst]
    if verify:
        out["verify"] = _verify(study, rows, verify, objective)
    return out


def _sobol(study: Study, f: np.ndarray) -> list[dict]:
    d = study.design
    role = np.array(d.role)
    f_a = np.concatenate([f[(role == "A") & (d.replicate == r)] for r in range(d.replicates)])
    f_b = np.concatenate([f[(role == "B") & (d.replicate == r)] for r in range(d.replicates)])
    f_ab = np.array([np.concatenate([f[(role == f"AB{i}") & (d.replicate == r)] for r in range(d.replicates)])
                     for i in range(len(d.names))])
    return sobol_indices(f_a, f_b, f_ab, d.names, seed=d.seed)


def _verify(study: Study, rows: dict, verify: dict, objective: str) -> list[dict]:
    out = []
    for k in sorted(verify, key=lambda s: number(rows[s][objective])):
        lin, sim = rows[k], verify[k]
        entry = {"sample": k, f"{objective}_{study.method}": _finite(number(lin[objective])),
                 f"{objective}_simulated": _finite(number(sim[objective])), "error": sim["error"] or None}
        if study.base.spec is not None:
            entry["passed_" + study.method] = number(lin["spec_passed"]) == 1.0
            entry["passed_simulated"] = number(sim["spec_passed"]) == 1.0
        out.append(entry)
    return out


def response_bands(study: Study, rows: dict) -> dict:
    """The percentile bands of the followed response (statistics.bands) and the nominal curve."""
    d = study.design
    arrays = study_arrays(study, rows)
    n = len(study.base.frequencies_rad_s)
    cols = study.response_columns
    amp = np.column_stack([arrays[c] for c in cols[:n]])
    phase = np.column_stack([arrays[c] for c in cols[n:]])
    stat = d.statistical if d.kind != "corners" else np.array([r == "corner" for r in d.role])
    return {"bands": bands(amp[stat], phase[stat]), "nominal": (amp[0], phase[0]),
            "omega_rad_s": np.asarray(study.base.frequencies_rad_s, float)}


def format_summary(study: Study, s: dict) -> str:
    """The printed summary (one screen)."""
    lines = [f"robust study: {s['samples']} samples ({study.design.kind}, {study.method} route), "
             f"{s['evaluated']} evaluated, {s['failed']} failed"]
    for e in s["errors"][:3]:
        lines.append(f"  failed sample {e['sample']}: {e['error']}")
    if "pass" in s:
        p = s["pass"]
        if "estimate" in p:
            ci = "" if p["low"] is None else f", 95 % interval {p['low']:.3f} .. {p['high']:.3f}"
            lines.append(f"pass probability {p['estimate']:.3f}{ci} ({p['replicates']} replicates)")
        else:
            lines.append(f"corners passing {p['fraction']:.3f} (all pass: {'yes' if p['all_corners_pass'] else 'no'})")
    lines.append(f"{'figure':<28} {'nominal':>10} {'p5':>10} {'median':>10} {'p95':>10} {'worst':>10}")
    for f in ("spec_score", "gain_margin_db", "phase_margin_deg", "delay_margin_s", "modulus_margin", "mode_margin_db",
              "peak_db", "composite_1_fit_rad_s"):
        sp = s["spread"][f]
        if sp["p50"] is None:
            continue
        nom = s["nominal"][f]
        lines.append(f"{f:<28} {_fmt(nom):>10} {_fmt(sp['p5']):>10} {_fmt(sp['p50']):>10} {_fmt(sp['p95']):>10} "
                     f"{_fmt(sp['p0']):>10}")
    lines.append(f"rank correlation with {s['objective']} (Spearman), strongest first:")
    for r in s["rank_correlations"]:
        rp = "" if r["rho_pass"] is None else f"   with passing {r['rho_pass']:+.3f}"
        lines.append(f"  {r['parameter']:<44} {_fmt(r['rho_objective'], '+.3f'):>8}{rp}")
    for r in s.get("sobol", []):
        lines.append(f"  Sobol {r['parameter']:<38} first {_fmt(r['first'], '.3f')} [{_fmt(r['first_low'], '.3f')}, "
                     f"{_fmt(r['first_high'], '.3f')}]  total {_fmt(r['total'], '.3f')} [{_fmt(r['total_low'], '.3f')}, "
                     f"{_fmt(r['total_high'], '.3f')}]")
    for v in s.get("verify", []):
        keys = [k for k in v if k.startswith(s["objective"])]
        lines.append(f"  verify sample {v['sample']}: " + ", ".join(f"{k} {_fmt(v[k])}" for k in keys)
                     + (f", error {v['error']}" if v["error"] else ""))
    return "\n".join(lines) + "\n"


def _fmt(x, spec: str = ".4g") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)
