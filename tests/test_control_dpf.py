"""Dynamic pressure feedback (Fig. 13): high-pass K_dpf tau s/(tau s + 1), Tustin."""

import math

import numpy as np
import pytest

from engine_gimbal.control import DpfParams, DynamicPressureFeedback, ParameterError

H = 0.001
PRM = DpfParams(k_dpf_m_per_pa=5e-10, tau_s=0.05)  # dpf preset


def test_dc_gain_zero_and_high_frequency_gain_kdpf():
    dpf = DynamicPressureFeedback(PRM, H)
    assert dpf.frequency_response(0.0) == 0.0  # b0 + b1 = 0 exactly
    nyq = dpf.frequency_response(math.pi / H)
    assert abs(nyq - PRM.k_dpf_m_per_pa) < 1e-12 * PRM.k_dpf_m_per_pa  # Tustin maps s = inf to z = -1


def test_time_domain_dc_and_alternating():
    dpf = DynamicPressureFeedback(PRM, H)
    assert dpf.step(np.array([2e6]))[0] == 0.0  # steady start: standing pressure, no kick
    y = [dpf.step(np.array([3e6]))[0] for _ in range(2000)]  # a 1 MPa step decays as exp(-t/tau)
    assert abs(y[-1]) < 1e-6 * 1e6 * PRM.k_dpf_m_per_pa  # e^-40 of the 1 MPa step: ~0
    dpf.reset()
    p = 1e6 * (-1.0) ** np.arange(4000)  # sample-to-sample alternating 1 MPa
    y = np.array([dpf.step(np.array([x]))[0] for x in p])
    # Nyquist gain exactly K_dpf; transient (pole (2tau-h)/(2tau+h) = 0.98) gone after 4000 steps
    assert np.max(np.abs(y[-100:])) == pytest.approx(PRM.k_dpf_m_per_pa * 1e6, rel=1e-9)


def test_tustin_identity_and_corner():
    dpf = DynamicPressureFeedback(PRM, H)
    w = np.linspace(0.1, 3000.0, 300)
    np.testing.assert_allclose(dpf.frequency_response(w), dpf.continuous_response(2 / H * np.tan(w * H / 2)), rtol=1e-12)
    corner = abs(dpf.frequency_response(1 / PRM.tau_s))
    # |H| = K/sqrt(2) at 1/tau; warping at 20 rad/s shifts it by ~(20 h)^2/12 = 3e-5
    assert corner == pytest.approx(PRM.k_dpf_m_per_pa / math.sqrt(2), rel=1e-4)


def test_vectorized_equals_scalar_runs():
    rng = np.random.default_rng(20240604)
    n, steps = 5, 300
    p = rng.normal(scale=1e6, size=(steps, n))
    vec = DynamicPressureFeedback(PRM, H, n)
    y = np.array([vec.step(r) for r in p])
    for i in range(n):
        one = DynamicPressureFeedback(PRM, H, 1)
        assert np.array_equal([one.step(r[i : i + 1])[0] for r in p], y[:, i])


def test_bad_parameters():
    with pytest.raises(ParameterError, match="tau_s must be > 0 s, got 0"):
        DpfParams(5e-10, 0.0)
    with pytest.raises(ParameterError, match="k_dpf_m_per_pa must be >= 0 m/Pa, got -1e-10"):
        DpfParams(-1e-10, 0.05)


def test_coefficients_are_one_tustin_section_with_zero_dc_gain():
    sos = DynamicPressureFeedback(PRM, H).sos
    assert sos.shape == (1, 6) and sos[0, 3] == 1.0
    assert sos[0, :3].sum() == 0.0  # b0 + b1 + b2 = 0: no response to a standing pressure
    # the high-pass's Nyquist gain, from the coefficients themselves: (b0 - b1 + b2) / (1 - a1 + a2) = K_dpf
    b0, b1, b2, _, a1, a2 = sos[0]
    assert (b0 - b1 + b2) / (1 - a1 + a2) == pytest.approx(PRM.k_dpf_m_per_pa, rel=1e-12)
