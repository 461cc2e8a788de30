"""Stability margins (sim/linear/margins.py) against python-control, on analytic loops, on the
linearized rod loop, and read off a simulated current-injection sweep with a refined grid.

Data produced here is synthetic (made by the simulator)."""

import importlib
import json

import numpy as np
import pytest
from cli_runner import assert_bad_input
from cli_runner import run_gimbal as gimbal

from engine_gimbal import resources
from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.frequency.injection import COARSE_FREQUENCIES, brackets, measure_loop, refinement
from engine_gimbal.sim.frequency.sweep import SweepJob, resolve
from engine_gimbal.sim.linear.loopgain import LoopResponse, amplitude_loop, linear_loop
from engine_gimbal.sim.linear.margins import loop_at_a_time, margins, worst
from engine_gimbal.sim.linear.statespace import plant_modes

ct = importlib.import_module("control")  # python-control (a bare `import control` reads as our folder)

ANALYTIC_GRID = np.geomspace(1e-2, 1e3, 3000)  # rad/s


def _tf_loop(tf, w=ANALYTIC_GRID, source="analytic"):
    return LoopResponse.single(w, tf(1j * w), source, evaluate=lambda x: tf(1j * np.asarray(x)))


# A loop with one gain crossing and one phase crossing, neither on a grid point.
ANALYTIC = ct.tf([2.0, 6.0], [0.1, 1.3, 3.2, 2.0, 0.0])  # 2 (s + 3) / (s (s + 1) (s + 2) (0.1 s + 1))


def test_margins_match_python_control_on_an_analytic_loop():
    """GM, PM, their frequencies and the modulus margin against ct.stability_margins (which solves the
    crossings of a transfer function exactly): within 1e-7 relative (brentq's tolerance is 1e-13 in
    log omega); the disk margin against ct.disk_margins on a 20000-point grid (within 1e-5: the grid)."""
    m = margins(_tf_loop(ANALYTIC)).loops[0]
    gm, pm, sm, wpc, wgc, wms = ct.stability_margins(ANALYTIC)
    assert m.gain_margin.margin == pytest.approx(20 * np.log10(gm), rel=1e-7)
    assert m.gain_margin.omega_rad_s == pytest.approx(wpc, rel=1e-7)
    assert m.phase_margin.margin == pytest.approx(pm, rel=1e-7)
    assert m.phase_margin.omega_rad_s == pytest.approx(wgc, rel=1e-7)
    assert m.modulus_margin == pytest.approx(sm, rel=1e-6)
    dm, _, dpm = ct.disk_margins(ANALYTIC, np.geomspace(1e-2, 1e3, 20000))
    assert m.disk_alpha == pytest.approx(dm, rel=1e-5)
    assert m.disk_phase_deg == pytest.approx(dpm, rel=1e-5)


def test_delay_margin_closes_the_phase_margin():
    """The loop with the delay margin added has a phase margin of 0 (within 1e-6 deg) at the same
    gain crossing."""
    m = margins(_tf_loop(ANALYTIC)).loops[0]
    tau = m.delay_margin_s

    def with_delay(x):
        x = np.asarray(x)
        return ANALYTIC(1j * x) * np.exp(-1j * x * tau)

    w = np.geomspace(1e-2, 1e3, 3000)
    d = margins(LoopResponse.single(w, with_delay(w), "delayed", evaluate=with_delay)).loops[0]
    assert abs(d.phase_margin.margin) < 1e-6
    assert d.phase_margin.omega_rad_s == pytest.approx(m.phase_margin.omega_rad_s, rel=1e-9)


def test_the_phase_margin_is_the_angle_to_minus_one_whatever_the_turns():
    """L = e^{-5 s}/s crosses 0 dB at 1 rad/s with an unwrapped phase of -90 - 286.5 deg: the phase
    margin is the rotation to -1 from the point itself, 180 + the phase wrapped (163.5 deg), as
    ct.stability_margins gives it, not 180 + the unwrapped phase (-196.5 deg)."""

    def loop(x):
        x = np.asarray(x)
        return np.exp(-5j * x) / (1j * x)

    m = margins(LoopResponse.single(ANALYTIC_GRID, loop(ANALYTIC_GRID), "delayed integrator", evaluate=loop)).loops[0]
    _, pm, *_ = ct.stability_margins(ct.frd(loop(ANALYTIC_GRID), ANALYTIC_GRID))
    assert m.phase_margin.omega_rad_s == pytest.approx(1.0, rel=1e-9)
    assert m.phase_margin.margin == pytest.approx(180.0 - 90.0 - np.degrees(5.0) + 360.0, abs=1e-6)
    assert m.phase_margin.margin == pytest.approx(pm, abs=1e-3)


def test_disk_margin_of_an_integrator_is_two():
    """L = k/s: S - 1/2 = (s - k) / (2 (s + k)) is all-pass of magnitude 1/2, so alpha = 2 exactly
    (the balanced definition; a skewed one would differ), i.e. phase +-90 deg and an unbounded gain."""
    k = 7.0
    m = margins(_tf_loop(ct.tf([k], [1.0, 0.0]))).loops[0]
    assert m.disk_alpha == pytest.approx(2.0, rel=1e-12)
    assert m.disk_phase_deg == pytest.approx(90.0, rel=1e-12)


def test_two_loops_break_one_at_a_time():
    """Two decoupled loops (a diagonal L): each loop-at-a-time gain is its own diagonal entry, the
    margins per loop are those of the loop alone, and the multiloop disk bound is the smaller one."""
    w = np.geomspace(1e-2, 1e3, 2000)
    other = ct.tf([10.0], [1.0, 6.0, 5.0, 0.0])  # GM 9.5 dB at sqrt(5) rad/s
    g = np.zeros((w.size, 2, 2), complex)
    g[:, 0, 0], g[:, 1, 1] = ANALYTIC(1j * w), other(1j * w)
    both = LoopResponse(w, g, ("a", "b"), "diagonal")
    assert np.allclose(loop_at_a_time(both.gain), np.stack([g[:, 0, 0], g[:, 1, 1]], axis=1), rtol=1e-12)
    mm = margins(both)
    for name, tf in (("a", ANALYTIC), ("b", other)):
        alone = margins(LoopResponse.single(w, tf(1j * w), name)).loops[0]
        assert mm.loop(name).phase_margin.margin == pytest.approx(alone.phase_margin.margin, rel=1e-9)
    # the bound on the grid against the loops' refined maxima: the grid's 0.5 % steps, squared
    assert mm.multiloop_disk_alpha == pytest.approx(min(mm.loop("a").disk_alpha, mm.loop("b").disk_alpha), rel=1e-4)


def test_a_coupled_loop_is_broken_with_the_other_closed():
    """L = [[a, b], [c, d]]: breaking loop 1 with loop 2 closed leaves l_1 = a - b c / (1 + d) (the
    loop-2 path folded in), and symmetrically for loop 2."""
    rng = np.random.default_rng(3)
    g = rng.normal(size=(5, 2, 2)) + 1j * rng.normal(size=(5, 2, 2))
    a, b, c, d = g[:, 0, 0], g[:, 0, 1], g[:, 1, 0], g[:, 1, 1]
    got = loop_at_a_time(g)
    assert np.allclose(got[:, 0], a - b * c / (1 + d), rtol=1e-12)
    assert np.allclose(got[:, 1], d - b * c / (1 + a), rtol=1e-12)


@pytest.fixture(scope="module")
def paper_loop():
    ctx = resolve(SweepJob(None, None, "paper", (10.0,)))
    s = ctx.setup
    loop = linear_loop(ctx.plant, s.preset, s.current_per_metre, ctx.control_period, s.config.control_delay)
    return loop, ctx


def test_linearized_margins_match_python_control_frd(paper_loop):
    """Every crossing of the linearized paper loop (three phase crossings, one gain crossing) against
    ct.stability_margins(returnall=True) on the same frequency data (its own spline interpolation):
    frequencies within 1e-4 relative, margins within 1e-3 dB / deg."""
    loop, _ = paper_loop
    m = margins(loop).loops[0]
    gms, pms, _, wpcs, wgcs, _ = ct.stability_margins(ct.frd(loop.gain[:, 0, 0], loop.omega_rad_s), returnall=True)
    assert len(m.phase_crossings) == len(wpcs) >= 2 and len(m.gain_crossings) == len(wgcs) == 1
    for c, g, wpc in zip(m.phase_crossings, gms, wpcs):
        assert c.omega_rad_s == pytest.approx(wpc, rel=1e-4)
        assert c.margin == pytest.approx(20 * np.log10(g), abs=1e-3)
    assert m.phase_margin.margin == pytest.approx(pms[0], abs=1e-3)


def test_mode_gains_are_the_loop_at_the_modes(paper_loop):
    """The loop gain reported at each composite mode is |L| there (exact evaluation), and the notches
    of `paper` hold the 67 rad/s mode more than 20 dB below 0 dB (Eq. 20's -23 dB notch on a loop
    about -5 dB there without it would give about -28 dB: the margin is what the notch buys)."""
    loop, ctx = paper_loop
    modes = [(md.omega_rad_s, md.zeta) for md in plant_modes(ctx.plant).composite_poles]
    m = margins(loop, modes).loops[0]
    assert [g.omega_rad_s for g in m.mode_gains] == [w for w, _ in modes]
    for g in m.mode_gains:
        assert g.amplitude_db == pytest.approx(20 * np.log10(abs(loop.at([g.omega_rad_s])[0, 0, 0])), abs=1e-12)
    assert m.mode_gains[0].margin_db > 20.0


def test_data_margins_interpolate_between_points(paper_loop):
    """Read off 300 log-spaced points of the exact loop (2 % apart; no point on a crossing), the
    interpolated margins are within 0.05 dB / 0.3 deg of the exact ones."""
    loop, _ = paper_loop
    w = np.geomspace(2.0, 600.0, 300)
    exact = margins(loop).loops[0]
    data = margins(LoopResponse.single(w, loop.at(w)[:, 0, 0], "data")).loops[0]
    inside = [c for c in exact.phase_crossings if c.omega_rad_s <= 600.0]
    assert len(data.phase_crossings) == len(inside)
    for a, b in zip(data.phase_crossings, inside):
        assert abs(a.margin - b.margin) < 0.05
    assert abs(data.phase_margin.margin - exact.phase_margin.margin) < 0.3
    assert abs(data.modulus_margin_db - exact.modulus_margin_db) < 0.05


def test_refinement_shrinks_every_bracket(paper_loop):
    """Two rounds of refinement on the coarse injection grid leave every crossing inside a bracket
    narrower than 0.5 % of its frequency, and the brackets hold every crossing of the exact loop in
    2-600 rad/s."""
    loop, _ = paper_loop
    w = np.array(COARSE_FREQUENCIES)
    for _ in range(2):
        w = np.sort(np.concatenate([w, refinement(w, loop.at(w)[:, 0, 0])]))
    exact = margins(loop).loops[0]
    found = brackets(w, loop.at(w)[:, 0, 0])
    for c in [*exact.phase_crossings, *exact.gain_crossings]:
        if c.omega_rad_s <= w[-1]:
            lo, hi = next((lo, hi) for lo, hi in found if lo <= c.omega_rad_s <= hi)
            assert hi / lo - 1 < 0.005


def test_worst_case_takes_the_lowest_of_each_figure(paper_loop):
    loop, ctx = paper_loop
    s = ctx.setup
    half = linear_loop(ctx.plant, s.preset, 0.5 * s.current_per_metre, ctx.control_period, s.config.control_delay)
    a, b = margins(loop), margins(half)
    w = worst([a, b], loop.loops[0])
    assert w["phase_margin_deg"] == (min(a.loops[0].phase_margin.margin, b.loops[0].phase_margin.margin),
                                     int(b.loops[0].phase_margin.margin < a.loops[0].phase_margin.margin))
    assert w["gain_margin_db"][1] == 0  # the full gain has the lower gain margin


# ---- the acceptance: margins read off a simulated current-injection sweep -------------------------

SMALL_DEG = 0.005  # the injected current of a 0.005 deg command error: small signal (see tests/test_sweep.py)
DB_TOL, DEG_TOL = 0.5, 3.0  # acceptance at small signal
NO_COULOMB = (Setting("hydraulics.coulomb_friction_n", 0.0, "test"),)  # the linear model leaves it out


@pytest.mark.slow  # four refined injection sweeps, about 45 s each on the 2-vCPU box
@pytest.mark.parametrize("order", [6, 4])
@pytest.mark.parametrize("preset", ["uncompensated", "paper"])
def test_injection_sweep_margins_match_the_linearization(order, preset):
    """Margins of the linearized loop against margins read off the refined simulated current-injection
    sweep at small signal: every phase crossing within the sweep's band with its gain margin within
    0.5 dB, the phase margin within 3 deg, the delay margin within what 3 deg at the crossing gives,
    modulus margin within 0.5 dB, the disk margin's gain range within 0.5 dB."""
    job = SweepJob(str(resources.model_path(order)), None, preset, amplitude_deg=SMALL_DEG, sets=NO_COULOMB)
    measured = measure_loop(job)
    ctx = resolve(job)
    s = ctx.setup
    lin = margins(linear_loop(ctx.plant, s.preset, s.current_per_metre, ctx.control_period,
                              s.config.control_delay)).loops[0]
    sim = margins(measured.loop).loops[0]
    inside = [c for c in lin.phase_crossings if c.omega_rad_s <= measured.loop.band_rad_s[1]]
    assert len(sim.phase_crossings) == len(inside) >= 1
    for a, b in zip(sim.phase_crossings, inside):
        assert abs(a.margin - b.margin) < DB_TOL, (a, b)
    assert len(sim.gain_crossings) == len(lin.gain_crossings) == 1
    assert abs(sim.phase_margin.margin - lin.phase_margin.margin) < DEG_TOL
    assert abs(sim.delay_margin_s - lin.delay_margin_s) < np.radians(DEG_TOL) / lin.phase_margin.omega_rad_s
    assert abs(sim.modulus_margin_db - lin.modulus_margin_db) < DB_TOL
    assert abs(sim.disk_gain_range_db[1] - lin.disk_gain_range_db[1]) < DB_TOL


AMPLITUDE_DEG = 0.5  # the default sweep's command amplitude: the injection gives that command's rod error
DB_TOL_AMPLITUDE, DEG_TOL_AMPLITUDE = 1.5, 5.0  # acceptance at 0.5 deg: describing functions keep only the first harmonic


@pytest.mark.slow  # four refined injection sweeps and four balanced loops, about a minute each on the 2-vCPU box
@pytest.mark.parametrize("order", [6, 4])
@pytest.mark.parametrize("preset", ["uncompensated", "paper"])
def test_injection_sweep_margins_at_amplitude_match_the_balanced_loop(order, preset):
    """At 0.5 deg, friction as configured: margins of the loop balanced through the describing functions
    under the injected current (linear.loopgain.amplitude_loop) against margins read off the refined
    injection sweep whose current is that command's error: every phase crossing inside the sweep's band
    within 1.5 dB, the phase margin within 5 deg."""
    model = str(resources.model_path(order))
    job = SweepJob(model, None, preset, amplitude_deg=AMPLITUDE_DEG)
    loop = measure_loop(job).loop
    measured = margins(loop).loops[0]
    balanced = margins(amplitude_loop(resolve(job).setup, AMPLITUDE_DEG, injected=True)).loops[0]
    lo, hi = loop.band_rad_s
    inside = [c for c in balanced.phase_crossings if lo <= c.omega_rad_s <= hi]
    assert len(measured.phase_crossings) == len(inside) >= 1
    for a, b in zip(measured.phase_crossings, inside):
        assert abs(a.margin - b.margin) < DB_TOL_AMPLITUDE, (a, b)
    assert len(measured.gain_crossings) == len(balanced.gain_crossings) == 1
    assert abs(measured.phase_margin.margin - balanced.phase_margin.margin) < DEG_TOL_AMPLITUDE


# ---- the command line --------------------------------------------------------------------------------



def test_cli_margins_prints_and_writes_what_margins_computes(tmp_path, paper_loop):

    loop, _ = paper_loop
    out = tmp_path / "m"
    r = gimbal("margins", "--controller", "paper", "--out", out)
    assert r.returncode == 0, r.stderr
    got = json.loads((out / "margins.json").read_text())["margins"][0]["loops"][0]
    want = margins(loop).loops[0]
    assert got["gain_margin_db"] == pytest.approx(want.gain_margin.margin, rel=1e-12)
    assert got["phase_margin_deg"] == pytest.approx(want.phase_margin.margin, rel=1e-12)
    assert f"{want.gain_margin.margin:.2f} dB" in r.stdout and "loop gain at mode" in r.stdout
    assert sorted(p.name for p in out.iterdir()) == ["loop_bode.png", "margins.json", "nichols.png"]


def test_cli_margins_worst_case_over_operating_points(tmp_path):

    points = tmp_path / "points.toml"
    points.write_text('[[point]]\nname = "mid"\n\n[[point]]\nname = "loaded"\nhinge_moment_nm = 30000.0\n'
                      'rod_position_m = 0.05\n')
    r = gimbal("margins", "--controller", "uncompensated", "--operating-points", points, "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    pms = [m["loops"][0]["phase_margin_deg"] for m in doc["margins"]]
    gms = [m["loops"][0]["gain_margin_db"] for m in doc["margins"]]
    assert doc["worst"]["phase_margin_deg"] == {"value": min(pms), "point": ["mid", "loaded"][int(np.argmin(pms))]}
    assert doc["worst"]["gain_margin_db"]["value"] == min(abs(g) for g in gms)
    assert gms[0] != gms[1]  # the load moved the loop (a smaller pressure drop across the valve)


def test_cli_margins_from_a_loop_gain_table(tmp_path, paper_loop):
    """--data: the loop gain written as a sweep CSV (300 log-spaced points) gives the exact loop's
    margins within 0.05 dB / 0.3 deg (test_data_margins_interpolate_between_points)."""

    from engine_gimbal.sim.frequency.response import FrequencyResponse
    from engine_gimbal.sim.frequency.tables import write_sweep_csv

    loop, _ = paper_loop
    w = np.geomspace(2.0, 600.0, 300)
    write_sweep_csv(tmp_path / "f.csv", [FrequencyResponse.from_complex(w, loop.at(w)[:, 0, 0], "open_loop_direct",
                                                                        "linearized")])
    r = gimbal("margins", "--data", tmp_path / "f.csv", "--json")
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)["margins"][0]["loops"][0]
    exact = margins(loop).loops[0]
    assert abs(got["gain_margin_db"] - exact.gain_margin.margin) < 0.05
    assert abs(got["phase_margin_deg"] - exact.phase_margin.margin) < 0.3


@pytest.mark.parametrize("args, what", [
    (("--amplitude-deg", "9"), "--amplitude-deg: expected 0 < A <= 8 deg"),
    (("--data", "x.csv", "--limit-cycles"), "--limit-cycles: expected the linearization"),
    (("--data", "x.csv", "--rod-position-m", "0.01"), "--rod-position-m"),
    (("--source", "simulated"), "--source"),
    (("--rod-position-m", "0.01", "--operating-points", "p.toml"), "--operating-points"),
])
def test_cli_margins_bad_input(tmp_path, args, what):
    assert_bad_input(gimbal("margins", *args, cwd=tmp_path), what)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow  # a limit-cycle search: about 2000 harmonic balances, one to three minutes
def test_cli_margins_reports_the_limit_cycle_of_a_high_gain(tmp_path):
    """K_p = 3.5 (inside its plausible range): stable at K_p, unstable with f_K K_p inside the e_n band,
    so the gain band sustains a cycle (tests/test_limitcycle.py checks it against a long simulation at
    52.9 rad/s, 0.214 mm).  The command line reports that cycle, stable, near the band edge e_n."""
    r = gimbal("margins", "--controller", "paper", "--set", "control.presets.paper.pid.k_p=3.5", "--limit-cycles",
               "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    found = json.loads(r.stdout)["limit_cycles"][0]["cycles"]
    stable = [c for c in found if c["stable"]]
    assert len(stable) == 1
    assert 45.0 < stable[0]["omega_rad_s"] < 60.0  # the loop's -180 deg crossing at the band's gain
    assert 0.2e-3 < stable[0]["error_m"] < 0.3e-3  # just outside e_n = 0.2 mm, where the gain has fallen enough


def test_measure_loop_refines_inside_its_brackets():
    """A coarse grid of five frequencies around the uncompensated loop's 86 rad/s phase crossing, one
    round of two points per bracket: the second sweep measures only new frequencies inside the first
    sweep's brackets, and the merged grid holds both."""
    job = SweepJob(None, None, "uncompensated", amplitude_deg=SMALL_DEG, sets=NO_COULOMB)
    coarse = (60.0, 75.0, 95.0, 120.0, 200.0)
    ml = measure_loop(job, coarse=coarse, rounds=1, points=2)
    first, second = ml.sweeps
    found = brackets(first.omega_rad_s, first.responses["open_loop_direct"])
    assert found and all(any(lo < w < hi for lo, hi in found) for w in second.omega_rad_s)
    assert not set(second.omega_rad_s) & set(coarse)
    assert np.array_equal(ml.loop.omega_rad_s, np.sort(np.concatenate([first.omega_rad_s, second.omega_rad_s])))
    assert ml.frequencies_per_round == (5, len(second.omega_rad_s))


def test_sweep_report_has_the_margins_of_its_loop_gain(tmp_path):
    """`gimbal report` of a sweep with the injection twin: a margins section per source whose lowest
    gain margin is margins() of the CSV's open_loop_direct (printed to 0.01 dB)."""
    from engine_gimbal.sim.frequency.tables import read_frf

    out = tmp_path / "s"
    r = gimbal("sweep", "--controller", "uncompensated", "--frequencies", "10,20,60,80,90,100", "--direct",
               "--amplitude-deg", "0.1", "--out", out)
    assert r.returncode == 0, r.stderr
    md = gimbal("report", out, "--stdout").stdout
    assert "\n### Stability margins\n" in md
    for source in ("simulated", "linearized"):
        f = read_frf(out / "frequency_response.csv", "open_loop_direct", source)
        gm = margins(LoopResponse.single(f.omega_rad_s, f.complex(), source)).loops[0].gain_margin
        block = md.split(f"Loop gain open_loop_direct ({source})")[1]
        assert f"| lowest gain margin | {gm.margin:.2f} dB | at {gm.omega_rad_s:.2f} rad/s |" in block
