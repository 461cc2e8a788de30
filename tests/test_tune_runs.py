"""gimbal tune's acceptance runs, end to end through the command line: from `paper` on the nominal plant,
from a start far from Table 5, and over the example tolerances.  Each run's verification is simulated
sweeps (the compiled kernel); the tuned overlay is then loaded by `gimbal sweep` and checked by `gimbal
check`, the commands a user would run, so the pass does not rest on the tuner's own bookkeeping."""

from __future__ import annotations

import json

import pytest

from engine_gimbal import resources
from tests.cli_runner import run_gimbal

pytestmark = pytest.mark.slow  # searches of hundreds of balanced loops and simulated sweeps: minutes each

CONFIGS = resources.default_config().parent
TIGHT = CONFIGS / "specs" / "paper_actuator_tightened.toml"
PLAIN = CONFIGS / "specs" / "paper_actuator_illustrative.toml"
TOLERANCES = CONFIGS / "tolerances" / "paper_actuator.toml"
TIGHT_NAME = "paper actuator, illustrative, tightened (omega_a x 1.25^3)"
PLAIN_NAME = "paper actuator, illustrative"


def _tune(tmp_path, *extra) -> dict:
    out = tmp_path / "tune"
    r = run_gimbal("tune", "--spec", TIGHT, "--spec", PLAIN, *extra, "--out", out)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads((out / "tune.json").read_text())


def _sweep_and_check(tmp_path, overlay) -> None:
    """The user's route: a sweep with the overlay as --config passes the tightened specification."""
    run = tmp_path / "sweep"
    r = run_gimbal("sweep", "--config", overlay, "--out", run)
    assert r.returncode == 0, r.stderr[-2000:]
    check = run_gimbal("check", "--spec", TIGHT, run)
    assert check.returncode == 0, check.stdout


def test_from_paper(tmp_path):
    """Acceptance 1: the tuned preset passes the tightened specification in simulation where `paper`
    fails it, and the plain one with a larger score than `paper`'s.  (The README's example frees the
    default 13 values, 2308 evaluations in 4 minutes; here the PID and the feedforward.)"""
    doc = _tune(tmp_path, "--free", "pid,feedforward")
    start, tuned = doc["verification"]["start"]["plants"][0], doc["verification"]["tuned"]["plants"][0]
    assert not start["passed"][TIGHT_NAME] and tuned["passed"][TIGHT_NAME]
    assert tuned["passed"][PLAIN_NAME] and tuned["scores"][PLAIN_NAME] > start["scores"][PLAIN_NAME]
    assert doc["linearized"]["tuned"]["feasible"]
    _sweep_and_check(tmp_path, tmp_path / "tune" / "tuned.toml")


def test_from_far_start(tmp_path):
    """Acceptance 2: every notch frequency at 60 % of Table 5's and the feedforward off, the same bounds:
    the search (over what was moved: the notches and the feedforward) still reaches a design that passes
    in simulation.  (The README's example frees the default 13 values.)"""
    far = tmp_path / "far.toml"
    far.write_text("[control.presets.paper]\n"
                   "[[control.presets.paper.notch]]\nomega_n_rad_s = 40.2\nzeta_n = 0.03\nomega_d_rad_s = 42.0\n"
                   "zeta_d = 0.4\n"
                   "[[control.presets.paper.notch]]\nomega_n_rad_s = 81.0\nzeta_n = 0.04\nomega_d_rad_s = 81.0\n"
                   "zeta_d = 0.35\n"
                   "[control.presets.paper.feedforward]\nkind = \"velocity\"\nk_f_s = 0.0\ntau_s = 0.002\n")
    doc = _tune(tmp_path, "--config", far, "--free", "notch,feedforward")
    starts = {p["name"].split("presets.paper.")[1]: p["start"] for p in doc["parameters"]}
    assert starts["notch.0.omega_n_rad_s"] == 40.2 and starts["feedforward.k_f_s"] == 0.0
    tuned = doc["verification"]["tuned"]["plants"][0]
    assert tuned["passed"][TIGHT_NAME] and tuned["passed"][PLAIN_NAME]


def test_over_tolerances(tmp_path):
    """Acceptance 3: with the example tolerances, on the same samples, the tuned preset's simulated pass
    rate of the tightened specification is higher than `paper`'s.  (The README's example runs the default
    13 free values over 8 samples in 7 minutes; here K_p and K_f over 4, about a minute.)"""
    doc = _tune(tmp_path, "--tolerances", TOLERANCES, "--samples", "4", "--free", "pid.k_p,feedforward",
                "--polish", "100")
    rates = {k: doc["verification"][k]["pass_rate"][TIGHT_NAME] for k in ("start", "tuned")}
    assert len(doc["verification"]["tuned"]["plants"]) == 5  # the nominal and 4 samples, both designs
    assert rates["tuned"] > rates["start"], rates
