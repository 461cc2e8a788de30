"""What a study's table says: the pass probability with its confidence interval, which parameters drive
the results (rank correlations; variance-based indices of a Saltelli design) and the percentile bands.

* Pass probability: the mean over the R randomized replicates of each replicate's pass fraction; its
  95 % interval mean -+ t_{0.975, R-1} s / sqrt(R) (s the replicates' standard deviation), clipped to
  [0, 1].  Each scrambled replicate is an unbiased estimate, so this interval is honest whatever the
  QMC variance reduction is (Owen 1997; L'Ecuyer, "Randomized quasi-Monte Carlo", 2018).  Where the
  replicates barely differ (all pass, or none: s = 0 says nothing about a rare failure) the interval is
  widened to contain the Clopper-Pearson interval of the pooled count, the plain Monte Carlo bound (for
  no failure in n samples about 3/n), which a QMC design only improves on.  A sample that failed to
  evaluate (an unstable simulation, an error) counts as not passing.
* Rank correlations: Spearman's rho of each parameter against the objective (the specification score
  when there is a specification, else the lowest gain margin) and against passing, over the QMC samples
  that evaluated.
* Sobol indices (Saltelli design): first order S_i = mean(f_B (f_AB^i - f_A)) / V (Saltelli et al. 2010)
  and total ST_i = mean((f_A - f_AB^i)^2) / (2 V) (Jansen 1999), V the variance of f over A and B; 95 %
  intervals by a seeded bootstrap over the base rows.
* Bands: the 5th, 50th and 95th percentile of the followed response's amplitude (dB) and phase (deg)
  at each grid frequency over the QMC samples that evaluated (the corners: over all corners).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

PERCENTILES = (5.0, 50.0, 95.0)
CONFIDENCE = 0.95
BOOTSTRAP = 1000


def pass_probability(passed: np.ndarray, replicate: np.ndarray) -> dict:
    """{"estimate", "low", "high", "replicates", "per_replicate"} from per-sample pass flags (1/0; NaN
    counts as 0) and their replicate numbers (>= 0)."""
    ok = np.nan_to_num(np.asarray(passed, float), nan=0.0)
    reps = sorted(set(int(r) for r in replicate))
    per = np.array([ok[replicate == r].mean() for r in reps])
    mean = float(per.mean())
    if len(per) < 2:
        return {"estimate": mean, "low": None, "high": None, "replicates": len(per), "per_replicate": per.tolist()}
    half = float(stats.t.ppf(0.5 + CONFIDENCE / 2, len(per) - 1) * per.std(ddof=1) / math.sqrt(len(per)))
    lo_cp, hi_cp = clopper_pearson(int(ok.sum()), len(ok))
    return {"estimate": mean, "low": min(max(0.0, mean - half), lo_cp), "high": max(min(1.0, mean + half), hi_cp),
            "replicates": len(per), "per_replicate": per.tolist(), "replicate_interval": [max(0.0, mean - half),
                                                                                            min(1.0, mean + half)],
            "clopper_pearson": [lo_cp, hi_cp]}


def clopper_pearson(k: int, n: int) -> tuple[float, float]:
    """The exact binomial 95 % interval of a probability from k successes in n independent trials."""
    a = 1.0 - CONFIDENCE
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def rank_correlations(values: np.ndarray, names, objective: np.ndarray, passed: np.ndarray | None) -> list[dict]:
    """Per parameter Spearman's rho against the objective (and against passing), sorted by |rho| with
    the objective, largest first.  Rows with a NaN objective are left out."""
    ok = np.isfinite(objective)
    out = []
    for i, name in enumerate(names):
        x = values[ok, i]
        rho = _spearman(x, objective[ok])
        rho_pass = None if passed is None else _spearman(x, np.nan_to_num(passed[ok], nan=0.0))
        out.append({"parameter": name, "rho_objective": rho, "rho_pass": rho_pass})
    return sorted(out, key=lambda r: -abs(r["rho_objective"]) if r["rho_objective"] is not None else 0.0)


def _spearman(x: np.ndarray, y: np.ndarray) -> float | None:
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    return float(stats.spearmanr(x, y).statistic)


def sobol_indices(f_a: np.ndarray, f_b: np.ndarray, f_ab: np.ndarray, names, seed: int = 0) -> list[dict]:
    """First-order and total indices per parameter from a Saltelli design: f_a, f_b (n,) and f_ab (d, n)
    (row i: A with column i from B); rows where any is NaN are left out."""
    ok = np.isfinite(f_a) & np.isfinite(f_b) & np.all(np.isfinite(f_ab), axis=0)
    a, b, ab = f_a[ok], f_b[ok], f_ab[:, ok]
    rng = np.random.default_rng(seed)
    boot = rng.integers(0, len(a), (BOOTSTRAP, len(a))) if len(a) else np.zeros((0, 0), int)

    def first(i, k):
        v = np.var(np.concatenate([a[k], b[k]]))
        return float(np.mean(b[k] * (ab[i, k] - a[k])) / v) if v > 0 else math.nan

    def total(i, k):
        v = np.var(np.concatenate([a[k], b[k]]))
        return float(0.5 * np.mean((a[k] - ab[i, k]) ** 2) / v) if v > 0 else math.nan

    out = []
    every = np.arange(len(a))
    for i, name in enumerate(names):
        row = {"parameter": name, "samples": int(len(a))}
        for key, fn in (("first", first), ("total", total)):
            row[key] = fn(i, every) if len(a) > 1 else math.nan
            draws = np.array([fn(i, k) for k in boot]) if len(a) > 1 else np.array([])
            draws = draws[np.isfinite(draws)]
            lo, hi = ((float(np.quantile(draws, (1 - CONFIDENCE) / 2)), float(np.quantile(draws, (1 + CONFIDENCE) / 2)))
                      if len(draws) else (math.nan, math.nan))
            row[f"{key}_low"], row[f"{key}_high"] = lo, hi
        out.append(row)
    return out


def bands(amplitude_db: np.ndarray, phase_deg: np.ndarray) -> dict:
    """{percentile: (amplitude_db (frequencies,), phase_deg (frequencies,))} over the rows (samples) that
    are finite throughout."""
    ok = np.all(np.isfinite(amplitude_db), axis=1) & np.all(np.isfinite(phase_deg), axis=1)
    if not ok.any():
        return {}
    return {p: (np.percentile(amplitude_db[ok], p, axis=0), np.percentile(phase_deg[ok], p, axis=0))
            for p in PERCENTILES}
