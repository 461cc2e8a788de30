"""Robustness studies (sim.robust, `gimbal robust`): the tolerance file, the designs, the estimators, the
routes against the commands they stand for, and the run folder that survives interruption.

Data here is synthetic (made by the simulator).  The slow checks (a real process killed halfway, a Dask
cluster, simulated sweeps of structural samples) are in tests/test_robust_runs.py."""

import math

import numpy as np
import pytest
from cli_runner import REPO, assert_bad_input
from cli_runner import run_gimbal as gimbal
from scipy import stats

from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.executor import Inline, Outcome, Threads
from engine_gimbal.sim.frequency.spec import read_spec
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES, SweepJob, linearized, resolve
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.linear.loopgain import linear_loop
from engine_gimbal.sim.linear.margins import margins
from engine_gimbal.sim.linear.statespace import plant_modes
from engine_gimbal.sim.robust import evaluate as ev
from engine_gimbal.sim.robust.design import make_design
from engine_gimbal.sim.robust.statistics import pass_probability, sobol_indices
from engine_gimbal.sim.robust.study import TABLE, ModeCounts, Study, finish_table, open_folder, read_table, run_samples
from engine_gimbal.sim.robust.tolerances import resolve_tolerances

TOLERANCES = REPO / "configs" / "tolerances" / "paper_actuator.toml"
SPEC = REPO / "configs" / "specs" / "paper_actuator_illustrative.toml"
NOMINAL = {"hydraulics.bulk_modulus_pa": 1.0e9, "hydraulics.supply_pressure_pa": 24e6,
           "model.joint.nozzle_mount.stiffness": 5.95586e6, "hydraulics.spool_order": 1,
           "hydraulics.rated_flow_m3_s": 1.667e-3}


def _file(tmp_path, body: str, name="t.toml"):
    p = tmp_path / name
    p.write_text('[tolerances]\nname = "test"\n' + body)
    return p


# ---- the tolerance file ------------------------------------------------------------------------------

def test_distributions_are_truncated_inverse_cdfs(tmp_path):
    """Each law's value at u is the truncated distribution's quantile (scipy.stats as the independent
    reference), and every value lies in the truncation: the plausible range, or min .. max."""
    p = _file(tmp_path, """
[[parameter]]
name = "hydraulics.bulk_modulus_pa"
distribution = "lognormal"
sigma_log = 0.5
reason = "r"
[[parameter]]
name = "hydraulics.supply_pressure_pa"
distribution = "normal"
sd = 4.0e6
reason = "r"
[[parameter]]
name = "model.joint.nozzle_mount.stiffness"
distribution = "uniform"
relative = 0.5
min = 4.0e6
max = 8.0e6
reason = "r"
""")
    tol = resolve_tolerances(p, NOMINAL)
    u = np.linspace(0.01, 0.99, 9)
    beta, supply, mount = tol.parameters
    lo, hi = 4e8, 1.8e9  # the registry's plausible range of the bulk modulus
    ref = stats.truncnorm((np.log(lo) - np.log(1e9)) / 0.5, (np.log(hi) - np.log(1e9)) / 0.5, np.log(1e9), 0.5)
    assert beta.value(u) == pytest.approx(np.exp(ref.ppf(u)), rel=1e-9)
    ref = stats.truncnorm((1e7 - 24e6) / 4e6, (3.5e7 - 24e6) / 4e6, 24e6, 4e6)
    assert supply.value(u) == pytest.approx(ref.ppf(u), rel=1e-9)
    # uniform 2.98e6 .. 8.93e6 truncated to 4e6 .. 8e6 by the file: uniform on the intersection
    assert mount.value(u) == pytest.approx(4e6 + u * 4e6, rel=1e-12)
    # its default corners, the -+ 2 sigma quantiles (0.37 and 2.7 GPa), held inside the truncation
    assert beta.corners == pytest.approx(np.clip(np.exp(np.log(1e9) + 0.5 * np.array([-2.0, 2.0])), lo, hi))
    assert supply.corners == pytest.approx(24e6 + 4e6 * np.array([-2.0, 2.0]))


@pytest.mark.parametrize("body, what", [
    ('name = "hydraulics.bulk_modulus_pa"\ndistribution = "normal"\nsd = 1e8\n', "reason"),
    ('name = "hydraulics.bulk_modulus_pa"\ndistribution = "gamma"\nreason = "r"\n', "distribution one of"),
    ('name = "hydraulics.bulk_modulus"\ndistribution = "normal"\nsd = 1e8\nreason = "r"\n', "registered name"),
    ('name = "hydraulics.bulk_modulus_pa"\ndistribution = "normal"\nsigma = 1e8\nreason = "r"\n', "unknown key 'sigma'"),
    ('name = "model.joint.nozzle_mount.stiffness"\ndistribution = "uniform"\nrelative = 0.1\nreason = "r"\n',
     "expected min and max"),
    ('name = "hydraulics.spool_order"\ndistribution = "uniform"\nlow = 1\nhigh = 2\nreason = "r"\n', "integer"),
    ('name = "hydraulics.bulk_modulus_pa"\ndistribution = "normal"\nmean = 1e11\nsd = 1e8\nreason = "r"\n',
     "keeps none"),
    ('name = "hydraulics.bulk_modulus_pa"\ndistribution = "corners"\nvalues = [1e9, 5e9]\nreason = "r"\n',
     "within the truncation"),
])
def test_a_bad_tolerance_is_refused_with_what_was_expected(tmp_path, body, what):
    with pytest.raises(Exception) as exc:
        resolve_tolerances(_file(tmp_path, "[[parameter]]\n" + body), NOMINAL)
    assert what in str(exc.value) and type(exc.value).__name__ in ("InputError", "ConfigError")


def test_the_example_file_has_a_reason_for_every_spread():
    from engine_gimbal.sim.plant.setup import load_setup

    tol = resolve_tolerances(TOLERANCES, load_setup().parameters.values)
    assert len(tol.parameters) >= 8 and all(len(t.reason) > 30 for t in tol.parameters)
    kinds = {t.name.split(".")[0] for t in tol.parameters}
    assert {"hydraulics", "model"} <= kinds


# ---- designs -----------------------------------------------------------------------------------------

def _tolerances(tmp_path, d=3):
    names = ("hydraulics.bulk_modulus_pa", "hydraulics.supply_pressure_pa", "hydraulics.rated_flow_m3_s")[:d]
    body = "".join(f'[[parameter]]\nname = "{n}"\ndistribution = "uniform"\nrelative = 0.1\nreason = "r"\n'
                   for n in names)
    return resolve_tolerances(_file(tmp_path, body), NOMINAL)


def test_designs_are_deterministic_and_replicates_independent(tmp_path):
    tol = _tolerances(tmp_path)
    a, b = make_design(tol, "qmc", 32, 4, 7), make_design(tol, "qmc", 32, 4, 7)
    assert np.array_equal(a.values, b.values) and a.role[0] == "nominal" and len(a) == 33
    assert a.values[0] == pytest.approx([t.nominal for t in tol.parameters])
    reps = [a.values[a.replicate == r] for r in range(4)]
    assert not any(np.allclose(reps[0], r) for r in reps[1:])  # each replicate its own scrambling
    assert not np.array_equal(make_design(tol, "qmc", 32, 4, 8).values, a.values)


def test_saltelli_rows_take_one_column_from_b(tmp_path):
    tol = _tolerances(tmp_path)
    s = make_design(tol, "saltelli", 8, 2, 1)
    role = np.array(s.role)
    assert len(s) == 1 + 8 * (3 + 2)
    for r in range(2):
        a, b = (s.values[(role == k) & (s.replicate == r)] for k in ("A", "B"))
        for i in range(3):
            ab = s.values[(role == f"AB{i}") & (s.replicate == r)]
            expect = a.copy()
            expect[:, i] = b[:, i]
            assert np.array_equal(ab, expect)


def test_corners_are_the_full_factorial(tmp_path):
    tol = _tolerances(tmp_path, 2)
    c = make_design(tol, "corners", None, 8, 0)
    assert len(c) == 1 + 4 and len({tuple(v) for v in c.values[1:]}) == 4


# ---- estimators --------------------------------------------------------------------------------------

def test_sobol_indices_of_the_ishigami_function():
    """Saltelli's estimators on Ishigami (a = 7, b = 0.1, x uniform on [-pi, pi]^3), whose indices are
    known in closed form: S = 0.314, 0.442, 0; ST = 0.558, 0.442, 0.244.  4096 base rows; 0.04 is several
    standard errors of the estimators at that size."""
    rng = np.random.default_rng(3)
    n = 4096
    a, b = rng.uniform(-np.pi, np.pi, (2, n, 3))

    def f(x):
        return np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])

    ab = []
    for i in range(3):
        m = a.copy()
        m[:, i] = b[:, i]
        ab.append(f(m))
    out = sobol_indices(f(a), f(b), np.array(ab), ("x1", "x2", "x3"))
    assert [r["first"] for r in out] == pytest.approx([0.314, 0.442, 0.0], abs=0.04)
    assert [r["total"] for r in out] == pytest.approx([0.558, 0.442, 0.244], abs=0.04)
    assert all(r["total_low"] <= r["total"] <= r["total_high"] for r in out)


def test_pass_probability_interval_covers_the_truth():
    """P(u1 < 0.3) = 0.3 from 8 scrambled replicates of 32 points, for 40 seeds: the 95 % interval covers
    0.3 in at least 34 of them (binomial: 95 % of 40 is 38, and 34 or fewer happens with probability
    below 1 %)."""
    from scipy.stats import qmc

    covered = 0
    for seed in range(40):
        u = np.vstack([qmc.Sobol(2, scramble=True, seed=np.random.default_rng([seed, r])).random(32)
                       for r in range(8)])
        p = pass_probability((u[:, 0] < 0.3).astype(float), np.repeat(np.arange(8), 32))
        covered += p["low"] <= 0.3 <= p["high"]
    assert covered >= 34


def test_no_failure_is_not_certainty():
    """All 64 samples pass in every replicate: the replicates' spread is 0, but the interval still says
    how rare a failure could be (Clopper-Pearson: 1 - 0.0560 for 0 in 64)."""
    p = pass_probability(np.ones(64), np.repeat(np.arange(8), 8))
    assert p["estimate"] == 1.0 and p["high"] == 1.0
    assert p["low"] == pytest.approx(1 - 0.0560, abs=2e-4)


# ---- the routes --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def spec():
    return read_spec(SPEC)


def test_linear_route_is_gimbal_margins_small_signal_loop(spec):
    """Its margins equal linear.margins on the small-signal linear loop (`gimbal margins`' default) of the
    same linearization: the crossings are solved exactly on either grid (1e-6 relative)."""
    base = ev.StudyBase(None, None, "paper", (), DEFAULT_FREQUENCIES, 0.5, spec)
    e = ev.evaluate(base, "linear", ())
    setup = base.setup()
    ss = linear_plant(setup.plant, setup.hydraulics).small_signal
    loop = linear_loop(ss, setup.preset, setup.current_per_metre, setup.config.simulation.control_period,
                       setup.config.control_delay)
    modes = tuple((m.omega_rad_s, m.zeta) for m in plant_modes(ss).composite_poles)
    lm = margins(loop, modes).loops[0]
    assert e.error is None
    assert e.figures["gain_margin_db"] == pytest.approx(lm.gain_margin.margin, rel=1e-6)
    assert e.figures["phase_margin_deg"] == pytest.approx(lm.phase_margin.margin, rel=1e-6)
    assert e.figures["modulus_margin"] == pytest.approx(lm.modulus_margin, rel=1e-6)
    assert e.figures["mode_margin_db"] == pytest.approx(min(g.margin_db for g in lm.mode_gains), rel=1e-6)


def test_balanced_route_is_the_sweeps_linearized_twin(spec):
    grid = (2.0, 40.0, 160.0)
    base = ev.StudyBase(None, None, "paper", (), grid, 0.5, spec)
    e = ev.evaluate(base, "balanced", ())
    twin = linearized(resolve(SweepJob(None, None, "paper", grid)))["x_l1"]
    assert e.error is None and np.allclose(e.response, twin, rtol=1e-12, atol=0)


def test_simulated_route_is_the_sweep(spec):
    """One sample's simulated route gives the sweep's own simulated channel (the same instances, run in
    one kernel batch with another sample's)."""
    from engine_gimbal.sim.frequency.sweep import run_sweep

    grid = (10.0, 160.0)
    base = ev.StudyBase(None, None, "uncompensated", (), grid, 0.5)
    other = (Setting("hydraulics.bulk_modulus_pa", 1.3e9, "t"),)
    out = dict(ev.simulate_samples(base, [(0, ()), (1, other)]))
    sweep = run_sweep(resolve(SweepJob(None, None, "uncompensated", grid)), workers=1)
    assert out[0].error is None and out[1].error is None
    assert np.array_equal(out[0].response, sweep.responses["x_l1"])
    assert not np.allclose(out[1].response, out[0].response, rtol=1e-3)  # the other sample is another plant


def test_a_sample_reaches_its_linearization():
    """A sample's mount stiffness moves the composite modes the way a linearization of that model does."""
    base = ev.StudyBase(None, None, "uncompensated", (), (10.0, 60.0), 0.1)
    s = (Setting("model.joint.nozzle_mount.stiffness", 5.0e6, "t"),)
    e = ev.evaluate(base, "linear", s)
    setup = base.setup(s)
    direct = plant_modes(linear_plant(setup.plant, setup.hydraulics).small_signal).composite_poles[0].omega_rad_s
    assert e.modes.composite[0][0] == direct
    assert abs(direct - ev.evaluate(base, "linear", ()).modes.composite[0][0]) > 0.3  # it moved


def test_local_resonance_reads_the_composite_mode_off_exact_data():
    """On the linearization's own X_L1 per current (1 rad/s grid, known factors divided out) the local fit
    finds the first composite pole within 0.3 % (the remaining bias is the neighbouring modes' tails
    inside the window), so 1 % in the simulated check is the simulation's own error."""
    grid = tuple(float(w) for w in np.arange(56.0, 80.0, 1.0))
    e = ev.evaluate(ev.StudyBase(None, None, "uncompensated", (), grid, 0.1), "linear", ())
    assert e.figures["composite_1_fit_rad_s"] == pytest.approx(e.modes.composite[0][0], rel=3e-3)
    far = ev.evaluate(ev.StudyBase(None, None, "uncompensated", (), (10.0, 60.0, 160.0), 0.1), "linear", ())
    assert math.isnan(far.figures["composite_1_fit_rad_s"])  # too few points near the mode: no reading


# ---- the executor's stream ---------------------------------------------------------------------------

class _Job:
    def __init__(self, k):
        self.k = k

    def __call__(self, report):
        if self.k == 1:
            raise ValueError("sample one broke")
        return self.k * 10


@pytest.mark.parametrize("executor", [Inline(), Threads(2)], ids=["inline", "threads"])
def test_stream_yields_every_outcome_and_a_failure_does_not_stop_it(executor):
    got = sorted(executor.stream([_Job(k) for k in range(4)]), key=lambda o: o.index)
    assert [o.result for o in got] == [0, None, 20, 30]
    assert isinstance(got[1].error, ValueError) and all(o.error is None for o in got if o.index != 1)
    assert all(isinstance(o, Outcome) for o in got)


# ---- the run folder ----------------------------------------------------------------------------------

def _study(tmp_path, samples=8):
    base = ev.StudyBase(None, None, "paper", (), (10.0, 60.0, 160.0), 0.5, read_spec(SPEC))
    setup = base.setup()
    tol = resolve_tolerances(TOLERANCES, setup.parameters.values)
    design = make_design(tol, "qmc", samples, 2, 5)
    return Study(base, tol, design, "linear", ModeCounts(3, 3, 2))


def test_an_interrupted_table_resumes_to_the_same_table(tmp_path):
    """A table cut mid-line (a kill while writing) and missing samples is completed to the very bytes of
    an uninterrupted run, and a sample that raised is a row with its error."""
    s = _study(tmp_path)
    inputs = s.inputs(str(SPEC))
    full, part = tmp_path / "full", tmp_path / "part"
    for f in (full, part):
        assert open_folder(f, inputs) is False
    rows = run_samples(s, "linear", list(range(len(s.design))), full / TABLE, Inline())
    finish_table(full / TABLE, s.columns, rows)
    lines = (full / TABLE).read_text().splitlines(keepends=True)
    (part / TABLE).write_text("".join(lines[:4]) + lines[4][: len(lines[4]) // 2])  # header, 3 rows, half a row
    assert len(read_table(part / TABLE, s.columns)) == 3
    assert open_folder(part, inputs) is True
    rows = run_samples(s, "linear", list(range(len(s.design))), part / TABLE, Inline())
    assert len(read_table(part / TABLE, s.columns)) == len(s.design)  # the log itself is whole (no glued line)
    finish_table(part / TABLE, s.columns, rows)
    assert (part / TABLE).read_bytes() == (full / TABLE).read_bytes()


def test_a_failing_sample_is_recorded_and_the_study_goes_on(tmp_path, monkeypatch):
    s = _study(tmp_path, 4)
    real = ev.evaluate_linear

    def flaky(base, sets):
        if sets and sets[0].value == s.design.values[2, 0]:
            raise RuntimeError("a sample that breaks")
        return real(base, sets)

    monkeypatch.setattr(ev, "evaluate_linear", flaky)
    open_folder(tmp_path / "f", s.inputs(None))
    rows = run_samples(s, "linear", list(range(len(s.design))), tmp_path / "f" / TABLE, Inline())
    assert rows[2]["error"] == "RuntimeError: a sample that breaks" and rows[2]["gain_margin_db"] == ""
    assert all(not rows[k]["error"] and rows[k]["gain_margin_db"] for k in rows if k != 2)


def test_another_study_in_the_folder_is_refused(tmp_path):
    s = _study(tmp_path)
    open_folder(tmp_path / "f", s.inputs(None))
    other = _study(tmp_path, 4)
    with pytest.raises(Exception, match="holding another"):
        open_folder(tmp_path / "f", other.inputs(None))


# ---- the command line --------------------------------------------------------------------------------

def test_gimbal_robust_writes_its_folder(tmp_path):
    """A linear study with its worst sample verified by simulation, and its recording."""
    r = gimbal("robust", "--tolerances", TOLERANCES, "--samples", "8", "--replicates", "2", "--spec", SPEC,
               "--frequencies", "2,10,60,160", "--controller", "uncompensated", "--verify", "1", "--workers", "1",
               "--out", tmp_path / "s", "--rrd", tmp_path / "bands.rrd", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert {p.name for p in (tmp_path / "s").iterdir()} == {"study.json", "samples.csv", "summary.json", "bands.png",
                                                             "verify.csv"}
    assert "pass probability" in r.stdout and (tmp_path / "bands.rrd").stat().st_size > 1000
    import json

    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["samples"] == 9 and summary["failed"] == 0 and 0 <= summary["pass"]["estimate"] <= 1
    worst = min((k for k in range(1, 9)), key=lambda k: float(read_table(tmp_path / "s" / TABLE, _columns(tmp_path / "s"))
                                                           [k]["spec_score"]))
    assert [v["sample"] for v in summary["verify"]] == [worst] and summary["verify"][0]["spec_score_simulated"] is not None


def _columns(folder):
    import json

    return json.loads((folder / "study.json").read_text())["inputs"]["columns"]


@pytest.mark.parametrize("args, what", [
    (("--tolerances", "missing.toml"), "missing.toml"),
    (("--tolerances", TOLERANCES, "--samples", "10", "--replicates", "4"), "multiple of --replicates"),
    (("--tolerances", TOLERANCES, "--design", "corners", "--sobol"), "--sobol"),
    (("--tolerances", TOLERANCES, "--verify", "3", "--method", "simulate"), "--verify"),
    (("--tolerances", TOLERANCES, "--scheduler", "localhost"), "tcp://HOST:PORT"),
    (("--tolerances", TOLERANCES, "--frequencies", "10,5"), "--frequencies"),
])
def test_robust_bad_input(tmp_path, args, what):
    assert_bad_input(gimbal("robust", *args, "--out", tmp_path / "s", cwd=tmp_path), what)
    assert not (tmp_path / "s").exists()


def test_a_variant_entering_beside_a_running_base_lane():
    """The compiled kernel: a lane still running the base plant (its rod damping carrying the seal
    friction's implicit slope) when another sample's plant enters a freed lane.  Lanes start as the base
    model's replicas; only a variant that enters is checked against its own model (this raised before)."""
    from engine_gimbal.sim.plant.setup import load_setup
    from engine_gimbal.sim.timedomain.batch import instance_of
    from engine_gimbal.sim.timedomain.compiled import run_compiled
    from engine_gimbal.sim.timedomain.sources import gimbal_sine

    base = load_setup(None, None, "uncompensated")
    other = load_setup(None, None, "uncompensated", (Setting("model.joint.nozzle_mount.stiffness", 5.0e6, "t"),))
    arm = base.plant.arm
    sine = gimbal_sine(60.0, np.radians(0.5), arm)
    # longest first on 2 lanes: base 1000 (at rest, so the seal's friction slope is large) and base 500 start;
    # at 500 the variant enters lane 1 while lane 0 still runs the base plant
    insts = [instance_of(base, 1000), instance_of(base, 500, command=sine),
             instance_of(other, 200, command=sine), instance_of(base, 100, command=sine)]
    runs = run_compiled(insts, base.config.simulation.control_period, lanes=2)
    assert all(not any(f.fatal for f in r.faults) for r in runs)
    alone = run_compiled([insts[2]], base.config.simulation.control_period, lanes=1)[0]
    assert np.array_equal(runs[2].series["x_l1"], alone.series["x_l1"])  # the variant ran as its own plant
