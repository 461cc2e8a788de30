"""How far `gimbal fit` can be trusted: the round trip on co-simulated data (issue 22's acceptance).

Data: `paper` preset, 6th-order model, X_L1/X_c at 0.1 deg, 30 log-spaced frequencies 4-300 rad/s,
stepped-sine sweeps of the co-simulation (not the linearization) with the bulk modulus -20 %, the spool
bandwidth -15 % and a computation delay of 0.6 ms, plus normal noise of 0.3 dB / 2 deg, seeds 0-19.
The fit frees those three (bounded by their plausible ranges), starts from the model's values and
estimates the noise from its residuals.  Prints per parameter the mean and rms of the normalized errors
(estimate - truth) / sigma and the mean sigma / value; then the nominal case (data at the model's own
values, seeds 100-104, every fifth frequency held out): the rms normalized error over the parameters,
the fit residual and the held-out prediction error over the noise.
--draws-only prints, instead of fitting, what the same noise draws give through the exact linearized
estimator (the simulated Jacobian at the truth, the noise level known): the seeds' own luck, apart from
what the estimator adds (seconds).
Run: python scripts/fit_accuracy.py [--quick] [--given-noise | --draws-only]  (--quick: 12 frequencies, one seed of each
case, for CI; its numbers are not the README's.  --given-noise: the fit is told the 0.3 dB / 2 deg instead
of estimating them)
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from engine_gimbal.sim.fit.estimate import Noise
from engine_gimbal.sim.fit.free import parse_free
from engine_gimbal.sim.fit.model import ModelFamily
from engine_gimbal.sim.fit.record import held_out_ratios
from engine_gimbal.sim.fit.roundtrip import ideal_normalized, round_trip
from engine_gimbal.sim.plant.setup import load_setup

FREE = ("hydraulics.bulk_modulus_pa", "hydraulics.spool_bandwidth_rad_s", "control.delay_s")
TRUTH_FACTORS = {"hydraulics.bulk_modulus_pa": 0.8, "hydraulics.spool_bandwidth_rad_s": 0.85}
TRUTH_DELAY_S = 6e-4
AMPLITUDE_DEG, CHANNEL = 0.1, "x_l1"
NOISE = Noise(0.3, 2.0, "the data's")
SEEDS, NOMINAL_SEEDS = tuple(range(20)), tuple(range(100, 105))
HOLDOUT_EVERY = 5  # every fifth frequency, from the third, is held out in the nominal case


def grid(quick: bool) -> tuple[float, ...]:
    return tuple(float(w) for w in np.round(np.geomspace(4.0, 300.0, 12 if quick else 30), 3))


def family_of(quick: bool) -> ModelFamily:
    free = parse_free(",".join(FREE), load_setup().parameters.values)
    return ModelFamily(None, None, None, (), free, CHANNEL, grid(quick), AMPLITUDE_DEG)


def perturbed(family: ModelFamily) -> np.ndarray:
    return np.array([TRUTH_DELAY_S if f.name == "control.delay_s" else f.start * TRUTH_FACTORS[f.name]
                     for f in family.free])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="12 frequencies, one seed per case (CI; not the README's)")
    p.add_argument("--given-noise", action="store_true", help="tell the fit the noise level instead of estimating it")
    p.add_argument("--draws-only", action="store_true",
                   help="the noise draws through the exact linearized estimator instead of the fits")
    args = p.parse_args(argv)
    quick, given = args.quick, (NOISE if args.given_noise else None)
    t0 = time.perf_counter()
    family = family_of(quick)
    say = (lambda text: print(f"  {text}", file=sys.stderr))
    seeds = SEEDS[:1] if quick else SEEDS
    if args.draws_only:
        z = ideal_normalized(family, perturbed(family), NOISE, seeds)
        print(f"the noise draws of seeds {seeds[0]}-{seeds[-1]} through the exact linearized estimator (noise known):")
        for f, m, r in zip(family.free, z.mean(axis=0), np.sqrt(np.mean(z**2, axis=0))):
            print(f"| {f.name} | mean {m:+.2f} | rms {r:.2f} |")
        print(f"({time.perf_counter() - t0:.0f} s)")
        return
    trip = round_trip(family, perturbed(family), NOISE, seeds, given=given, report=say)
    what = "quick (coarse) settings, " if quick else ""
    print(f"round trip ({what}{len(family.omega_rad_s)} frequencies, {len(seeds)} seeds, bulk modulus -20 %, spool "
          f"bandwidth -15 %, delay 0.6 ms, noise 0.3 dB / 2 deg, {'given' if given else 'estimated'}):")
    print("| parameter | truth | mean (est - truth) / sigma | rms | mean sigma / value |")
    print("|---|---|---|---|---|")
    for f, t, m, r, s in zip(family.free, trip.truth, trip.mean, trip.rms, trip.relative_sigma):
        print(f"| {f.name} | {t:.6g} {f.unit} | {m:+.2f} | {r:.2f} | {100 * s:.1f} % |")
    converged = sum(r.final.converged for r in trip.results)
    print(f"converged {converged}/{len(seeds)}; warnings: "
          f"{sum(len(r.warnings) for r in trip.results)}")
    omega = np.array(family.omega_rad_s)
    held = (np.arange(len(omega)) % HOLDOUT_EVERY) == 2
    nominal_seeds = NOMINAL_SEEDS[:1] if quick else NOMINAL_SEEDS
    nominal = round_trip(family, family.start, NOISE, nominal_seeds, holdout=held, given=given, report=say)
    print(f"nominal ({int(held.sum())} of {len(omega)} frequencies held out):")
    print("| seed | rms (est - truth) / sigma over the parameters | fit residual rms, dB / deg | held-out rms over "
          "the noise (0.3 dB / 2 deg) |")
    print("|---|---|---|---|")
    for seed, z, r in zip(nominal.seeds, nominal.normalized, nominal.results):
        db, deg = r.rms(held=False)
        hd, hp = r.rms(held=True)
        print(f"| {seed} | {np.sqrt(np.mean(z**2)):.2f} | {db:.3f} / {deg:.2f} | {hd / NOISE.amplitude_db:.2f} / "
              f"{hp / NOISE.phase_deg:.2f} (over the fit's noise level: {held_out_ratios(r)[0]:.2f} / {held_out_ratios(r)[1]:.2f}) |")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
