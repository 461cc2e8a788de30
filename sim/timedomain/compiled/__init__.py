"""The compiled co-simulation: the numpy loop's orchestration (cosim.CoSimulation) compiled with numba,
calling libmujoco's mj_step directly, over lanes of one replicated model with slot reuse.

Nothing of numba is imported until a batch runs (`run_compiled`), so the command line starts without it.
Modules: `plan` (lanes and workers from a cost model; no numba), `layout` (the kernel's tables),
`encode` (instances as rows), `jit` (cache folder, shared equations, libmujoco), `kernel` (the
compiled loop), `driver` (lanes, slots, per-copy values, tail shrink, results).
"""

from __future__ import annotations


def run_compiled(instances, control_period: float, report=None, lanes: int | None = None):
    """Run a batch of sim.timedomain.batch.Instance on the compiled kernel (see driver.run)."""
    from .driver import run

    return run(list(instances), control_period, report, lanes)
