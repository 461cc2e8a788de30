"""The model family a fit searches: the setup (model file, configuration, preset, `--set` values) with
the free parameters at given values, and its closed-loop response at the data's frequencies and
command amplitude, two ways:

* `linearized`: the loop balanced at the amplitude (linear.balance, describing functions) -- cheap, the
  start of the estimate;
* `simulated`: stepped sines of the co-simulation, every point of a Jacobian in one batch of the
  compiled kernel (timedomain.batch), each instance measured exactly as `gimbal sweep` measures --
  what the estimate is finally made on.

All points share one settling time (the sweep's rule at the start), so that the simulated response moves
smoothly with the parameters: a settling rule re-applied at every point would shift the measuring
window by whole samples as the closed-loop poles move.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.errors import InputError
from engine_gimbal.sim.executor import Executor
from engine_gimbal.sim.fit.free import FreeParameter
from engine_gimbal.sim.frequency.sweep import (
    SweepContext,
    SweepJob,
    channels,
    linearized,
    phasors,
    resolve,
    sweep_instances,
)
from engine_gimbal.sim.timedomain.batch import DEFAULT_ENGINE, run_instances

ORIGIN = "fit"  # the layer name of the fitted values in a setup's parameter set


class FitFailed(RuntimeError):
    """The model went unstable or non-finite at a point the estimate asked for (exit 1, never a result)."""


@dataclass(frozen=True)
class ModelFamily:
    """The setup with the free parameters left open: model and config paths, preset, the `--set` values
    below the fitted ones, the free parameters, and the data's channel, frequencies (rad/s) and command
    amplitude (deg)."""

    model: str | None
    config: str | None
    preset: str | None
    sets: tuple[Setting, ...]
    free: tuple[FreeParameter, ...]
    channel: str
    omega_rad_s: tuple[float, ...]
    amplitude_deg: float
    engine: str = DEFAULT_ENGINE
    workers: int | None = None
    executor: Executor | None = None

    @property
    def start(self) -> np.ndarray:
        return np.array([f.start for f in self.free])

    def settings(self, point) -> tuple[Setting, ...]:
        """The `--set` values, then the free parameters at `point` (SI, in the order of `free`)."""
        return self.sets + tuple(Setting(f.name, float(v), ORIGIN) for f, v in zip(self.free, point))

    def context(self, point, settle_s: float | None = None) -> SweepContext:
        """The sweep of the data's grid at `point` (no current-injection twin), its settling time `settle_s`
        (s; None: the sweep's own rule)."""
        job = SweepJob(self.model, self.config, self.preset, self.omega_rad_s, self.amplitude_deg, direct=False,
                       sets=self.settings(point))
        ctx = resolve(job)
        return ctx if settle_s is None else replace(ctx, settle_s=float(settle_s))

    def linearized(self, points) -> np.ndarray:
        """(points, frequencies) complex responses of the balanced loop."""
        return np.array([linearized(self.context(p), (self.channel,))[self.channel] for p in np.atleast_2d(points)])

    def simulated(self, points, settle_s: float, progress: Callable[[float], None] | None = None) -> np.ndarray:
        """(points, frequencies) complex responses of the co-simulation's stepped sines, every point's every
        frequency one instance of one batch; FitFailed if an instance goes unstable."""
        points = np.atleast_2d(points)
        contexts = [self.context(p, settle_s) for p in points]
        instances = [sweep_instances(ctx) for ctx in contexts]
        flat = [i for group in instances for i in group]
        runs = run_instances(flat, contexts[0].control_period, self.engine, self.executor, progress, self.workers)
        out, at = [], 0
        for point, ctx, group in zip(points, contexts, instances):
            mine = runs[at:at + len(group)]
            at += len(group)
            fatal = [(j, f) for j, run in enumerate(mine) for f in run.faults if f.fatal]
            if fatal:
                j, fault = fatal[0]
                where = ", ".join(f"{f.name} = {v:.6g}" for f, v in zip(self.free, point))
                raise FitFailed(f"the model at {where} failed at {ctx.instance_omega[j]:g} rad/s: {fault.reason}")
            response = channels(phasors(ctx, mine))[self.channel]
            if not np.all(np.isfinite(response)):
                raise FitFailed(f"the simulated response is not finite at {response.tolist()}")
            out.append(response)
        return np.array(out)


def check_family(family: ModelFamily) -> SweepContext:
    """Resolve the family at its start (bad options fail here, before any work): the start's sweep."""
    if not family.free:
        raise InputError("--free: expected at least one parameter to fit, got none")
    return family.context(family.start)
