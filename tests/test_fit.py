"""gimbal fit (sim/fit): free parameters and their bounds, the measured data, the estimator's statistics on
an analytic family, the overlay, and the round trip on co-simulated data (issue 22's acceptance).

The analytic family (`Lag`) stands in for the plant where only the estimator is under test: its
"simulated" response is the truth's model, its "linearized" one the same with a systematic error, so a
fit that stopped at the linear stage would be biased.  Its statistics use many seeds because each seed
costs microseconds; the co-simulated round trips use few (each seed is a fit on simulated sweeps, about
half a minute) and the 20-seed study is scripts/fit_accuracy.py (README, "Updating the model").
"""

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
from cli_runner import run_gimbal as gimbal

from engine_gimbal.sim.config import load_config
from engine_gimbal.sim.errors import ConfigError, InputError
from engine_gimbal.sim.fit.data import FitData, fit_data, parse_holdout
from engine_gimbal.sim.fit.estimate import CORRELATION_LIMIT, Noise, deviations, fit_model
from engine_gimbal.sim.fit.free import FreeParameter, parse_free
from engine_gimbal.sim.fit.overlay import overlay_text
from engine_gimbal.sim.fit.record import verdict
from engine_gimbal.sim.frequency.response import FrequencyResponse
from engine_gimbal.sim.plant.setup import load_setup

VALUES = load_setup().parameters.values
NOISE = Noise(0.3, 2.0, "the data's")
OMEGA = np.geomspace(2.0, 300.0, 30)


# ---- free parameters ---------------------------------------------------------------------------

def test_free_parameters_are_bounded_by_their_plausible_ranges():
    bulk, delay = parse_free("hydraulics.bulk_modulus_pa, control.delay_s", VALUES)
    assert (bulk.lower, bulk.upper, bulk.start) == (4e8, 1.8e9, 1e9)  # sim/params.py's plausible range
    assert (delay.lower, delay.upper, delay.start) == (0.0, 2e-3, 0.0)
    assert bulk.bounds_from == "plausible range"
    (narrow,) = parse_free("hydraulics.bulk_modulus_pa=6e8:1.2e9", VALUES)
    assert (narrow.lower, narrow.upper, narrow.bounds_from) == (6e8, 1.2e9, "--free")


def test_a_model_value_outside_its_plausible_range_widens_its_bounds():
    """The calibrated piston friction (about 2.8e4 N s/m) lies above its plausible 1e2 .. 5e3: the bounds
    take the model's value in, so the fit can start there."""
    (f,) = parse_free("model.custom.hydraulics_viscous_friction_n_s_m", VALUES)
    assert f.upper == f.start == VALUES["model.custom.hydraulics_viscous_friction_n_s_m"] > 5e3
    assert f.lower == 1e2


@pytest.mark.parametrize("text, error, fragments", [
    ("hydraulics.bulk_modulus", ConfigError, ("expected a registered name", "did you mean")),
    ("hydraulics.bulk_modulus_pa=1e8:1e9", InputError, ("inside its plausible range", "4e+08 .. 1.8e+09")),
    ("hydraulics.bulk_modulus_pa=1.1e9:1.2e9", InputError, ("hold the start value 1e+09",)),
    ("hydraulics.bulk_modulus_pa=2e9", InputError, ("expected bounds LO:HI",)),
    ("hydraulics.spool_order", InputError, ("integer parameter",)),
    ("model.joint.gimbal.stiffness", InputError, ("expected bounds NAME=LO:HI", "no plausible range")),
    ("control.delay_s,control.delay_s", InputError, ("each name once",)),
    ("control.delay_s,", InputError, ("comma-separated list",)),
])
def test_bad_free_parameters(text, error, fragments):
    with pytest.raises(error) as got:
        parse_free(text, VALUES)
    assert all(f in str(got.value) for f in fragments), str(got.value)


def test_a_name_without_a_plausible_range_takes_bounds_inside_its_sense_range():
    (f,) = parse_free("model.joint.gimbal.stiffness=0:1e9", VALUES)
    assert (f.lower, f.upper) == (0.0, 1e9)
    with pytest.raises(InputError, match="inside its sense range"):
        parse_free("model.joint.gimbal.stiffness=0:1e13", VALUES)


# ---- the data ----------------------------------------------------------------------------------

def _response(amplitude_deg=0.1, phase=True):
    h = 1.0 / (1.0 + 1j * OMEGA / 50.0)
    r = FrequencyResponse.from_complex(OMEGA, h, "x_l1", "measured", amplitude_deg)
    return r if phase else FrequencyResponse(r.omega_rad_s, r.amplitude_db, None, "x_l1", "measured")


def test_fit_data_takes_the_tables_amplitude_and_marks_the_held_out_frequencies():
    d = fit_data(_response(), "x_l1", None, (OMEGA[3], OMEGA[7]))
    assert d.amplitude_deg == 0.1 and d.holdout.sum() == 2 and d.holdout[3] and d.holdout[7]
    assert parse_holdout("6.25, 17.7") == (6.25, 17.7)


@pytest.mark.parametrize("call, fragment", [
    (lambda: fit_data(_response(), "x_l1", 0.5), "the table's own amplitude 0.1 deg"),
    (lambda: fit_data(_response(None), "x_l1", None), "expected --amplitude-deg"),
    (lambda: fit_data(_response(phase=False), "x_l1", 0.1), "no phase_deg"),
    (lambda: fit_data(_response(), "x_l1", None, (5.0,)), "expected frequencies of the data"),
    (lambda: fit_data(_response(), "structural", None), "x_l1, x_p"),
    (lambda: fit_data(_response(None), "x_l1", 9.0), "0 < A <= 8"),
    (lambda: parse_holdout("6,x"), "comma-separated frequencies"),
])
def test_bad_data(call, fragment):
    with pytest.raises(InputError, match=fragment):
        call()


# ---- the estimator on an analytic family ----------------------------------------------------------

@dataclass(frozen=True)
class Lag:
    """exp(-j w tau) / (1 + j w / a)^2, the free values (a rad/s, tau s); `linearized` carries a systematic
    error of `bias` (relative, on a) so that only the simulated stage is unbiased.  `product`: the response
    depends on a * b only (two free values, not separately identifiable)."""

    free: tuple
    bias: float = 0.03
    product: bool = False
    channel: str = "x_l1"
    amplitude_deg: float = 0.1

    @property
    def start(self):
        return np.array([f.start for f in self.free])

    def context(self, point):
        return SimpleNamespace(settle_s=1.0)

    def _h(self, p, bias):
        if self.product:
            return 1.0 / (1.0 + 1j * OMEGA / (p[0] * p[1] * (1 + bias))) ** 2
        return np.exp(-1j * OMEGA * p[1]) / (1.0 + 1j * OMEGA / (p[0] * (1 + bias))) ** 2

    def linearized(self, points):
        return np.array([self._h(p, self.bias) for p in np.atleast_2d(points)])

    def simulated(self, points, settle_s):
        assert settle_s == 1.0  # every point shares the start's settling time
        return np.array([self._h(p, 0.0) for p in np.atleast_2d(points)])


LAG = (FreeParameter("a", "rad/s", 100.0, 20.0, 400.0, "test"), FreeParameter("tau", "s", 0.0, 0.0, 0.01, "test"))
LAG_TRUTH = np.array([80.0, 1.5e-3])


def _noisy(h, seed, noise=NOISE):
    rng = np.random.default_rng(seed)
    return h * 10 ** (rng.normal(0, noise.amplitude_db, h.shape) / 20) * np.exp(1j * np.radians(
        rng.normal(0, noise.phase_deg, h.shape)))


def _lag_fits(seeds, given=None, holdout=None):
    family = Lag(LAG)
    clean = family.simulated([LAG_TRUTH], 1.0)[0]
    held = np.zeros(OMEGA.shape, bool) if holdout is None else holdout
    return [fit_model(family, FitData(OMEGA, _noisy(clean, s), "x_l1", 0.1, held, "test"), given) for s in seeds]


def test_the_estimate_is_unbiased_and_its_standard_errors_are_right():
    """200 seeds on the analytic family: the normalized errors' mean within 3 standard errors of 0
    (3/sqrt(200) = 0.21) and their rms within 0.85 .. 1.15 (the rms of 200 unit normals lies in 0.9 .. 1.1
    at 99.9 %; a little more for the estimated noise levels).  The linear stage alone (3 % off on a) is
    biased by several standard errors, so the refinement is what makes this pass."""
    fits = _lag_fits(range(200))
    z = np.array([(r.estimate - LAG_TRUTH) / r.sigma for r in fits])
    assert np.all(np.abs(z.mean(axis=0)) < 3 / np.sqrt(len(fits))), z.mean(axis=0)
    assert np.all((0.85 < np.sqrt((z**2).mean(axis=0))) & (np.sqrt((z**2).mean(axis=0)) < 1.15))
    linear = np.array([(r.linear.point - LAG_TRUTH) / r.sigma for r in fits])
    assert abs(linear.mean(axis=0)[0]) > 3.0  # what the refinement removes (about 4.6 standard errors)
    assert all(r.final.converged and not r.warnings for r in fits)


def test_the_noise_level_comes_from_the_residuals_or_is_given():
    """Estimated: per seed within 25 % of the rms of the noise actually drawn (the fit takes up the noise's
    part along the Jacobian's 2 columns, chi^2 with 2 degrees of freedom against 60, at most 13 of them at
    99.9 %: 1 - sqrt(47/58) = 10 % per group on average, more when one group holds most of it; the n - p/2
    share restores it on average, so over 100 seeds the mean estimated variance is within 3 % of the mean
    drawn one (the spread of that ratio over 100 seeds is about 1 %; without the share it would sit 3.4 %
    low, 1 - 29/30 = 3.3 %).  Given: used as it is, so the
    standard errors scale with it."""
    fits = _lag_fits(range(100))
    drawn = []
    for seed in range(100):
        rng = np.random.default_rng(seed)  # the draws of _noisy: amplitude, then phase
        drawn.append([np.sqrt(np.mean(rng.normal(0, 0.3, OMEGA.shape) ** 2)),
                      np.sqrt(np.mean(rng.normal(0, 2.0, OMEGA.shape) ** 2))])
    est = np.array([[r.final.noise.amplitude_db, r.final.noise.phase_deg] for r in fits])
    assert np.all(np.abs(est / np.array(drawn) - 1) < 0.25), np.abs(est / np.array(drawn) - 1).max(axis=0)
    variance = (est**2).mean(axis=0) / (np.array(drawn) ** 2).mean(axis=0)
    assert np.all(np.abs(variance - 1) < 0.03), variance
    (given,) = _lag_fits([0], Noise(0.6, 4.0, "given"))
    assert given.final.noise == Noise(0.6, 4.0, "given")
    ratio = given.sigma / fits[0].sigma  # twice the noise the estimate found: twice the standard errors
    assert np.allclose(ratio, 2.0 * 0.3 / fits[0].final.noise.amplitude_db, rtol=0.15)


def test_held_out_frequencies_stay_out_of_the_fit_and_are_predicted():
    """A gross error (10 dB) at a held-out frequency moves nothing, and the verdict says the model does not
    predict it; held out without it, the prediction is within the noise."""
    held = np.zeros(OMEGA.shape, bool)
    held[[5, 12, 19, 26]] = True
    family = Lag(LAG)
    clean = family.simulated([LAG_TRUTH], 1.0)[0]
    data = _noisy(clean, 3)
    good = fit_model(family, FitData(OMEGA, data, "x_l1", 0.1, held, "test"))
    spoiled = data.copy()
    spoiled[12] *= 10 ** (10 / 20)
    bad = fit_model(family, FitData(OMEGA, spoiled, "x_l1", 0.1, held, "test"))
    assert np.allclose(bad.estimate, good.estimate, rtol=1e-9)
    assert max(good.rms(held=True)[0] / 0.3, good.rms(held=True)[1] / 2.0) < 1.5
    assert "explains the data" in verdict(good)
    assert "does not predict" in verdict(bad)
    db, _ = deviations(bad.final.response, bad.data.response)
    assert abs(db[12] + 10.0) < 1.5  # the model's prediction there is 10 dB below the spoiled point


def test_two_values_seen_only_as_a_product_are_flagged():
    free = (FreeParameter("a", "-", 10.0, 2.0, 40.0, "test"), FreeParameter("b", "-", 10.0, 2.0, 40.0, "test"))
    family = Lag(free, product=True)
    clean = family.simulated([[8.0, 10.0]], 1.0)[0]
    r = fit_model(family, FitData(OMEGA, _noisy(clean, 1), "x_l1", 0.1, np.zeros(OMEGA.shape, bool), "test"))
    assert abs(r.correlation[0, 1]) > CORRELATION_LIMIT
    assert any("not separately identifiable" in w for w in r.warnings)
    assert any("condition number" in w for w in r.warnings)
    assert not _lag_fits([1])[0].warnings  # the independent pair raises none


def test_too_few_fit_frequencies_for_the_free_parameters():
    held = np.ones(OMEGA.shape, bool)
    held[:2] = False  # two fit frequencies for two free values: fewer than 3
    family = Lag(LAG)
    with pytest.raises(InputError, match="at least 3 fit frequencies"):
        fit_model(family, FitData(OMEGA, family.simulated([LAG_TRUTH], 1.0)[0], "x_l1", 0.1, held, "test"))


# ---- the overlay -------------------------------------------------------------------------------

def test_the_overlay_reads_back_as_the_fitted_configuration(tmp_path):
    """Fitted values of a config section, a preset's notch and a model value, plus a value the fit held at
    its --set level: `--config` of the written overlay resolves to exactly those, with the provenance in
    comments."""
    (fit,) = _lag_fits([0])
    names = (FreeParameter("hydraulics.bulk_modulus_pa", "Pa", 1e9, 4e8, 1.8e9, "plausible range"),
             FreeParameter("control.presets.paper.notch.0.zeta_d", "-", 0.4, 0.05, 2.0, "plausible range"))
    est = fit.estimate * np.array([9.1e6, 3e-3])  # any two values inside the sense ranges
    result = SimpleNamespace(free=names, estimate=est, sigma=np.array([1e7, 0.01]))
    text = overlay_text(result, {"hydraulics.supply_pressure_pa": (2.2e7, "--set"),
                                 "model.custom.hydraulics_dead_volume_m3": (7e-4, "--set")}, ["made by a test"],
                        "paper")
    path = tmp_path / "fitted.toml"
    path.write_text(text)
    config = load_config(path)
    assert config.values["hydraulics.bulk_modulus_pa"] == est[0]
    assert config.values["control.presets.paper.notch.0.zeta_d"] == est[1]
    assert config.values["hydraulics.supply_pressure_pa"] == 2.2e7
    assert [(s.name, s.value) for s in config.model_settings] == [("model.custom.hydraulics_dead_volume_m3", 7e-4)]
    assert config.control["preset"] == "paper"
    assert "# made by a test" in text and "+- 1e+07 Pa" in text and "from --set, held fixed in the fit" in text


# ---- co-simulated data (the acceptance) ------------------------------------------------------------

FREE = "hydraulics.bulk_modulus_pa,hydraulics.spool_bandwidth_rad_s,control.delay_s"
GRID = tuple(float(w) for w in np.round(np.geomspace(4.0, 300.0, 30), 3))  # scripts/fit_accuracy.py's grid
HELD = (np.arange(len(GRID)) % 5) == 2  # every fifth frequency from the third: 6 of 30


def _family(grid=GRID, free=FREE):
    from engine_gimbal.sim.fit.model import ModelFamily

    return ModelFamily(None, None, None, (), parse_free(free, VALUES), "x_l1", grid, 0.1)


@pytest.mark.slow  # a co-simulated sweep and a fit on simulated sweeps (about a minute)
def test_nominal_round_trip_through_the_command_line(tmp_path):
    """Issue 22, nominal: co-simulated X_L1/X_c at the model's own values with 0.3 dB / 2 deg noise, every
    fifth frequency held out.  The rms normalized error over the three parameters is below 1.5, the fit
    residual is at the noise level (rms over 24 points of noise less the fit's 3 degrees of freedom: 0.6 ..
    1.4 x the noise, 3 standard deviations of an rms of 48 residuals), the held-out rms within 1.5 x the
    noise's; the overlay resolves to the fitted values."""
    import json

    from engine_gimbal.sim.fit.roundtrip import cosimulated, noisy
    from engine_gimbal.sim.frequency.tables import write_sweep_csv

    family = _family()
    data = noisy(cosimulated(family, family.start), NOISE, 7)
    csv = tmp_path / "rig.csv"
    write_sweep_csv(csv, [FrequencyResponse.from_complex(np.array(GRID), data, "x_l1", "measured", 0.1)])
    holdout = ",".join(repr(float(w)) for w in np.array(GRID)[HELD])
    r = gimbal("fit", "--measured", csv, "--free", FREE, "--holdout", holdout, "--out", tmp_path / "fit")
    assert r.returncode == 0, r.stderr
    record = json.loads((tmp_path / "fit" / "fit.json").read_text())
    z = [(p["fitted"] - p["start"]) / p["sigma"] for p in record["parameters"]]
    assert np.sqrt(np.mean(np.square(z))) < 1.5, z
    res = record["fit_residual"]
    assert 0.6 < res["rms_db"] / 0.3 < 1.4 and 0.6 < res["rms_deg"] / 2.0 < 1.4, res
    held = record["held_out"]
    assert held["rms_db"] < 1.5 * 0.3 and held["rms_deg"] < 1.5 * 2.0, held
    assert all(p["relative_sigma"] < 0.2 for p in record["parameters"][:2])
    config = load_config(tmp_path / "fit" / "fitted.toml")
    assert [config.values[p["name"]] for p in record["parameters"]] == [p["fitted"] for p in record["parameters"]]
    assert "held-out prediction rms" in r.stdout and "explains the data" in r.stdout
    assert sorted(p.name for p in (tmp_path / "fit").iterdir()) == ["fit.json", "fit.png", "fitted.toml",
                                                                   "residuals.csv"]


ROUND_TRIP_SEEDS = range(5)


@pytest.mark.slow  # five fits on simulated sweeps (several minutes); the 20-seed study is scripts/fit_accuracy.py
def test_perturbed_round_trip():
    """Issue 22's round trip on fewer seeds (5 of the script's 20, which take 15-30 minutes): bulk modulus
    -20 %, spool bandwidth -15 %, delay 0.6 ms, 0.3 dB / 2 deg noise estimated from the residuals.  Every
    sigma / value below 20 %; the 15 normalized errors' pooled rms within 0.5 .. 1.6 (chi^2 with 15 degrees
    of freedom: 0.5 .. 1.5 at 99.9 %) and each parameter's mean within 3 / sqrt(5) = 1.34 of 0 (3 standard
    errors of a mean of 5: the issue's 0.7 is for 20 seeds, which the script checks)."""
    from engine_gimbal.sim.fit.roundtrip import round_trip

    family = _family()
    truth = np.array([0.8e9, 0.85 * 180.0, 6e-4])
    trip = round_trip(family, truth, NOISE, ROUND_TRIP_SEEDS)
    assert np.all(trip.relative_sigma < 0.2), trip.relative_sigma
    z = trip.normalized
    assert 0.5 < np.sqrt(np.mean(z**2)) < 1.6, z
    assert np.all(np.abs(trip.mean) < 3 / np.sqrt(len(ROUND_TRIP_SEEDS))), trip.mean
    assert all(r.final.converged for r in trip.results)


@pytest.mark.slow  # a fit on simulated sweeps of 8 frequencies
def test_bulk_modulus_and_dead_volume_are_not_separately_identifiable(tmp_path):
    """The chamber equations see the bulk modulus and the chamber volumes only as beta / V: a fit freeing
    both warns, names them, and exits 0 (a warning, not a failure)."""
    from engine_gimbal.sim.fit.roundtrip import cosimulated, noisy
    from engine_gimbal.sim.frequency.tables import write_sweep_csv

    grid = tuple(float(w) for w in np.round(np.geomspace(10.0, 250.0, 8), 3))
    free = "hydraulics.bulk_modulus_pa,model.custom.hydraulics_dead_volume_m3"
    family = _family(grid, free)
    csv = tmp_path / "rig.csv"
    write_sweep_csv(csv, [FrequencyResponse.from_complex(np.array(grid), noisy(cosimulated(family, family.start),
                                                                                 NOISE, 1), "x_l1", "measured", 0.1)])
    r = gimbal("fit", "--measured", csv, "--free", free, "--out", tmp_path / "fit")
    assert r.returncode == 0, r.stderr
    warned = [ln for ln in r.stderr.splitlines() if ln.startswith("warning:")]
    assert any("hydraulics.bulk_modulus_pa and model.custom.hydraulics_dead_volume_m3 are not separately identifiable"
               in ln for ln in warned), r.stderr


def test_every_point_of_a_fit_shares_the_settling_time_it_is_given():
    """A settling rule re-applied at each point would move the measuring window by whole samples as the
    poles move, so the simulated response would jump between a point and its difference points."""
    family = _family((20.0, 80.0))
    own = family.context(family.start)
    shared = family.context(family.start * np.array([0.8, 0.85, 1.0]) + np.array([0, 0, 6e-4]), own.settle_s + 0.25)
    assert shared.settle_s == own.settle_s + 0.25
    assert shared.cycles(20.0) > own.cycles(20.0)
