"""The compiled kernel against the numpy loop, its oracle: the same bits, whatever shares a batch.

Both engines run the same equations (engine_gimbal.jitable); only the orchestration -- order of
operations, zero-order hold, sampling, gates, limiter, delay queue, recording, watchdog -- is written
twice, and these tests hold the two to each other bit for bit (np.array_equal, NaN where both are NaN;
the issue allows 1e-12 of a signal's peak, the kernel gives zero).  Any change to either loop that
moves one operation shows here.
"""

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_runner import REPO
from oracle import TABLE4
from sims import H, proportional

from engine_gimbal.control import InverseModelParams, select_preset
from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.frequency.sweep import SweepJob, resolve, run_sweep, sweep_instances
from engine_gimbal.sim.plant.setup import load_setup
from engine_gimbal.sim.timedomain.batch import instance_of, run_instances
from engine_gimbal.sim.timedomain.scenarios import SCENARIOS, Scenario, run_scenario, supply_profile
from engine_gimbal.sim.timedomain.sources import current_sine, gimbal_sine, gimbal_step, rod_sine
from engine_gimbal.sim.timedomain.supply import supply_loss

PRESETS = ("paper", "three-notch", "uncompensated", "dpf")
SHORT_SWEEP = (100.0, 160.0)  # rad/s: two short instances (and their twins) per preset
SCENARIO_S = {"startup": 0.5}  # s: to the start-up ramp's end; the others 0.3 s (the pressure loss at mid-run)


def assert_same(a, b, what=""):
    """Two TimeSeries equal bit for bit: time, every signal, qpos."""
    assert np.array_equal(a.time, b.time), what
    assert a.signals.keys() == b.signals.keys(), what
    for k in a.signals:
        assert np.array_equal(a[k], b[k], equal_nan=True), (what, k, np.nanmax(np.abs(a[k] - b[k])))
    assert (a.qpos is None) == (b.qpos is None), what
    if a.qpos is not None:
        assert np.array_equal(a.qpos, b.qpos, equal_nan=True), what


def both(instances, **kw):
    """The runs of a batch on the compiled kernel and on the numpy loop."""
    return (run_instances(instances, H, "compiled", workers=1, **kw), run_instances(instances, H, "reference",
                                                                                     workers=1, **kw))


def assert_runs_same(compiled, reference):
    for k, (c, r) in enumerate(zip(compiled, reference)):
        assert_same(c.series, r.series, k)
        assert (c.steps is None) == (r.steps is None)
        if c.steps is not None:
            assert_same(c.steps, r.steps, f"{k} steps")
        assert c.faults == r.faults, k


@pytest.fixture(scope="module")
def setups():
    return {p: load_setup(preset=p) for p in PRESETS}


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_every_scenario_and_preset_is_bit_identical(setups, preset, scenario):
    sc = Scenario(scenario, SCENARIO_S.get(scenario, 0.3),
                  {"stroke-end": 10.0, "sine": 0.5, "pressure-loss": 0.5}.get(scenario, 1.0))
    a = run_scenario(setups[preset], sc, record_qpos=True, engine="compiled")
    b = run_scenario(setups[preset], sc, record_qpos=True, engine="reference")
    assert_same(a.series, b.series)
    assert a.faults == b.faults


def _short_sweep(preset, engine, **kw):
    return run_sweep(resolve(SweepJob(None, None, preset, SHORT_SWEEP, direct=True)), engine=engine, **kw)


@pytest.mark.slow  # the numpy loop on 2 x 2 instances of about 1 s each, per preset
@pytest.mark.parametrize("preset", PRESETS)
def test_a_short_sweep_of_every_preset_is_bit_identical(preset):
    a, b = _short_sweep(preset, "compiled"), _short_sweep(preset, "reference")
    for ch in a.responses:
        assert np.array_equal(a.responses[ch], b.responses[ch]), ch
    assert a.limits == b.limits and a.instance_steps == b.instance_steps and a.faults == b.faults


def _inverse_model_preset(setup):
    """paper with Eq. 26's inverse-model feedforward (several sections: Table 4's composite poles and its
    first two structural poles) and the notch on the error."""
    spec = select_preset(setup.config.control, "paper")
    ff = InverseModelParams(20.0, 180.0, tuple(TABLE4["composite_poles"]), tuple(TABLE4["structural_poles"][:2]), 1500.0)
    return dataclasses.replace(spec, name="inverse", feedforward=ff, notch_placement="error")


def _extras():
    """Instances for what the presets and scenarios leave out: fired engine with misalignment and bearing
    friction, a supply check valve through a supply loss, a second-order spool, delays of a fraction of
    a physics step and of more than two cycles, the inverse-model feedforward with the notch on the
    error, a steady hinge moment, step recording."""
    base = load_setup()
    fired = load_setup(sets=tuple(Setting(k, v, "--set") for k, v in (
        ("load.thrust_n", 1.2e6), ("load.misalignment_rad", 2e-3), ("load.offset_m", 3e-3),
        ("load.bearing_friction_coefficient", 0.05), ("load.bearing_radius_m", 0.05))))
    arm, amp = base.plant.arm, np.radians(0.5)
    hyd = base.hydraulics
    return {
        "fired": instance_of(fired, 500, command=gimbal_sine(30.0, amp, arm)),
        "check valve": instance_of(base, 500, hydraulics=dataclasses.replace(hyd, supply_check_valve=1),
                                   command=gimbal_sine(20.0, amp, arm), gimbal_torque_nm=-1e4, record_steps=True,
                                   supply=supply_loss(hyd.supply_pressure, 0.2, hyd.return_pressure, 0.05)),
        "second-order spool": instance_of(base, 400, hydraulics=dataclasses.replace(hyd, spool_order=2,
                                                                                    spool_damping=0.7),
                                          command=gimbal_step(np.radians(1.0), arm)),
        "delay 0.42 ms": instance_of(base, 400, delay_s=4.2e-4, command=gimbal_sine(50.0, amp, arm)),
        "delay 2.3 ms": instance_of(base, 400, delay_s=2.3e-3, injection=current_sine(60.0, 1e-3)),
        "inverse model": instance_of(base, 400, controller=_inverse_model_preset(base),
                                     command=gimbal_sine(15.0, amp, arm)),
        "start-up": instance_of(base, 600, supply=supply_profile(Scenario("startup", 1.0, 1.0), hyd),
                                command=rod_sine(2e-3, 12.0), record_qpos=True),
    }


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "check valve" else n
                                  for n in _extras()])  # the numpy loop's bisection of the port pressure: slow
def test_every_block_is_bit_identical(name):
    inst = _extras()[name]
    assert_runs_same(*both([inst]))


def _mixed():
    """Instances that differ in everything an instance may: hydraulic, controller, delay, thrust and
    structural (per-copy model) values, command and duration."""
    variants = [
        {},
        {"hydraulics.bulk_modulus_pa": 1.2e9, "hydraulics.coulomb_friction_n": 300.0},
        {"control.presets.paper.pid.k_p": 0.8, "control.delay_s": 4.2e-4},
        {"control.delay_s": 2.3e-3},
        {"load.thrust_n": 1.2e6, "load.misalignment_rad": 2e-3, "load.bearing_friction_coefficient": 0.05,
         "load.bearing_radius_m": 0.05},
        {"model.joint.nozzle_mount.stiffness": 4e6, "model.body.nozzle.mass": 900.0},
        {"model.body.turbopump.com_x": 0.02, "model.tendon.ducts.damping": 300.0, "hydraulics.spool_order": 2,
         "hydraulics.spool_damping": 0.7},
    ]
    setups = [load_setup(sets=tuple(Setting(k, v, "--set") for k, v in d.items())) for d in variants]
    out = []
    for k, s in enumerate(setups):
        arm = s.plant.arm
        cmd = gimbal_sine(20.0 + 5 * k, np.radians(0.5), arm) if k % 2 == 0 else gimbal_step(np.radians(1.0), arm)
        out.append(instance_of(s, 300 + 50 * k, command=cmd))
    return out


@pytest.mark.slow  # seven setups, each run alone on the numpy loop
def test_a_mixed_batch_equals_separate_runs():
    """Seven instances, each with its own hydraulic, controller, delay, thrust or structural values, in
    one compiled batch (in 7 lanes, and in 2 lanes with slot reuse, per-copy model edits and the tail
    shrinking) equal each instance run alone on the numpy loop with its own compiled model."""
    from engine_gimbal.sim.timedomain.compiled import run_compiled

    insts = _mixed()
    assert len({i.plant for i in insts}) == 4  # the structural and load values make plants of their own
    wide, narrow = run_compiled(insts, H, lanes=7), run_compiled(insts, H, lanes=2)
    for k, inst in enumerate(insts):
        (alone,) = run_instances([inst], H, "reference", workers=1)
        assert_same(wide[k].series, alone.series, k)
        assert_same(narrow[k].series, alone.series, k)


def _responses_agree(runs):
    """Every (result, index) in runs gives the same responses at its index as the first."""
    (first, k0), rest = runs[0], runs[1:]
    for result, k in rest:
        for ch in first.responses:
            assert result.responses[ch][k] == first.responses[ch][k0], ch


def test_a_frequency_alone_equals_it_in_any_sweep():
    """6.28 rad/s of `paper` alone, with a longer and a shorter one, on 1 or 2 workers: the same phasors.
    (Each instance runs its own fit window's cycles; before, a batch ran its longest instance's rounded
    duration, and where that rounded down the response depended on the batch: 1e-7 at 6.28 rad/s.)"""
    alone = resolve(SweepJob(None, None, "paper", (6.28,)))
    many = resolve(SweepJob(None, None, "paper", (4.0, 6.28, 20.0)))
    _responses_agree([(run_sweep(alone, workers=1), 0), (run_sweep(many, workers=1), 1),
                      (run_sweep(many, workers=2), 1)])


@pytest.mark.slow  # the numpy loop on 9.4 s and 6 s of simulated time
def test_a_frequency_alone_equals_it_in_a_numpy_batch():
    """The numpy loop runs 4 and 6.28 rad/s side by side in one batch (their lengths are within 2x): the
    6.28 rad/s phasors equal those of it alone, and the compiled kernel's."""
    alone = resolve(SweepJob(None, None, "paper", (6.28,)))
    pair = resolve(SweepJob(None, None, "paper", (4.0, 6.28)))
    _responses_agree([(run_sweep(alone, engine="reference"), 0), (run_sweep(pair, engine="reference", workers=1), 1),
                      (run_sweep(alone), 0)])


def test_lanes_and_workers_never_change_a_result():
    from engine_gimbal.sim.timedomain.compiled import run_compiled

    ctx = resolve(SweepJob(None, None, "uncompensated", (30.0, 60.0, 100.0, 130.0, 160.0), direct=True))
    insts = sweep_instances(ctx)
    first = run_compiled(insts, H, lanes=1)
    for lanes in (3, 10):
        for a, b in zip(first, run_compiled(insts, H, lanes=lanes)):
            assert_same(a.series, b.series, lanes)
    for a, b in zip(first, run_instances(insts, H, "compiled", workers=2)):
        assert_same(a.series, b.series, "2 workers")


def test_a_diverging_instance_fails_alike_and_alone():
    """An instance whose oil column is far too stiff for the physics step diverges: both engines report
    the same fault at the same time, its samples from that cycle on are NaN, and its batch-mates run as
    if it were not there."""
    base = load_setup()
    arm, amp = base.plant.arm, np.radians(0.5)
    good = [instance_of(base, 300, command=gimbal_sine(w, amp, arm)) for w in (40.0, 90.0)]
    bad = instance_of(base, 300, hydraulics=dataclasses.replace(base.hydraulics, bulk_modulus=4e11),
                      command=gimbal_sine(60.0, amp, arm))
    compiled, reference = both([good[0], bad, good[1]])
    assert_runs_same(compiled, reference)
    (fault,) = compiled[1].faults
    assert fault.fatal and fault.instance == 1 and 0 < fault.time_s < 0.3
    assert np.isnan(compiled[1].series["x_p"][-1, 0])
    for k, g in zip((0, 2), good):
        (alone,) = run_instances([g], H, "compiled", workers=1)
        assert_same(compiled[k].series, alone.series, k)


def test_each_instance_runs_its_own_fit_window():
    """The cycles of a sweep instance: every sample with t < settle + measure - 1e-9, and no more."""
    ctx = resolve(SweepJob(None, None, "paper", (6.28, 50.0)))
    for w in ctx.frequencies:
        n, end = ctx.cycles(float(w)), sum(ctx.window(float(w))) - 1e-9
        assert (n - 1) * H < end <= n * H + 1e-15


def test_the_command_line_does_not_import_numba():
    """numba (0.3 s) is imported when a compiled batch runs, not for `gimbal --help`."""
    code = "import sys, engine_gimbal.sim.cli; print('numba' in sys.modules, 'llvmlite' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


def test_the_cache_is_keyed_on_every_source_it_compiles(monkeypatch):
    """The compile cache's folder changes with the text of any module whose equations the kernel
    compiles (numba itself would only notice the kernel's own file) and never lies in the package."""
    from engine_gimbal.sim.timedomain.compiled import jit

    names = {p.name for p in jit.kernel_sources()}
    assert {"kernel.py", "actuator.py", "valve.py", "sos.py", "pid.py", "command.py", "sources.py", "supply.py",
            "cosim.py", "mjcf.py", "jitable.py"} <= names
    key = jit.source_key()
    original = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes", lambda self: original(self) + (b"#" if self.name == "valve.py" else b""))
    assert jit.source_key() != key
    package = Path(jit.__file__).resolve().parents[3]
    assert not jit.CACHE_FOLDER.resolve().is_relative_to(package)


PACKAGE_DIRS = {"engine_gimbal": "engine_gimbal", "engine_gimbal/hydraulics": "hydraulics",
                "engine_gimbal/control": "control", "engine_gimbal/sim": "sim", "engine_gimbal/models": "models",
                "engine_gimbal/configs": "configs"}  # pyproject's [tool.setuptools.package-dir]: installed layout
COLD_RUN = """
import os
import engine_gimbal
assert engine_gimbal.__file__.startswith(os.environ["EXPECTED_PACKAGE"]), engine_gimbal.__file__
from engine_gimbal.sim.plant.setup import load_setup
from engine_gimbal.sim.timedomain.batch import instance_of, run_instances
from engine_gimbal.sim.timedomain.compiled import jit, kernel
run_instances([instance_of(load_setup(), 5)], 1e-3, "compiled", workers=1)
try:
    open(engine_gimbal.__file__ + ".probe", "w").close()
    writable = True
except OSError:
    writable = False
s = kernel.advance.stats
print(engine_gimbal.__file__, jit.CACHE_FOLDER, writable, sum(s.cache_hits.values()), sum(s.cache_misses.values()))
"""


def _installed_copy(site: Path) -> Path:
    """The package as pip installs it (no bytecode), under `site`; returns its folder."""
    for target, source in PACKAGE_DIRS.items():
        shutil.copytree(REPO / source, site / target, dirs_exist_ok=True,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return site / "engine_gimbal"


def _tree(folder: Path) -> dict:
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*")}


def _read_only(folder: Path, writable: bool) -> None:
    for p in [folder, *folder.rglob("*")]:
        p.chmod((0o755 if p.is_dir() else 0o644) if writable else (0o555 if p.is_dir() else 0o444))


def _read_only_mount_works() -> bool:
    """root ignores file modes: then the copy is also bind-mounted read-only in a private mount namespace
    (util-linux unshare), if this machine allows it."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return False
    return subprocess.run(["unshare", "-m", "true"], capture_output=True, check=False).returncode == 0


@pytest.mark.slow  # a cold compile of the whole kernel in a fresh process (seconds), then a warm start
def test_the_cache_goes_to_the_user_cache_folder_when_the_package_is_read_only(tmp_path):
    """The package installed read-only (a copy in the installed layout, its modes read-only and, for root,
    a read-only bind mount): a compiled batch compiles into $XDG_CACHE_HOME/engine-gimbal/numba-<key>,
    writes nothing into the package, and the next process loads that cache instead of compiling."""
    site, cache = tmp_path / "site", tmp_path / "cache"
    package = _installed_copy(site)
    before = _tree(site)
    env = {k: v for k, v in os.environ.items() if k not in ("GIMBAL_CACHE_DIR", "NUMBA_CACHE_DIR")}
    env.update(PYTHONPATH=str(site), XDG_CACHE_HOME=str(cache), PYTHONDONTWRITEBYTECODE="1",
               EXPECTED_PACKAGE=str(package))
    mount = _read_only_mount_works()
    cmd = [sys.executable, "-c", COLD_RUN]
    if mount:
        cmd = ["unshare", "-m", "sh", "-c", 'mount --bind -o ro "$0" "$0" && exec "$@"', str(site), *cmd]
    _read_only(site, writable=False)
    try:
        runs = [subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
                for _ in range(2)]
    finally:
        _read_only(site, writable=True)
    for r in runs:
        assert r.returncode == 0, r.stderr
    (first, second) = (r.stdout.split() for r in runs)
    assert Path(first[1]).resolve().is_relative_to((cache / "engine-gimbal").resolve()), first
    assert first[1] == second[1]
    if mount or os.geteuid() != 0:
        assert first[2] == "False", "the package copy should have been read-only"
    assert (int(first[3]), int(first[4])) == (0, 1), "a fresh cache compiles the kernel once"
    assert (int(second[3]), int(second[4])) == (1, 0), "the second process loads the kernel from the cache"
    assert any(Path(first[1]).rglob("*.nbc")), "numba's cache files are in the user cache folder"
    assert _tree(site) == before, "nothing written into the installed package"


def test_a_python_callable_source_is_for_the_reference_engine():
    base = load_setup()
    inst = instance_of(base, 10, supply=lambda t: 2e7)
    with pytest.raises(ValueError, match="reference"):
        run_instances([inst], H, "compiled", workers=1)
    assert run_instances([inst], H, "reference", workers=1)[0].series["p_supply"][0, 0] == 2e7


@pytest.mark.slow  # spawns two worker processes (about 2 s of start-up each)
def test_the_executors_give_the_same_results():
    from engine_gimbal.sim.executor import Inline, Processes, Threads

    base = load_setup()
    insts = [instance_of(base, 200, controller=proportional(15.0), command=rod_sine(1e-3, w)) for w in (10., 20., 30.)]
    runs = {name: run_instances(insts, H, engine, executor=ex) for name, engine, ex in (
        ("inline", "compiled", Inline()), ("threads", "compiled", Threads(2)), ("processes", "reference", Processes(2)),
        ("processes compiled", "compiled", Processes(2)))}
    for name, got in runs.items():
        for a, b in zip(runs["inline"], got):
            assert_same(a.series, b.series, name)
