"""A fit as text: the estimates with their standard errors, the correlation matrix, noise, residual and
held-out prediction, the residual per frequency, the warnings.  Renders fit.record's data."""

from __future__ import annotations

from engine_gimbal.sim.fit.estimate import CONDITION_LIMIT, FitResult
from engine_gimbal.sim.fit.record import held_out_ratios, residual_rows, verdict


def fit_text(result: FitResult, header: str) -> str:
    free, final = result.free, result.final
    width = max(len(f.name) for f in free)
    lines = [header, "",
             f"{'parameter':<{width}}  {'unit':<6} {'start':>12} {'linearized':>12} {'fitted':>12} {'sigma':>10} "
             f"{'sigma/value':>11}  bounds"]
    for f, lv, v, s in zip(free, result.linear.point, final.point, result.sigma):
        rel = f"{100 * s / abs(v):10.2f}%" if v else f"{'-':>11}"
        lines.append(f"{f.name:<{width}}  {f.unit:<6} {f.start:12.5g} {lv:12.5g} {v:12.5g} {s:10.3g} {rel}  "
                     f"{f.lower:.4g} .. {f.upper:.4g} ({f.bounds_from})")
    lines += ["", "correlation"]
    corr = result.correlation
    for k, f in enumerate(free):
        lines.append(f"  {f.name:<{width}}  " + " ".join(f"{c:+7.3f}" for c in corr[k]))
    lines.append(f"condition number of the scaled Jacobian {result.condition:.3g} (limit {CONDITION_LIMIT:g})")
    noise = final.noise
    fit_db, fit_deg = result.rms(held=False)
    lines += ["",
              f"noise level {noise.amplitude_db:.3g} dB, {noise.phase_deg:.3g} deg ({noise.origin})",
              f"fit residual rms {fit_db:.3g} dB, {fit_deg:.3g} deg ({fit_db / noise.amplitude_db:.2f} and "
              f"{fit_deg / noise.phase_deg:.2f} x the noise), simulated sweeps, {final.iterations} iterations "
              f"({final.evaluations} model points)"]
    ratios = held_out_ratios(result)
    if ratios is not None:
        hd, hp = result.rms(held=True)
        lines.append(f"held-out prediction rms {hd:.3g} dB, {hp:.3g} deg ({ratios[0]:.2f} and {ratios[1]:.2f} x the "
                     f"noise) at {int(result.data.holdout.sum())} frequencies")
    lines += [verdict(result), "", "residual per frequency (fitted simulated model minus data)",
              f"{'omega rad/s':>11} {'used':>8} {'data dB':>9} {'data deg':>9} {'res dB':>8} {'res deg':>8} "
              f"{'dB/noise':>8} {'deg/noise':>9}"]
    for w, used, a, p, _, _, d, e, zd, ze in residual_rows(result):
        lines.append(f"{w:11.4g} {used:>8} {a:9.3f} {p:9.2f} {d:+8.3f} {e:+8.2f} {zd:+8.2f} {ze:+9.2f}")
    return "\n".join(lines) + "\n"
