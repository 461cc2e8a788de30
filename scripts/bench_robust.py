"""Benchmark: robustness studies by the linear and the simulated route (gimbal robust's machinery).

Prints, from one run on this machine:
  * the linear route: N_lin samples of configs/tolerances/paper_actuator.toml (each sample loaded,
    linearized -- MuJoCo and the hydraulic ODE -- its small-signal loop closed, margins solved, the
    illustrative specification checked) on the local workers: wall time and samples per second
    (acceptance: 1000 samples under 30 s);
  * the simulated route: N_sim samples, each a default-grid stepped-sine sweep (20 frequencies and their
    current-injection twins, the `paper` preset) through the compiled kernel, once on 1 worker and once on
    2: wall times, throughputs and their ratio (acceptance: 100 sweeps under 10 min on 2 workers, ratio
    >= 1.8 on an otherwise idle 2-core machine);
  * the CPU the workers actually got (their CPU seconds over the wall time) and the machine's load average
    before and after: the box is shared, and a 2-worker run that gets no more CPU than a 1-worker one
    cannot be faster.
Usage: python scripts/bench_robust.py [--linear-samples N] [--sim-samples N] [--quick]
(--quick: 16 linear samples and 2 simulated samples on 3 frequencies, for CI).
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from engine_gimbal import resources
from engine_gimbal.sim.executor import ONE_BLAS_THREAD, Processes
from engine_gimbal.sim.frequency.spec import read_spec
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.robust.design import make_design
from engine_gimbal.sim.robust.evaluate import StudyBase, modes_of
from engine_gimbal.sim.robust.study import ModeCounts, Study, run_samples
from engine_gimbal.sim.robust.tolerances import resolve_tolerances

TOLERANCES = resources.default_config().parent / "tolerances" / "paper_actuator.toml"
SPEC = resources.default_config().parent / "specs" / "paper_actuator_illustrative.toml"
QUICK_FREQUENCIES = (10.0, 60.0, 160.0)


def study(samples: int, method: str, frequencies) -> Study:
    base = StudyBase(None, None, "paper", (), tuple(frequencies), 0.5, read_spec(SPEC))
    setup = base.setup()
    tol = resolve_tolerances(TOLERANCES, setup.parameters.values)
    replicates = next((r for r in (8, 4, 2) if samples % r == 0), None)  # the design needs >= 2 (timing is the same)
    if replicates is None:
        raise SystemExit(f"bench_robust: expected an even number of samples, got {samples}")
    design = make_design(tol, "qmc", samples, replicates, 20)
    m = modes_of(linear_plant(setup.plant, setup.hydraulics).small_signal)
    return Study(base, tol, design, method, ModeCounts(len(m.composite), len(m.structural_poles),
                                                      len(m.structural_zeros)))


def timed(s: Study, method: str, workers: int) -> tuple[float, int, int, float]:
    """Wall time (s), samples, failed samples and the CPU the workers got (their CPU seconds over the wall
    time: 2 means two whole cores) of one study run from scratch on `workers` processes."""
    with tempfile.TemporaryDirectory() as tmp:
        cpu0 = _children_cpu()
        t0 = time.perf_counter()
        rows = run_samples(s, method, list(range(len(s.design))), Path(tmp) / "samples.csv",
                           Processes(workers, env=ONE_BLAS_THREAD))
        wall = time.perf_counter() - t0
    return wall, len(rows), sum(1 for r in rows.values() if r["error"]), (_children_cpu() - cpu0) / wall


def _children_cpu() -> float:
    """CPU seconds (user + system) of this process's finished children (the pool's workers, once joined)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--linear-samples", type=int, default=1000, help="linear samples (default 1000)")
    p.add_argument("--sim-samples", type=int, default=100, help="simulated samples, default-grid sweeps; 0 skips the simulated route (default 100)")
    p.add_argument("--quick", action="store_true", help="reduced settings for CI")
    args = p.parse_args(argv)
    n_lin, n_sim, freqs = args.linear_samples, args.sim_samples, DEFAULT_FREQUENCIES
    if args.quick:
        n_lin, n_sim, freqs = 16, 2, QUICK_FREQUENCIES
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    lin = study(n_lin, "linear", DEFAULT_FREQUENCIES)
    wall, n, failed, share = timed(lin, "linear", 2)
    print(f"linear route: {n} samples (the nominal included) on 2 workers in {wall:.1f} s, {n / wall:.1f} samples/s, "
          f"{failed} failed, the workers got {share:.2f} CPUs; acceptance 1000 under 30 s: {'met' if n >= 1000 and wall < 30 else 'not shown' if n < 1000 else 'NOT met'}")
    if n_sim > 0:
        sim = study(n_sim, "simulate", freqs)
        w1, n1, f1, c1 = timed(sim, "simulate", 1)
        w2, n2, f2, c2 = timed(sim, "simulate", 2)
        t1, t2 = n1 / w1, n2 / w2
        grid = "default-grid" if freqs == DEFAULT_FREQUENCIES else f"{len(freqs)}-frequency"
        print(f"simulated route: {n1} {grid} sweeps (the nominal included) on 1 worker in {w1:.1f} s "
              f"({t1 * 60:.2f} sweeps/min, {f1} failed, {c1:.2f} CPUs), on 2 workers in {w2:.1f} s "
              f"({t2 * 60:.2f} sweeps/min, {f2} failed, {c2:.2f} CPUs); 2-worker / 1-worker throughput {t2 / t1:.2f}; 100 sweeps at the 2-worker throughput: "
              f"{100 / t2 / 60:.1f} min (acceptance: under 10 min)")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
