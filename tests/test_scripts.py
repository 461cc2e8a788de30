"""Every script in scripts/ runs on its reduced settings (--quick); figure scripts write a valid PNG.

Scripts are found by glob, so a new one is covered without editing this file; helper modules start
with '_' and are skipped, and so are the TOOLS that run the suite itself.  Figure scripts are the fig*.py ones (they take --out PNG).  Each runs in
its own temporary folder, so nothing lands in the checkout and a MuJoCo warning log would show.

The scripts run in-process as `__main__` (runpy, with their own sys.argv), which is what `python
scripts/x.py` does after start-up; one of them also runs as a real program, for the start-up itself.
"""

import contextlib
import runpy
import subprocess
import sys
from pathlib import Path

import pytest
from cli_runner import REPO, Result, captured_output

# Tools that run the test suite itself, so a test does not run them: name -> what they do.
TOOLS = {"check_quick_tier.py": "runs the quick tier (and --full the suite) under coverage"}
SCRIPTS = sorted(p for p in (REPO / "scripts").glob("*.py") if not p.name.startswith("_") and p.name not in TOOLS)
FIGURES = [p for p in SCRIPTS if p.name.startswith("fig")]
# Scripts whose --quick run takes seconds of simulation or fitting: the full suite runs them, the quick tier
# the others (fig14 keeps one sweep-based figure in it).
SLOW_SCRIPTS = {
    "fig15_structural.py": "two quick sweeps (both models)",
    "fig16_open_loop.py": "two quick sweeps (both models)",
    "fig18_compensated.py": "two quick sweeps of the paper preset (both models)",
    "bench_sweep.py": "a timed sweep with its injection twin and a MuJoCo benchmark",
    "bench_identify.py": "a timed factor search",
    "amplitude_accuracy.py": "a sweep of three frequencies at three amplitudes",
    "bench_peer.py": "a scipy solve_ivp simulation of two frequencies (seconds) and two timed sweeps",
    "fit_accuracy.py": "two co-simulated sweeps and two fits on simulated sweeps",
    "bench_robust.py": "timed studies on spawned worker processes (1 and 2) for both routes",
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
MIN_PNG_BYTES = 20_000  # a drawn figure (curves, legend, notes); empty axes at this size are ~10 kB


def _run(script: Path, *args, cwd: Path) -> Result:
    """`python SCRIPT ARGS...` in-process, in the folder `cwd`: exit code (sys.exit or 0), stdout, stderr."""
    code = 0
    with contextlib.chdir(cwd), _argv([str(script), *map(str, args)]), captured_output() as got:
        try:
            runpy.run_path(str(script), run_name="__main__")
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return Result(code, got["stdout"], got["stderr"])


@contextlib.contextmanager
def _argv(argv):
    saved, sys.argv = sys.argv, argv
    try:
        yield
    finally:
        sys.argv = saved


def test_scripts_are_found():
    assert len(FIGURES) >= 5 and len(SCRIPTS) > len(FIGURES)


def _check_quick_run(script: Path, r: Result, tmp_path: Path, out: Path) -> None:
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip(), "a script prints what it found"
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists(), "MuJoCo logged a warning"
    if script in FIGURES:
        data = out.read_bytes()
        assert data[:8] == PNG_MAGIC
        assert len(data) > MIN_PNG_BYTES
        lines = r.stdout.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"wrote {out}")
        assert sorted(p.name for p in tmp_path.iterdir()) == [out.name], "no temporary file left behind"


@pytest.mark.parametrize("script", [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW_SCRIPTS else p
                                    for p in SCRIPTS], ids=lambda p: p.name)
def test_script_runs_quick(script, tmp_path):
    out = tmp_path / f"{script.stem}.png"
    r = _run(script, "--quick", *(("--out", out) if script in FIGURES else ()), cwd=tmp_path)
    _check_quick_run(script, r, tmp_path, out)


def test_slow_scripts_and_tools_exist():
    assert set(SLOW_SCRIPTS) <= {p.name for p in SCRIPTS}  # no stale entry
    assert all((REPO / "scripts" / name).is_file() for name in TOOLS)


@pytest.mark.slow  # interpreter start-up
def test_a_figure_script_runs_as_a_program(tmp_path):
    """The cheapest figure script (no simulation) through `python scripts/fig17_notch.py`."""
    script = REPO / "scripts" / "fig17_notch.py"
    out = tmp_path / "fig17_notch.png"
    p = subprocess.run([sys.executable, str(script), "--quick", "--out", str(out)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=180, check=False)
    _check_quick_run(script, Result(p.returncode, p.stdout, p.stderr), tmp_path, out)


@pytest.mark.parametrize("script", FIGURES, ids=lambda p: p.name)
@pytest.mark.parametrize("bad, what", [("blocker/sub/fig.png", "is a file"),
                                       ("fig.txt", "expected a file name ending in .png")])
def test_figure_bad_out(script, tmp_path, bad, what):
    (tmp_path / "blocker").write_text("a file, not a folder")
    r = _run(script, "--quick", "--out", tmp_path / bad, cwd=tmp_path)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and what in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "fig.txt").exists()
