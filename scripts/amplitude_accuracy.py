"""Accuracy of the sweep's linear sources against the simulation at three amplitudes: the README's table.

The `paper` preset on the shipped model, friction as configured, x_p and x_l1 over the default 2-160
rad/s grid, swept at 0.1, 0.5 and 2 deg in one run (`gimbal sweep --amplitudes 0.1,0.5,2`).  For each
amplitude prints the worst per-frequency error in dB and in deg (with the frequency and channel where it
occurs) of the `linearized` source (harmonic balance at the sweep's amplitude), the `small_signal`
source, and the best single fixed proportional gain (frequency.accuracy: one gain for the whole curve,
minimizing the worst dB error over both channels).
Run: python scripts/amplitude_accuracy.py [--quick]  (--quick: three frequencies, a few seconds, for CI;
its numbers are not the README's)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from engine_gimbal.sim.frequency.accuracy import best_fixed_gain, worst_error
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES, SweepJob, resolve, run_sweep

AMPLITUDES_DEG = (0.1, 0.5, 2.0)
QUICK_FREQUENCIES = (10.0, 90.0, 140.0)  # rad/s: below, at and above the loop's resonances
CHANNELS = ("x_p", "x_l1")


def measure(frequencies) -> list[dict]:
    """Per amplitude: the worst errors of linearized, small_signal and the best fixed gain."""
    ctx = resolve(SweepJob(None, None, "paper", tuple(frequencies), AMPLITUDES_DEG, direct=False))
    result = run_sweep(ctx)
    if not np.all(result.ok):
        raise SystemExit(f"amplitude_accuracy: the sweep failed at {np.asarray(result.omega_rad_s)[~result.ok]} rad/s")
    setup = ctx.setup
    rows = []
    for a in AMPLITUDES_DEG:
        keep = np.isclose(result.amplitude_deg, a)
        omega = result.omega_rad_s[keep]
        sim = {ch: result.responses[ch][keep] for ch in CHANNELS}
        fixed = best_fixed_gain(ctx.plant, setup.preset, setup.current_per_metre, ctx.control_period, omega, sim,
                                setup.config.control_delay, CHANNELS)
        rows.append({"amplitude_deg": a,
                     "linearized": worst_error(omega, {ch: result.linearized[ch][keep] for ch in CHANNELS}, sim),
                     "small_signal": worst_error(omega, {ch: result.small_signal[ch][keep] for ch in CHANNELS}, sim),
                     "fixed_gain": fixed.error, "gain": fixed.gain})
    return rows


def _cell(e) -> str:
    return (f"{e.db:.2f} dB ({e.db_channel}, {e.db_omega_rad_s:g} rad/s) / "
            f"{e.deg:.2f} deg ({e.deg_channel}, {e.deg_omega_rad_s:g} rad/s)")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="three frequencies (CI; not the README's numbers)")
    quick = p.parse_args(argv).quick
    t0 = time.perf_counter()
    rows = measure(QUICK_FREQUENCIES if quick else DEFAULT_FREQUENCIES)
    print("| amplitude | linearized | small_signal | best fixed gain |")
    print("|---|---|---|---|")
    for r in rows:
        print(f"| {r['amplitude_deg']:g} deg | {_cell(r['linearized'])} | {_cell(r['small_signal'])} | "
              f"{_cell(r['fixed_gain'])}, K = {r['gain']:.3f} |")
    print(f"({'--quick: ' if quick else ''}{time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
