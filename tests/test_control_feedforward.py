"""Feedforward: Eq. 27 velocity term and the Eq. 26 inverse model, with their noise amplification."""

import math

import numpy as np
import pytest
from oracle import TABLE3

from engine_gimbal.control import (
    InverseModelFeedforward,
    InverseModelParams,
    ParameterError,
    VelocityFeedforward,
    VelocityFeedforwardParams,
    noise_amplification,
)

H = 0.001
VEL = VelocityFeedforwardParams(k_f_s=0.005, tau_s=0.002)  # Table 5 K_f, paper-preset filter
# Eq. 26 for the 4th-order model (Table 3), valve 180 rad/s (Table 1), K_o 20, fast poles 1000 rad/s
INV4 = InverseModelParams(20.0, 180.0, tuple(TABLE3["composite_poles"]), tuple(TABLE3["structural_poles"]), 1000.0)


def test_velocity_low_frequency_response_is_kf_j_omega():
    ff = VelocityFeedforward(VEL, H)
    w = np.logspace(-1, 1, 50)
    rel = np.abs(ff.frequency_response(w) / (VEL.k_f_s * 1j * w) - 1.0)
    # First-order error: the filter's lag omega*tau plus the backward difference's half-sample
    # lag omega*h/2; 10 % margin for the higher-order terms. At 10 rad/s that is 2.75 %.
    assert np.all(rel <= 1.1 * w * (VEL.tau_s + H / 2))
    assert rel[-1] < 0.0275


def test_velocity_ramp_and_constant():
    ff = VelocityFeedforward(VEL, H)
    assert ff.step(np.array([0.05]))[0] == 0.0  # steady start: a standing command gives no kick
    assert ff.step(np.array([0.05]))[0] == 0.0
    rate = 0.15  # m/s, the fastest rod speed of the default sweep
    y = [ff.step(np.array([0.05 + rate * H * k]))[0] for k in range(1, 300)]
    # backward Euler settles exactly to K_f * rate on a ramp; pole 2/3, (2/3)^299 left: rounding
    assert y[-1] == pytest.approx(VEL.k_f_s * rate, rel=1e-9)


def test_velocity_noise_gain():
    amp = noise_amplification(VelocityFeedforward(VEL, H).sos, H)
    assert amp.nyquist_gain == pytest.approx(2 * VEL.k_f_s / (2 * VEL.tau_s + H), rel=1e-12)  # = 2
    # white-noise gain = H2 norm; Parseval: (1/pi) int_0^pi |H|^2 dOmega (dense grid, 1e-6 rel)
    ff = VelocityFeedforward(VEL, H)
    grid = (np.arange(200000) + 0.5) / 200000 * math.pi / H
    parseval = math.sqrt(np.mean(np.abs(ff.frequency_response(grid)) ** 2))
    assert amp.white_noise_gain == pytest.approx(parseval, rel=1e-6)


def test_inverse_model_is_bilinear_of_proper_eq26():
    inv = InverseModelFeedforward(INV4, H)
    assert INV4.filter_order == 2  # Eq. 26 numerator degree 6, denominator 4
    w = np.linspace(0.5, 3000.0, 400)
    warped = 2 / H * np.tan(w * H / 2)
    # exact identity of the bilinear map; 1e-9 covers rounding in a 3-section cascade
    np.testing.assert_allclose(inv.frequency_response(w), inv.continuous_response(warped), rtol=1e-9)


def test_inverse_model_low_frequency_matches_eq26():
    inv = InverseModelFeedforward(INV4, H)
    w = np.logspace(-1, 1, 30)
    rel = np.abs(inv.frequency_response(w) / inv.ideal_response(w) - 1.0)
    # the r = 2 added poles at omega_f cost about r*omega/omega_f to first order (+10 % margin)
    assert np.all(rel <= 1.1 * INV4.filter_order * w / INV4.filter_omega_rad_s)
    # and Eq. 26 itself starts as s/K_o (the inverse of the rod loop's integrator)
    assert inv.ideal_response(1e-3) == pytest.approx(1j * 1e-3 / 20.0, rel=1e-4)


def test_inverse_model_amplifies_noise_far_more():
    vel = noise_amplification(VelocityFeedforward(VEL, H).sos, H)
    inv = noise_amplification(InverseModelFeedforward(INV4, H).sos, H)
    assert inv.nyquist_gain > 100 * vel.nyquist_gain  # measured 420 vs 2
    assert inv.white_noise_gain > 100 * vel.white_noise_gain  # measured 314 vs 1.83


@pytest.mark.parametrize("make", [lambda n: VelocityFeedforward(VEL, H, n), lambda n: InverseModelFeedforward(INV4, H, n)])
def test_vectorized_equals_scalar_runs(make):
    rng = np.random.default_rng(20240603)
    n, steps = 5, 400
    x = np.cumsum(rng.normal(scale=1e-4, size=(steps, n)), axis=0)
    vec = make(n)
    y = np.array([vec.step(r) for r in x])
    for i in range(n):
        one = make(1)
        yi = np.array([one.step(r[i : i + 1])[0] for r in x])
        assert np.array_equal(yi, y[:, i])


def test_bad_parameters():
    with pytest.raises(ParameterError, match="k_f_s must be >= 0 s, got -0.001"):
        VelocityFeedforwardParams(k_f_s=-0.001, tau_s=0.002)
    with pytest.raises(ParameterError, match="filter_omega_rad_s must be below the Nyquist limit"):
        InverseModelFeedforward(InverseModelParams(20.0, 180.0, INV4.composite_modes, INV4.structural_modes, 4000.0), H)
    with pytest.raises(ParameterError, match=r"composite_modes\[1\] zeta must be > 0, got -0.1"):
        InverseModelParams(20.0, 180.0, ((67.0, -0.1),), (), 1000.0)


def test_velocity_ideal_response_is_eq27():
    ff = VelocityFeedforward(VEL, H)
    w = np.array([0.1, 1.0, 10.0, 100.0])
    np.testing.assert_array_equal(ff.ideal_response(w), 1j * w * VEL.k_f_s)
    rel = np.abs(ff.frequency_response(w[:2]) / ff.ideal_response(w[:2]) - 1.0)
    assert np.all(rel <= 1.1 * w[:2] * (VEL.tau_s + H / 2))  # the filter approaches it at low frequency


def test_zero_gain_is_off():
    """K_f = 0 (the registry's plausible range starts there): the feedforward's response is exactly zero."""
    ff = VelocityFeedforward(VelocityFeedforwardParams(k_f_s=0.0, tau_s=0.002), H)
    assert np.all(ff.frequency_response(np.geomspace(1.0, 3000.0, 20)) == 0.0)
    assert all(ff.step(np.array([x]))[0] == 0.0 for x in np.linspace(0.0, 0.01, 5))
