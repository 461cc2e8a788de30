"""The estimate: weighted least squares of the measured response on the model family, first on the
balanced linear loop, then refined on simulated sweeps, so that what is reported is the nonlinear
model's fit; its standard errors, correlations, identifiability and residuals.

Residuals are the model's deviation from the data per frequency in amplitude (dB) and phase (deg, of
the ratio model / measured, so no unwrapping enters), each divided by its noise level: sigma_A (dB) and
sigma_phi (deg), given or estimated from the residuals (each group's sum of squares over its share of the
degrees of freedom, n - p/2).  Before any estimate the two are weighted alike in natural units (nepers
and radians: 1 dB against 6.6 deg).  Held-out frequencies are in every evaluation but in no residual.

Coordinates: every free parameter is stepped in units of its scale (fit.free.FreeParameter.scale); the
Jacobian is a forward difference (backwards at the upper bound) of STEP scales on the balanced loop, and
of DIFFERENCE_SIGMA standard errors of the linear stage's estimate on the simulated sweeps: a step far
below the uncertainty would measure the simulated response's fine-scale roughness (the gain band's
sampled switching, see below) instead of its slope -- 1 % of the delay's scale is 2 us, 0.03 of its
standard error at 2 deg of phase noise.

1. Linearized: scipy's trust-region reflective least squares inside the bounds on the balanced loop.
2. Simulated: Gauss-Newton from there, each iteration one batch of the compiled kernel holding the point
   and its difference points (all frequencies of all of them), the step a bounded linear least squares
   (scipy.optimize.lsq_linear), halved when it does not lower the cost.  It stops when every component of
   the step is below CONVERGED_SIGMA standard errors, or when a step below RESOLUTION_SIGMA of them does
   not lower the cost (the resolution of the simulated response: the `paper` preset's Eq. 21 gain band
   switches at sampled instants, so the response is smooth only down to a small scale).  The point
   reported is the last one simulated, with its residuals and its Jacobian.

The covariance of the estimate is (J' J)^-1 of the weighted residuals at that point (when J is singular:
infinite standard errors, and the correlations of its pseudo-inverse); standard errors are its diagonal's roots, correlations it over their outer product.  Two
parameters are not separately identifiable when |correlation| > CORRELATION_LIMIT; a combination of
several is poorly determined when the condition number of the Jacobian with unit-norm columns exceeds
CONDITION_LIMIT (Belsley, Kuh and Welsch's strong-collinearity index, Regression Diagnostics, 1980).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import least_squares, lsq_linear

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.fit.data import FitData
from engine_gimbal.sim.fit.free import FreeParameter
from engine_gimbal.sim.fit.model import ModelFamily

STEP = 0.01  # forward-difference step of the balanced loop, in scales (1 % of a value's typical size)
DIFFERENCE_SIGMA = 0.5  # the simulated stage's steps: this many standard errors of the linear stage's estimate,
MAX_STEP = 0.1  # ... within STEP .. MAX_STEP scales
CONVERGED_SIGMA = 0.05  # the refinement stops when every step component is below this many standard errors
MAX_REFINEMENTS = 8  # simulated Gauss-Newton iterations (batches) at most
MAX_HALVINGS = 4  # step halvings before a refinement is given up
RESOLUTION_SIGMA = 0.25  # a step this small (standard errors) that does not lower the cost ends the refinement
LINEAR_MAX_EVALUATIONS = 40  # trust-region evaluations of the balanced loop at most
CORRELATION_LIMIT = 0.95
CONDITION_LIMIT = 30.0
SINGULAR_CONDITION = 1e7  # a scaled Jacobian this ill-conditioned is singular (J' J at 1e14, near double precision)
NATURAL_NOISE_DEG = float(np.degrees(np.log(10.0) / 20.0))  # 1 dB is 0.1151 Np; the same in radians, 6.60 deg


@dataclass(frozen=True)
class Noise:
    """The noise levels the residuals are divided by: amplitude (dB) and phase (deg), and how they came."""

    amplitude_db: float
    phase_deg: float
    origin: str  # "given", "estimated from the residuals", "natural units (no estimate yet)"

    def as_dict(self) -> dict:
        return {"amplitude_db": self.amplitude_db, "phase_deg": self.phase_deg, "origin": self.origin}


NATURAL = Noise(1.0, NATURAL_NOISE_DEG, "natural units (1 dB against 6.6 deg)")


def given_noise(amplitude_db: float | None, phase_deg: float | None) -> Noise | None:
    """The noise levels of --noise-db and --noise-deg (both or neither), checked."""
    if amplitude_db is None and phase_deg is None:
        return None
    if amplitude_db is None or phase_deg is None:
        raise InputError("--noise-db and --noise-deg: expected both (the noise of amplitude and of phase) or neither "
                         "(estimated from the residuals), got one")
    for flag, v in (("--noise-db", amplitude_db), ("--noise-deg", phase_deg)):
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"{flag}: expected a noise level > 0, got {v!r}")
    return Noise(float(amplitude_db), float(phase_deg), "given")


def deviations(model: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Model minus data per frequency: amplitude (dB) and phase (deg, of model / measured, in -180..180)."""
    ratio = np.asarray(model) / np.asarray(measured)
    return 20.0 * np.log10(np.abs(ratio)), np.degrees(np.angle(ratio))


def estimated_noise(dev_db: np.ndarray, dev_deg: np.ndarray, n_free: int) -> Noise:
    """Noise levels from fit residuals: each group's sum of squares over its share n - p/2 of the degrees of
    freedom."""
    dof = len(dev_db) - 0.5 * n_free
    return Noise(float(np.sqrt(np.sum(dev_db**2) / dof)), float(np.sqrt(np.sum(dev_deg**2) / dof)),
                 "estimated from the residuals")


def weighted(dev_db: np.ndarray, dev_deg: np.ndarray, noise: Noise) -> np.ndarray:
    return np.concatenate([dev_db / noise.amplitude_db, dev_deg / noise.phase_deg])


@dataclass(frozen=True)
class Stage:
    """One stage's result: the point (SI), the model's response there at every data frequency, its noise
    levels, the Jacobian of the weighted fit residuals in scales (2 n_fit x p), evaluations and iterations,
    and whether it converged."""

    name: str  # "linearized" or "simulated"
    point: np.ndarray
    response: np.ndarray
    noise: Noise
    jacobian: np.ndarray
    evaluations: int  # model points evaluated
    iterations: int
    converged: bool
    message: str = ""


@dataclass(frozen=True)
class FitResult:
    """The fit: free parameters and data, both stages (the simulated one is the estimate), the covariance
    (SI), standard errors, correlation matrix, condition number, warnings, and the settling time the
    simulated points shared (s)."""

    free: tuple[FreeParameter, ...]
    data: FitData
    start_response: np.ndarray  # the balanced loop at the start, every data frequency
    linear: Stage
    final: Stage
    covariance: np.ndarray
    settle_s: float
    warnings: tuple[str, ...] = field(default=())

    @property
    def estimate(self) -> np.ndarray:
        return self.final.point

    @property
    def sigma(self) -> np.ndarray:
        """Standard errors (SI); infinite when the Jacobian is singular."""
        if singular(self.final.jacobian):
            return np.full(len(self.free), np.inf)
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    @property
    def correlation(self) -> np.ndarray:
        s = np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))
        with np.errstate(invalid="ignore", divide="ignore"):
            c = self.covariance / np.outer(s, s)
        return np.clip(np.where(np.isfinite(c), c, 0.0), -1.0, 1.0)

    @property
    def condition(self) -> float:
        """Condition number of the final Jacobian with unit-norm columns."""
        return collinearity(self.final.jacobian)

    @property
    def deviations(self) -> tuple[np.ndarray, np.ndarray]:
        """The fitted (simulated) model minus the data at every frequency: dB, deg."""
        return deviations(self.final.response, self.data.response)

    def rms(self, held: bool) -> tuple[float, float]:
        """RMS deviation (dB, deg) over the fit frequencies (held False) or the held-out ones (True; NaN if
        none)."""
        sel = self.data.holdout if held else self.data.fitted
        if not sel.any():
            return float("nan"), float("nan")
        db, deg = self.deviations
        return float(np.sqrt(np.mean(db[sel] ** 2))), float(np.sqrt(np.mean(deg[sel] ** 2)))


def collinearity(jacobian: np.ndarray) -> float:
    """Condition number of a Jacobian whose columns are scaled to unit norm (inf if a column is zero)."""
    norms = np.linalg.norm(jacobian, axis=0)
    if np.any(norms == 0.0):
        return float("inf")
    s = np.linalg.svd(jacobian / norms, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def singular(jacobian: np.ndarray) -> bool:
    """The data do not see some combination of the free values at all (to working precision)."""
    return collinearity(jacobian) > SINGULAR_CONDITION


def covariance_of(jacobian: np.ndarray) -> np.ndarray:
    """(J' J)^-1 of weighted residuals; its pseudo-inverse when J is singular (then only its correlations
    mean anything: the standard errors are infinite, see FitResult.sigma)."""
    jtj = jacobian.T @ jacobian
    return np.linalg.pinv(jtj, hermitian=True) if singular(jacobian) else np.linalg.inv(jtj)


class _Problem:
    """The family, the data and the coordinates: x = p / scale, bounds in x, forward-difference points."""

    def __init__(self, family: ModelFamily, data: FitData):
        self.family, self.data = family, data
        self.scale = np.array([f.scale for f in family.free])
        self.lower = np.array([f.lower for f in family.free]) / self.scale
        self.upper = np.array([f.upper for f in family.free]) / self.scale
        self.fit = data.fitted

    def point(self, x) -> np.ndarray:
        return np.clip(np.asarray(x, float), self.lower, self.upper) * self.scale

    def difference_points(self, x, size=STEP) -> tuple[np.ndarray, np.ndarray]:
        """The point and its forward-difference points (rows, SI), and the steps in scales (`size`, one or
        one per parameter; backwards where a step forwards would leave the bounds)."""
        x = np.asarray(x, float)
        size = np.broadcast_to(np.asarray(size, float), x.shape)
        steps = np.where(x + size <= self.upper, size, -size)
        xs = [x] + [x + np.eye(len(x))[k] * steps[k] for k in range(len(x))]
        return np.array([self.point(v) for v in xs]), steps

    def deviations(self, response) -> tuple[np.ndarray, np.ndarray]:
        db, deg = deviations(response, self.data.response)
        return db[self.fit], deg[self.fit]

    def residual(self, response, noise: Noise) -> np.ndarray:
        return weighted(*self.deviations(response), noise)

    def jacobian(self, responses, steps, noise: Noise) -> np.ndarray:
        base = self.residual(responses[0], noise)
        return np.column_stack([(self.residual(r, noise) - base) / s for r, s in zip(responses[1:], steps)])


def _linear_stage(problem: _Problem, noise: Noise | None, report: Callable[[str], None]) -> tuple[Stage, np.ndarray]:
    """Trust-region least squares on the balanced loop from the start; returns the stage and the start's
    response."""
    family = problem.family
    weights = noise or NATURAL
    cache: dict[bytes, np.ndarray] = {}
    count = [0]

    def responses(points) -> list[np.ndarray]:
        todo = []
        for p in points:
            key = np.asarray(p, float).tobytes()
            if key not in cache:
                todo.append((key, p))
        if todo:
            got = family.linearized(np.array([p for _, p in todo]))
            count[0] += len(todo)
            cache.update({key: r for (key, _), r in zip(todo, got)})
        return [cache[np.asarray(p, float).tobytes()] for p in points]

    def fun(x):
        return problem.residual(responses([problem.point(x)])[0], weights)

    def jac(x):
        points, steps = problem.difference_points(x)
        return problem.jacobian(responses(points), steps, weights)

    x0 = family.start / problem.scale
    start_response = responses([family.start])[0]
    report(f"balanced loop: least squares from the start ({len(family.free)} free, "
           f"{int(problem.fit.sum())} fit frequencies)")
    sol = least_squares(fun, x0, jac=jac, bounds=(problem.lower, problem.upper), method="trf", x_scale=1.0,
                        max_nfev=LINEAR_MAX_EVALUATIONS, xtol=1e-4, ftol=1e-4)
    p = problem.point(sol.x)
    response = responses([p])[0]
    stage_noise = noise or estimated_noise(*problem.deviations(response), len(family.free))
    points, steps = problem.difference_points(sol.x)
    j = problem.jacobian(responses(points), steps, stage_noise)
    report(f"balanced loop: {sol.nfev} evaluations, " + _describe(family.free, p))
    return Stage("linearized", p, response, stage_noise, j, count[0], int(sol.nfev), bool(sol.status > 0),
                 sol.message), start_response


def _describe(free, point) -> str:
    return ", ".join(f"{f.name} = {v:.6g}" for f, v in zip(free, point))


def difference_steps(jacobian: np.ndarray) -> np.ndarray:
    """The simulated stage's difference steps (scales): DIFFERENCE_SIGMA standard errors of the linear
    stage's estimate, within STEP .. MAX_STEP."""
    sigma = np.sqrt(np.clip(np.diag(covariance_of(jacobian)), 0.0, None))
    return np.clip(DIFFERENCE_SIGMA * np.where(np.isfinite(sigma), sigma, MAX_STEP), STEP, MAX_STEP)


def _simulated_stage(problem: _Problem, x0: np.ndarray, noise: Noise | None, settle_s: float, size: np.ndarray,
                     report: Callable[[str], None]) -> Stage:
    """Gauss-Newton on the simulated sweeps from x0 (scales), difference steps `size` (scales)."""
    family = problem.family
    n_free = len(family.free)
    evaluations = 0

    def batch(x):
        nonlocal evaluations
        points, steps = problem.difference_points(x, size)
        evaluations += len(points)
        return family.simulated(points, settle_s), steps

    x = np.asarray(x0, float)
    responses, steps = batch(x)
    converged, message, iterations = False, "", 0
    for iterations in range(1, MAX_REFINEMENTS + 1):
        weights = noise or estimated_noise(*problem.deviations(responses[0]), n_free)
        r, j = problem.residual(responses[0], weights), problem.jacobian(responses, steps, weights)
        sigma_x = np.sqrt(np.clip(np.diag(covariance_of(j)), 0.0, None))
        step = lsq_linear(j, -r, bounds=(problem.lower - x, problem.upper - x + 1e-15)).x
        cost = float(r @ r)
        with np.errstate(divide="ignore", invalid="ignore"):
            relative = np.where(sigma_x > 0, np.abs(step) / sigma_x, 0.0)
        report(f"simulated sweeps, iteration {iterations}: cost {cost:.4g}, next step up to {relative.max():.2g} "
               f"standard errors, " + _describe(family.free, problem.point(x)))
        if np.all(relative < CONVERGED_SIGMA):
            converged, message = True, f"the next step is below {CONVERGED_SIGMA:g} standard errors"
            break
        if iterations == MAX_REFINEMENTS:
            message = f"still moving after {MAX_REFINEMENTS} iterations (the last step up to {relative.max():.2g} " \
                      f"standard errors)"
            break
        for _ in range(MAX_HALVINGS + 1):
            trial = np.clip(x + step, problem.lower, problem.upper)
            new, new_steps = batch(trial)
            if float(np.sum(problem.residual(new[0], weights) ** 2)) <= cost:
                x, responses, steps = trial, new, new_steps
                break
            if np.all(relative < RESOLUTION_SIGMA):
                converged = True
                message = (f"the remaining step (at most {relative.max():.2g} standard errors) does not lower the cost: "
                           f"the simulated response's resolution")
                break
            step, relative = 0.5 * step, 0.5 * relative
        else:
            message = "no step lowers the cost"
        if message:
            break
    weights = noise or estimated_noise(*problem.deviations(responses[0]), n_free)
    j = problem.jacobian(responses, steps, weights)
    return Stage("simulated", problem.point(x), responses[0], weights, j, evaluations, iterations, converged, message)


def check_points(n_free: int, data: FitData) -> None:
    """InputError unless the fit keeps more frequencies than there are free parameters (amplitude and phase at
    each: 2 n_fit residuals, at least n_free + 2 degrees of freedom for the estimate and its two noise levels)."""
    n_fit = int(data.fitted.sum())
    if n_fit < n_free + 1:
        raise InputError(f"--free: {n_free} free parameter{'s need' if n_free > 1 else ' needs'} at least {n_free + 1} "
                         f"fit frequencies (amplitude and phase at each), got {n_fit} ({len(data.omega_rad_s)} "
                         f"measured, {int(data.holdout.sum())} held out)")


def fit_model(family: ModelFamily, data: FitData, noise: Noise | None = None,
              report: Callable[[str], None] | None = None) -> FitResult:
    """Fit the family's free parameters to the data (see the module docstring); `noise` None estimates it
    from the residuals.  FitFailed (fit.model) if the model goes unstable at a point asked for."""
    report = report or (lambda text: None)
    check_points(len(family.free), data)
    problem = _Problem(family, data)
    settle_s = family.context(family.start).settle_s
    linear, start_response = _linear_stage(problem, noise, report)
    final = _simulated_stage(problem, linear.point / problem.scale, noise, settle_s,
                             difference_steps(linear.jacobian), report)
    cov_x = covariance_of(final.jacobian)
    cov = cov_x * np.outer(problem.scale, problem.scale)
    result = FitResult(family.free, data, start_response, linear, final, cov, settle_s)
    return FitResult(**{**result.__dict__, "warnings": identifiability_warnings(result)})


def identifiability_warnings(result: FitResult) -> tuple[str, ...]:
    """Pairs with |correlation| > CORRELATION_LIMIT, a condition number above CONDITION_LIMIT, estimates on
    a bound, a refinement that did not converge."""
    out = []
    corr, names = result.correlation, [f.name for f in result.free]
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            if abs(corr[a, b]) > CORRELATION_LIMIT:
                out.append(f"{names[a]} and {names[b]} are not separately identifiable from these data: correlation "
                           f"{corr[a, b]:+.3f} (|r| > {CORRELATION_LIMIT:g}); only a combination of them is")
    cond = result.condition
    if cond > CONDITION_LIMIT:
        out.append(f"condition number {cond:.3g} of the scaled Jacobian exceeds {CONDITION_LIMIT:g}: a combination of "
                   f"the free parameters is poorly determined by these data")
    for f, v in zip(result.free, result.estimate):
        tol = 1e-9 * (f.upper - f.lower)
        if v <= f.lower + tol or v >= f.upper - tol:
            out.append(f"{f.name} = {v:.6g} {f.unit} ends on its bound ({f.lower:.6g} .. {f.upper:.6g}); its standard "
                       f"error assumes it could move past it")
    if not result.final.converged:
        out.append(f"the simulated refinement did not converge: {result.final.message}")
    return tuple(out)
