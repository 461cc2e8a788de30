"""Identification accuracy on the simulator's own `--dense` structural sweep: the README's table.

Synthetic data: the uncompensated 0.1 deg stepped-sine sweep (40-250 rad/s at 1 rad/s, as
tests/conftest.py's `dense_sweep`) of each committed model, with 0.3 dB / 2 deg normal noise on
amplitude / phase, seeds 0-19.  References: the linearized plant's X_L1/X_p poles, zeros and real zero
(what `gimbal linearize` prints).  Prints a markdown table: median / worst over seeds and factors of
the frequency error (relative) and the damping error (absolute) of the least squares (complex
response; amplitude only) and of the grid result alone, and how often the real zero was reported as a
real zero, with its frequency error.
Run: python scripts/identify_accuracy.py [--quick]  (--quick: the linearized response instead of the
sweep and 1 seed, a few seconds, for CI; its numbers are not the README's)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from engine_gimbal import resources
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.frequency.sweep import DENSE_FREQUENCIES, SweepJob, resolve, run_sweep, small_signal
from engine_gimbal.sim.ident.identify import identify
from engine_gimbal.sim.linear.statespace import plant_modes

AMPLITUDE_DEG = 0.1  # as tests/conftest.py: linear at every frequency with the uncompensated loop
NOISE_DB, NOISE_DEG = 0.3, 2.0
SEEDS, QUICK_SEEDS = 20, 1


def structural_data(order: int, quick: bool):
    """(omega rad/s, complex X_L1/X_p, plant modes): the dense sweep, or with quick its small-signal twin."""
    ctx = resolve(SweepJob(str(resources.model_path(order)), None, "uncompensated", DENSE_FREQUENCIES, AMPLITUDE_DEG))
    modes = plant_modes(ctx.plant)
    h = small_signal(ctx, ("structural",))["structural"] if quick else run_sweep(ctx).responses["structural"]
    return np.asarray(ctx.frequencies, dtype=float), h, modes


def noisy(omega, h, seed: int, phase: bool = True) -> FrequencyResponse:
    rng = np.random.default_rng(seed)
    amp = 20 * np.log10(np.abs(h)) + rng.normal(0.0, NOISE_DB, h.size)
    ph = np.unwrap(np.degrees(np.angle(h)), period=360.0) + rng.normal(0.0, NOISE_DEG, h.size)
    return FrequencyResponse(omega, amp, ph if phase else None)


def factor_errors(poles, zeros, modes) -> tuple[list, list] | None:
    """Relative frequency and absolute damping errors against the linearized modes; None if a factor is
    missing (not identified)."""
    ref = [(m.omega_rad_s, m.zeta) for m in modes.structural_poles + modes.structural_zeros]
    found = list(poles) + list(zeros)
    if len(poles) != len(modes.structural_poles) or len(zeros) != len(modes.structural_zeros):
        return None
    return ([abs(f[0] / r[0] - 1.0) for f, r in zip(found, ref)], [abs(f[1] - r[1]) for f, r in zip(found, ref)])


class Tally:
    """Errors of one method over the seeds."""

    def __init__(self):
        self.w, self.z, self.missing = [], [], 0

    def add(self, errs):
        if errs is None:
            self.missing += 1
        else:
            self.w += errs[0]
            self.z += errs[1]

    def cell(self) -> str:
        text = (f"{100 * np.median(self.w):.2f} % / {100 * np.max(self.w):.2f} %, "
                f"{np.median(self.z):.4f} / {np.max(self.z):.4f}")
        return text + (f" ({self.missing} seeds incomplete)" if self.missing else "")


def measure(order: int, quick: bool) -> dict:
    omega, h, modes = structural_data(order, quick)
    tallies = {k: Tally() for k in ("lsq", "grid", "amplitude")}
    real, clean = [], 0
    want = modes.structural_real_zeros[0].omega_rad_s
    for seed in range(QUICK_SEEDS if quick else SEEDS):
        both = identify(noisy(omega, h, seed), order, "both")
        tallies["lsq"].add(factor_errors(both.poles, both.zeros, modes))
        tallies["grid"].add(factor_errors(both.grid.poles, both.grid.zeros, modes))
        amp = identify(noisy(omega, h, seed, phase=False), order, "both")
        tallies["amplitude"].add(factor_errors(amp.poles, amp.zeros, modes))
        real += [abs(t.omega_rad_s / want - 1.0) for t in both.real_zeros if t.zeta > 0]
        clean += not both.problems and not both.extra_zeros and len(both.real_zeros) == 1
    n = QUICK_SEEDS if quick else SEEDS
    real_cell = (f"{len(real)}/{n} seeds, {100 * np.median(real):.1f} % / {100 * np.max(real):.1f} % "
                 f"(linearized {want:.1f} rad/s)") if real else f"0/{n} seeds"
    return {"cells": [t.cell() for t in tallies.values()], "real": real_cell, "clean": f"{clean}/{n}"}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="linearized response, 1 seed (CI; not the README's numbers)")
    quick = p.parse_args(argv).quick
    t0 = time.perf_counter()
    rows = {order: measure(order, quick) for order in (6, 4)}
    what = "linearized response (--quick)" if quick else "dense sweep"
    print(f"| {what} | least squares, complex | grid only | least squares, amplitude only | real zero reported "
          "(complex), frequency error | exactly one real zero, no other term, exit 0 |")
    print("|---|---|---|---|---|---|")
    for order, r in rows.items():
        print(f"| {order}th order | " + " | ".join(r["cells"]) + f" | {r['real']} | {r['clean']} |")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
