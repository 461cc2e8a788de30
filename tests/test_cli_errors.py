"""Bad input: one clear error line, exit code 2, no traceback, no output file.

The checks run `gimbal` in-process (tests/cli_runner.py: the same `main`, output captured at the
file-descriptor level); two run it as a real process: the interrupt (a real SIGINT) and one bad input
through `python -m engine_gimbal.sim.cli` (start-up itself must print nothing)."""

import os
import shutil
import subprocess
import sys

import pytest
from cli_runner import REPO, assert_bad_input, gimbal_subprocess
from cli_runner import run_gimbal as gimbal

DEFAULT_CONFIG = (REPO / "configs" / "default.toml").read_text()
MODEL = (REPO / "models" / "engine_gimbal.xml").read_text()


def _model(tmp_path, name, text):
    """An edited model in tmp_path, beside a copy of its meshes (the MJCF's meshdir is assets/)."""
    shutil.copytree(REPO / "models" / "assets", tmp_path / "assets", dirs_exist_ok=True)
    p = tmp_path / name
    p.write_text(text)
    return p


def _config(tmp_path, old, new):
    assert old in DEFAULT_CONFIG
    p = tmp_path / "bad.toml"
    p.write_text(DEFAULT_CONFIG.replace(old, new, 1))
    return p


def test_unknown_config_key(tmp_path):
    p = _config(tmp_path, "[hydraulics]\n", "[hydraulics]\nbulk_modulus_gpa = 1.0\n")
    assert_bad_input(gimbal("linearize", "--config", p), "unknown key", "bulk_modulus_gpa")


def test_non_positive_bulk_modulus(tmp_path):
    p = _config(tmp_path, "bulk_modulus_pa = 1.0e9", "bulk_modulus_pa = -1.0e9")
    assert_bad_input(gimbal("linearize", "--config", p), "bulk_modulus_pa = -1e+09 Pa", "outside its sense range")


def test_non_positive_piston_area(tmp_path):
    p = _config(tmp_path, "piston_area_m2 = 4.398e-3", "piston_area_m2 = 0.0")
    assert_bad_input(gimbal("linearize", "--config", p), "piston_area_m2 = 0 m^2", "outside its sense range")


def test_malformed_config(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[simulation\nphysics_step_s = 1e-4\n")
    assert_bad_input(gimbal("linearize", "--config", p), "valid TOML")


def test_control_period_not_whole_number_of_steps(tmp_path):
    p = _config(tmp_path, "physics_step_s = 1.0e-4", "physics_step_s = 3.0e-4")
    assert_bad_input(gimbal("linearize", "--config", p), "whole number of physics steps")


def test_missing_config(tmp_path):
    assert_bad_input(gimbal("linearize", "--config", tmp_path / "nope.toml"), "no such file")


def test_missing_model(tmp_path):
    assert_bad_input(gimbal("linearize", "--model", tmp_path / "nope.xml"), "expected an MJCF file", "no such file")


def test_malformed_model(tmp_path):
    p = _model(tmp_path, "broken.xml", MODEL.replace("</worldbody>", "", 1))
    assert_bad_input(gimbal("linearize", "--model", p), "expected valid MJCF")


@pytest.mark.parametrize("old, new, what", [
    ('name="rod_slide"', 'name="rod_joint"', "rod_slide"),
    ('<spatial name="rod_end"', '<spatial name="rod_link"', "rod_end"),
    ('<motor name="piston"', '<motor name="ram"', "piston"),
    ('<numeric name="arm_m"', '<numeric name="arm"', "arm_m"),
    ('<numeric name="hydraulics_dead_volume_m3"', '<numeric name="dead_volume"', "hydraulics_dead_volume_m3"),
])
def test_model_missing_required_element(tmp_path, old, new, what):
    assert old in MODEL
    p = _model(tmp_path, "renamed.xml", MODEL.replace(old, new, 1))
    assert_bad_input(gimbal("linearize", "--model", p), what)


def test_unknown_option():
    assert_bad_input(gimbal("linearize", "--frobnicate"), "unrecognized arguments")


def test_linearize_json_keys():
    import json

    r = gimbal("linearize", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("structural_poles", "structural_zeros", "composite_poles", "real_poles",
                "total_inertia_kg_m2", "arm_m", "hydraulic_natural_frequency_rad_s"):
        assert key in out
    for key in ("structural_poles", "structural_zeros", "composite_poles", "real_poles"):
        w = [m["omega_rad_s"] for m in out[key]]
        assert w == sorted(w) and all(0 <= x <= 400 for x in w)


@pytest.mark.parametrize("args, what", [
    (("--controller", "nope"), "nope"),
    (("--frequencies", "0,10"), "> 0 rad/s"),
    (("--frequencies", "10,5000"), "Nyquist"),
    (("--frequencies", "10,abc"), "comma-separated"),
    (("--amplitude-deg", "12", "--frequencies", "10,20"), "half-stroke"),
])
def test_sweep_bad_input(tmp_path, args, what):
    out = tmp_path / "run"
    assert_bad_input(gimbal("sweep", *args, "--out", out), what)
    assert not out.exists()  # nothing half-written


def test_notch_with_non_positive_damping(tmp_path):
    p = _config(tmp_path, "zeta_n = 0.03", "zeta_n = -0.03")
    assert_bad_input(gimbal("sweep", "--config", p, "--frequencies", "10,20", "--out", tmp_path / "r"), "zeta_n")


def test_notch_with_non_positive_frequency(tmp_path):
    p = _config(tmp_path, "omega_n_rad_s = 67.0", "omega_n_rad_s = 0.0")
    assert_bad_input(gimbal("sweep", "--config", p, "--frequencies", "10,20", "--out", tmp_path / "r"), "omega_n")


def test_compare_missing_columns(tmp_path):
    bad = tmp_path / "m.csv"
    bad.write_text("omega_rad_s,gain\n10,0\n20,0\n")  # synthetic
    assert_bad_input(gimbal("compare", "--measured", bad, "--simulated", bad), "amplitude_db")


def _read_until(fd: int, done, timeout_s: float) -> str:
    """Read the pseudo-terminal `fd` until done(text so far) or end of file; fail after timeout_s."""
    import select
    import time

    text, deadline = "", time.monotonic() + timeout_s
    while not done(text):
        left = deadline - time.monotonic()
        assert left > 0, f"timed out after {timeout_s} s; read so far: {text!r}"
        if not select.select([fd], [], [], left)[0]:
            continue
        try:
            chunk = os.read(fd, 4096)
        except OSError:  # EIO: every writer has closed the terminal (the child exited)
            break
        if not chunk:
            break
        text += chunk.decode(errors="replace")
    return text


def test_interrupted_sweep_leaves_no_half_written_output(tmp_path):
    """Ctrl-C during the simulation: exit code 130, "interrupted", no traceback, and neither the run
    folder nor its .partial stage.

    Readiness, not a fixed sleep: the child's stderr is a pseudo-terminal, so `gimbal sweep` draws its
    progress bar (sim.cli.options.progress_bar draws only on a terminal).  The first bar is drawn from
    inside the running simulation (after 200 control cycles of the first batch, the 2 rad/s instance, which
    has 18.9 s simulated ahead of it), so when it appears the child is past start-up and inside `main`'s
    handler; SIGINT is sent then."""
    import pty
    import signal

    out = tmp_path / "run"
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "engine_gimbal.sim.cli", "sweep", "--frequencies", "2,20",
                             "--out", str(out)], cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=slave)
    os.close(slave)  # the child holds the only writer: end of file when it exits
    try:
        err = _read_until(master, lambda text: "sweep [" in text, timeout_s=120)
        assert "sweep [" in err, (proc.wait(timeout=60), err)  # the bar, not an early exit
        proc.send_signal(signal.SIGINT)
        err += _read_until(master, lambda text: False, timeout_s=60)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        os.close(master)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not (out / "frequency_response.csv").exists() and not (out / "run.json").exists()
    assert list(tmp_path.iterdir()) == []  # no run folder, no .run.*.partial stage


@pytest.mark.slow  # interpreter start-up; the in-process checks above hold the contract itself
def test_bad_input_from_a_real_process(tmp_path):
    """The same contract through `python -m engine_gimbal.sim.cli`: exit code 2 reaches the shell and
    start-up adds nothing to the one line (no import-time warning)."""
    assert_bad_input(gimbal_subprocess("linearize", "--model", "missing.xml", cwd=tmp_path), "no such file")
    assert list(tmp_path.iterdir()) == []


FIT_TABLE = "omega_rad_s,amplitude_db,phase_deg\n10,-0.1,-25\n40,-1.3,-110\n100,-22,-240\n"  # 3 frequencies
FIT_FREE = "hydraulics.bulk_modulus_pa,hydraulics.spool_bandwidth_rad_s"


@pytest.mark.parametrize("args, what", [
    (("--free", "hydraulics.bulk_modulus"), ("expected a registered name", "did you mean hydraulics.bulk_modulus_pa")),
    (("--free", FIT_FREE + ",control.delay_s"), ("3 free parameters need at least 4 fit frequencies", "got 3")),
    (("--free", FIT_FREE, "--holdout", "40"), ("need at least 3 fit frequencies", "got 2 (3 measured, 1 held out)")),
    (("--free", "hydraulics.bulk_modulus_pa=1e8:2e9"), ("inside its plausible range 4e+08 .. 1.8e+09",)),
    (("--free", "control.delay_s", "--holdout", "50"), ("--holdout: expected frequencies of the data",)),
    (("--free", "control.delay_s", "--noise-db", "0.3"), ("--noise-db and --noise-deg: expected both",)),
    (("--free", "hydraulics.spool_order"), ("integer parameter",)),
])
def test_fit_bad_input(tmp_path, args, what):
    """gimbal fit refuses, before any work: an unknown name, too few fit frequencies for the free
    parameters (also after the held-out ones), a bound outside the plausible range, a held-out frequency
    the data do not have, half a noise level, an integer parameter; nothing is written."""
    table = tmp_path / "rig.csv"
    table.write_text(FIT_TABLE)
    out = tmp_path / "fit"
    assert_bad_input(gimbal("fit", "--measured", table, "--amplitude-deg", "0.1", "--out", out, *args), *what)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rig.csv"]


def test_fit_needs_the_amplitude_of_a_plain_table(tmp_path):
    table = tmp_path / "rig.csv"
    table.write_text(FIT_TABLE)
    assert_bad_input(gimbal("fit", "--measured", table, "--free", "control.delay_s"), "expected --amplitude-deg")


# One bad-input case for every subcommand (a new subcommand without one fails the coverage test)
EVERY_SUBCOMMAND = {
    "linearize": (("linearize", "--model", "missing.xml"), "no such file"),
    "calibrate": (("calibrate", "--order", "5"), "invalid choice"),
    "sweep": (("sweep", "--amplitude-deg", "-1", "--frequencies", "10"), "amplitude"),
    "simulate": (("simulate", "--scenario", "step", "--duration-s", "0"), "duration"),
    "compare": (("compare", "--measured", "missing.csv", "--simulated", "missing.csv"), "missing.csv"),
    "identify": (("identify", "--data", "missing.csv"), "missing.csv"),
    "report": (("report", "missing-run-folder"), "missing-run-folder"),
    "parameters": (("parameters", "--match", "hydraulic.bulk*"), "matches none"),
    "sizing": (("sizing", "missing-run-folder"), "missing-run-folder"),
    "margins": (("margins", "--amplitude-deg", "-1"), "--amplitude-deg"),
    "check": (("check", "--spec", "missing.toml", "missing-run-folder"), "missing.toml"),
    "export": (("export", "--rod-position-m", "5"), "stroke"),
    "frf": (("frf", "--timeseries", "missing.csv"), "missing.csv"),
    "fit": (("fit", "--measured", "missing.csv", "--free", "control.delay_s"), "missing.csv"),
    "robust": (("robust", "--tolerances", "missing.toml"), "missing.toml"),
    "tune": (("tune", "--spec", "missing.toml"), "missing.toml"),
}


def _subcommands() -> set:
    import argparse

    from engine_gimbal.sim.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_every_subcommand_has_a_bad_input_case():
    assert set(_subcommands()) == set(EVERY_SUBCOMMAND)


@pytest.mark.parametrize("name", sorted(EVERY_SUBCOMMAND))
def test_every_subcommand_rejects_bad_input(tmp_path, name):
    args, what = EVERY_SUBCOMMAND[name]
    assert_bad_input(gimbal(*args, cwd=tmp_path), what)  # in an empty folder: "missing.*" do not exist
    assert list(tmp_path.iterdir()) == []  # and nothing was written


def test_every_option_states_its_default():
    """`gimbal <cmd> --help`: every option that takes a value is required or says its default."""
    import argparse

    missing = []
    for name, parser in _subcommands().items():
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction) or action.nargs == 0 or action.required:
                continue
            if not action.option_strings:  # positional
                continue
            if "default" not in (action.help or ""):
                missing.append(f"{name} {action.option_strings[0]}")
    assert not missing, missing


@pytest.mark.parametrize("name", sorted(EVERY_SUBCOMMAND))
def test_help_exits_zero(name):
    r = gimbal(name, "--help")
    assert r.returncode == 0 and "usage: gimbal " + name in r.stdout


@pytest.mark.parametrize("command", [("sweep", "--frequencies", "10"), ("simulate", "--scenario", "step")])
def test_out_that_cannot_be_made(tmp_path, command):
    """--out under a file is refused before any work: one line, exit 2."""
    (tmp_path / "blocker").write_text("a file")
    assert_bad_input(gimbal(*command, "--out", tmp_path / "blocker" / "run"), "--out", "is a file")
