"""The samples of a study: which parameter values each sample's plant gets.

Designs (all deterministic in the seed, so a resumed study draws exactly the same samples):

* `qmc`: R randomized replicates of n = N / R points each of a scrambled Sobol sequence
  (scipy.stats.qmc.Sobol, an independent Owen scrambling per replicate).  Each replicate is an unbiased
  estimate of any mean over the tolerances (the pass probability), so their spread gives an honest
  confidence interval (Student t on R - 1 degrees of freedom); n a power of 2 keeps Sobol's balance.
* `saltelli`: the same replicates of a Sobol sequence in 2d dimensions split into base matrices A and B
  (n rows each) and, for each parameter i, A with its column i taken from B (A_B^i): n (d + 2) samples per
  replicate, for first-order and total variance-based indices (statistics.sobol_indices).
* `corners`: the full factorial of every parameter's corners (tolerances.Tolerance.corners).

Sample 0 is always the nominal plant (role "nominal"), kept out of every statistic.  Values are in
the u space (0, 1)^d of the design until `Tolerances` maps them (tolerances.Tolerance.value).
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.robust.tolerances import Tolerances

DESIGNS = ("qmc", "saltelli", "corners")
MAX_CORNERS = 4096  # a full factorial beyond this is not a corner study any more
NOMINAL = "nominal"


@dataclass(frozen=True)
class Design:
    """Per sample (rows): its replicate (-1: the nominal or a corner), its role ("nominal", "qmc", "A",
    "B", "AB<i>" or "corner") and its parameter values (SI, columns in tolerances.names order)."""

    kind: str
    names: tuple[str, ...]
    values: np.ndarray  # (samples, parameters), SI
    replicate: np.ndarray  # (samples,) int
    role: tuple[str, ...]
    seed: int
    replicates: int

    def __len__(self) -> int:
        return len(self.role)

    @property
    def statistical(self) -> np.ndarray:
        """The samples that estimate a probability over the tolerances (qmc, A and B rows)."""
        return np.array([r in ("qmc", "A", "B") for r in self.role])


def _sobol(d: int, n: int, seed: int, replicate: int) -> np.ndarray:
    """n points of a scrambled Sobol sequence in d dimensions, replicate `replicate` of seed `seed`."""
    engine = qmc.Sobol(d, scramble=True, seed=np.random.default_rng([seed, replicate]))
    with warnings.catch_warnings():  # n not a power of 2: allowed, Sobol's balance is then approximate
        warnings.simplefilter("ignore", UserWarning)
        return engine.random(n)


def make_design(tol: Tolerances, kind: str, samples: int | None, replicates: int, seed: int) -> Design:
    """The design of a study (see the module docstring); `samples` N: the qmc points (all replicates), or
    the Saltelli base rows n R (each costs d + 2 samples); None for the corners."""
    if kind not in DESIGNS:
        raise InputError(f"--design: expected one of {', '.join(DESIGNS)}, got {kind!r}")
    names, d = tol.names, len(tol.parameters)
    nominal = np.array([[t.nominal for t in tol.parameters]])
    if kind == "corners":
        if samples is not None:
            raise InputError(f"--samples: the corners design runs every corner ({_corner_count(tol)}); expected no "
                             f"--samples with it, got {samples}")
        count = _corner_count(tol)
        if count > MAX_CORNERS:
            raise InputError(f"--design corners: expected at most {MAX_CORNERS} corners, got {count} "
                             f"(the product of every parameter's corner count)")
        grid = np.array(list(itertools.product(*(t.corners for t in tol.parameters))), float)
        values = np.vstack([nominal, grid])
        return Design(kind, names, values, np.full(len(values), -1), (NOMINAL,) + ("corner",) * len(grid), seed, 0)
    if replicates < 2:
        raise InputError(f"--replicates: expected at least 2 (their spread is the interval), got {replicates}")
    if samples is None or samples < replicates or samples % replicates:
        raise InputError(f"--samples: expected a multiple of --replicates {replicates} (at least one point each), "
                         f"got {samples}")
    n = samples // replicates
    rows, reps, roles = [nominal], [-1], [NOMINAL]
    for r in range(replicates):
        if kind == "qmc":
            u = _sobol(d, n, seed, r)
            blocks = [("qmc", u)]
        else:
            u = _sobol(2 * d, n, seed, r)
            a, b = u[:, :d], u[:, d:]
            blocks = [("A", a), ("B", b)]
            for i in range(d):
                ab = a.copy()
                ab[:, i] = b[:, i]
                blocks.append((f"AB{i}", ab))
        for role, block in blocks:
            rows.append(np.column_stack([t.value(block[:, i]) for i, t in enumerate(tol.parameters)]))
            reps += [r] * len(block)
            roles += [role] * len(block)
    return Design(kind, names, np.vstack(rows), np.array(reps), tuple(roles), seed, replicates)


def _corner_count(tol: Tolerances) -> int:
    return int(np.prod([len(t.corners) for t in tol.parameters]))
