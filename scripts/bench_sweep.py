"""Benchmark: the default sweep on the compiled kernel against MuJoCo's own stepping and the numpy loop.

Prints, from one run on this machine (issue 17, item 7):
  * the default sweep's wall time (`gimbal sweep` defaults: 6th-order model, default preset, 20
    frequencies, the X_c sweep and the plant-input injection twins) on all the machine's cores and on one
    worker, resolve included (the definition the earlier figures used);
  * the instance-steps it runs (each instance only its own fit window's cycles);
  * the ratio of the 1-worker wall against plain mj_step(nstep) on one replicated model holding all the
    sweep's instances, for the same instance-steps (hydraulics and controller off);
  * the speed-up from 1 worker to all, against the best 1-worker configuration (the lane counts tried
    on the sweep's batch alone, the planner's included);
  * the speed-up over the reference path (the numpy loop), on 1 worker and on all;
  * one engine alone (the sweep's longest instance) against plain mj_step on the single-engine model;
  * the compile time: a fresh process with an empty cache folder (cold), and the start-up a fresh
    process pays with the cache filled (warm): importing numba and loading the cached kernel.
Every time is the median of --repeat runs (default 3); the machine's load average is printed before
and after, since the figures mean little on a busy machine.
Usage: python scripts/bench_sweep.py [--quick] [--repeat N] (--quick: 10, 60 and 160 rad/s, one repeat,
the planned lanes only, the reference path on 1 worker only, no cold compile: seconds, for CI).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import mujoco

from engine_gimbal.sim.executor import machine_workers
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES, SweepJob, resolve, run_sweep, sweep_instances
from engine_gimbal.sim.plant.setup import Setup
from engine_gimbal.sim.timedomain.batch import run_instances

QUICK_FREQUENCIES = (10.0, 60.0, 160.0)  # rad/s: --quick
LANES_TRIED = (2, 4, 6, 8, 10, 12, 16)
STARTUP = """
import time
t0 = time.perf_counter()
from engine_gimbal.sim.plant.setup import load_setup
from engine_gimbal.sim.timedomain.batch import instance_of, run_instances
setup = load_setup()
t1 = time.perf_counter()
run_instances([instance_of(setup, 5)], 1e-3, "compiled", workers=1)
print(time.perf_counter() - t1)
"""


def mujoco_cost_per_instance_step(setup: Setup, n_engines: int, nstep: int = 2000) -> float:
    """Seconds per engine per physics step of plain mj_step on the replicated model."""
    m = setup.replicated(n_engines).model if n_engines > 1 else setup.plant.model
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=100)  # warm up
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=nstep)
    return (time.perf_counter() - t0) / (nstep * n_engines)


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def startup_seconds(cache: str | None = None) -> float:
    """Seconds a fresh process takes from its first compiled batch's call to its result (a 5-cycle
    instance): numba's import, the kernel's compilation or its loading from `cache` (default: the cache
    this process uses, filled by now)."""
    env = dict(os.environ) if cache is None else {**os.environ, "GIMBAL_CACHE_DIR": cache}
    out = subprocess.run([sys.executable, "-c", STARTUP], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} (1 / 5 / 15 min), {machine_workers()} cores"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help=f"reduced settings for CI: {QUICK_FREQUENCIES} rad/s")
    p.add_argument("--repeat", type=int, default=None, help="runs per timing, the median is printed (default 3; 1 "
                                                            "with --quick)")
    args = p.parse_args(argv)
    freqs = QUICK_FREQUENCIES if args.quick else DEFAULT_FREQUENCIES
    repeat = args.repeat or (1 if args.quick else 3)
    cores = machine_workers()
    print(f"before: {load()}")
    job = SweepJob(None, None, None, freqs)
    ctx = resolve(job)
    h = ctx.control_period
    insts = sweep_instances(ctx)
    run_instances(insts[:1], h, "compiled", workers=1)  # the kernel loaded (its start-up is measured below)

    def sweep(workers, engine="compiled"):
        return lambda: run_sweep(resolve(job), engine=engine, workers=workers)

    result = run_sweep(ctx, workers=1)
    steps, n = result.instance_steps, len(insts)
    per_step = mujoco_cost_per_instance_step(ctx.setup, n)
    wall_1 = median_time(sweep(1), repeat)
    wall_all = median_time(sweep(cores), repeat)
    per_step = min(per_step, mujoco_cost_per_instance_step(ctx.setup, n))  # measured around the sweeps
    kind = "default sweep" if freqs == DEFAULT_FREQUENCIES else "reduced sweep"
    print(f"{kind} ({len(freqs)} frequencies, preset {ctx.setup.preset.name}, {job.amplitude_deg} deg, {n} instances): "
          f"wall {wall_all:.2f} s on {cores} workers, {wall_1:.2f} s on 1 worker (resolve included)")
    print(f"instance-steps: {steps}  ({result.simulated_time_s:.1f} s simulated)")
    print(f"1 worker: {1e6 * wall_1 / steps:.3f} us per instance-step; mj_step(nstep) on one model of {n} engines: "
          f"{1e6 * per_step:.3f} us per instance-step, {per_step * steps:.2f} s for these steps; "
          f"ratio {wall_1 / (per_step * steps):.2f} (goal <= 1.5)")

    from engine_gimbal.sim.timedomain.compiled import run_compiled
    from engine_gimbal.sim.timedomain.compiled.plan import best_lanes

    planned = best_lanes([i.cycles for i in insts])[0]
    scan = {lanes: median_time(lambda lanes=lanes: run_compiled(insts, h, lanes=lanes), repeat)
            for lanes in sorted({planned, *(x for x in LANES_TRIED if x <= n and not args.quick)})}
    best = min(scan, key=scan.get)
    batch_all = median_time(lambda: run_instances(insts, h, "compiled", workers=cores), repeat)
    print("the batch alone on 1 worker, by lanes: " + ", ".join(f"{k}: {v:.2f} s" + (" (planned)" if k == planned else "")
                                                               for k, v in scan.items()))
    print(f"the batch alone (planned lanes) against mj_step(nstep) on one model of {n} engines: ratio "
          f"{scan[planned] / (per_step * steps):.2f}; at the best lanes {scan[best] / (per_step * steps):.2f}")
    print(f"1 worker -> {cores} workers: {scan[best]:.2f} s (best, {best} lanes) -> {batch_all:.2f} s, speed-up "
          f"{scan[best] / batch_all:.2f} (goal >= 1.8)")

    ref_1 = median_time(sweep(1, "reference"), 1)
    if args.quick:
        print(f"reference path (numpy loop): {ref_1:.2f} s on 1 worker; compiled is {ref_1 / wall_1:.1f}x faster "
              f"(on {cores} worker processes: not measured with --quick)")
    else:
        ref_all = median_time(sweep(cores, "reference"), 1)
        print(f"reference path (numpy loop): {ref_1:.2f} s on 1 worker, {ref_all:.2f} s on {cores} (processes); "
              f"compiled is {ref_1 / wall_1:.1f}x faster on 1 worker, {ref_all / wall_all:.1f}x on {cores}")

    longest = max(insts, key=lambda i: i.cycles)
    engine_steps = longest.cycles * round(h / ctx.setup.plant.model.opt.timestep)
    one = median_time(lambda: run_compiled([longest], h, lanes=1), repeat) / engine_steps
    single = mujoco_cost_per_instance_step(ctx.setup, 1, nstep=engine_steps)
    print(f"one engine ({longest.cycles} cycles): {1e6 * one:.3f} us per physics step, mj_step(nstep) on the "
          f"single-engine model {1e6 * single:.3f} us: ratio {one / single:.2f} (goal <= 2)")

    if args.quick:
        print("compile: not measured with --quick (a cold compile takes seconds)")
    else:
        with tempfile.TemporaryDirectory() as cache:
            print(f"compile (fresh process, empty cache): {startup_seconds(cache):.1f} s (goal <= 15)")
    warm = statistics.median(startup_seconds() for _ in range(repeat))
    print(f"start-up with the cache filled (fresh process: numba's import, the kernel loaded): {warm:.2f} s (goal < 1)")
    print(f"after: {load()}")


if __name__ == "__main__":
    main()
