"""Describing functions against numerical Fourier integrals of their nonlinearities driven by a sine.

Each closed form or quadrature in control.describing and hydraulics.describing is compared with the
first harmonic of the element's own law evaluated on a uniform grid of one period (or, for the rate
limiter, with a step-by-step rate-limited follower run to its periodic state): an independent route to
the same number.  Tolerance 1 % of the describing function's magnitude (issue 18's acceptance), over the
amplitudes the sweeps use (0.05-2 deg of gimbal angle: errors of microns to millimetres, currents to
several times the coil's limit, rod velocities from far below the friction's transition velocities to
0.5 m/s).  The uniform grid's own error is below 0.01 % at these sizes (a jump costs one cell, 1/N).
"""

import numpy as np
import pytest

from engine_gimbal.control.describing import error_taper, gain_band, rate_limiter
from engine_gimbal.hydraulics.actuator import stribeck_friction
from engine_gimbal.hydraulics.describing import current_saturation, friction, saturation, seal_friction, valve
from engine_gimbal.hydraulics.valve import chamber_valve_flows
from engine_gimbal.sim.plant.setup import load_setup

TOL = 0.01  # issue 18: each single-input describing function within 1 % of its numerical Fourier integral
N = 200_000  # grid points per period
THETA = 2.0 * np.pi * (np.arange(N) + 0.5) / N


def fundamental(y: np.ndarray) -> complex:
    """Phasor b1 + j a1 of the first harmonic of y(theta) sampled on THETA (y = Im(Y e^{j theta}))."""
    return complex(2.0 / N * np.sum(y * np.sin(THETA)) + 2.0j / N * np.sum(y * np.cos(THETA)))


@pytest.fixture(scope="module")
def setup():
    return load_setup()


def test_gain_band_matches_its_fourier_integral(setup):
    pid = setup.preset.pid
    for e in np.geomspace(0.05 * pid.e_n_m, 100 * pid.e_n_m, 25):
        x = e * np.sin(THETA)
        y = np.where(np.abs(x) <= pid.e_n_m, pid.f_k * pid.k_p, pid.k_p) * x
        want = fundamental(y) / e
        assert abs(gain_band(e, pid.k_p, pid.f_k, pid.e_n_m) - want) <= TOL * abs(want), e
    # the band's two ends, so a swapped f_K / 1 cannot pass
    assert gain_band(0.5 * pid.e_n_m, pid.k_p, pid.f_k, pid.e_n_m) == pytest.approx(pid.f_k * pid.k_p, rel=1e-12)
    assert gain_band(1e4 * pid.e_n_m, pid.k_p, pid.f_k, pid.e_n_m) == pytest.approx(pid.k_p, rel=1e-3)


def test_error_taper_matches_its_fourier_integral(setup):
    pid = setup.preset.pid
    a, b = pid.taper_a_m, pid.taper_b_m
    for e in np.geomspace(0.3 * a, 30 * (a + b), 25):
        x = e * np.sin(THETA)
        gate = np.clip((a + b - np.abs(x)) / b, 0.0, 1.0)
        want = fundamental(gate * x) / e
        assert abs(error_taper(e, a, b) - want) <= TOL * abs(want), e


def _rate_limited_fundamental(amplitude, omega, rate, periods=6, steps=40_000):
    """The first harmonic over the last period of a follower y' = clip((x - y) / dt, +-rate) on a sine:
    a rate limit stepped finely (dt = period / steps), from y = 0 until periodic."""
    dt = 2.0 * np.pi / omega / steps
    t = dt * np.arange(1, periods * steps + 1)
    x = amplitude * np.sin(omega * t)
    y, out = 0.0, np.empty_like(x)
    step = rate * dt
    for k, xk in enumerate(x):
        y += min(max(xk - y, -step), step)
        out[k] = y
    last = out[-steps:]
    theta = omega * t[-steps:]
    return complex(2.0 / steps * np.sum(last * np.sin(theta)) + 2.0j / steps * np.sum(last * np.cos(theta))) / amplitude


def test_rate_limiter_matches_a_stepped_rate_limit(setup):
    rate = setup.config.command.rate_limit
    amplitude = setup.plant.arm * np.radians(2.0)  # the 2 deg command: the limit acts above ~68 rad/s
    # below, near and beyond the limit's onset, into the triangle regime (rho < 0.54 above ~135 rad/s) and past
    # the dense grid's 250 rad/s; far beyond (~1000 rad/s) a triangle that never meets the sine keeps the
    # offset the follower started with, which the describing function's symmetric cycle leaves out
    for omega in (40.0, 70.0, 90.0, 120.0, 160.0, 250.0, 400.0):
        want = _rate_limited_fundamental(amplitude, omega, rate)
        got = rate_limiter(amplitude, omega, rate)
        assert abs(got - want) <= TOL * abs(want), (omega, got, want)
    assert abs(rate_limiter(amplitude, 160.0, rate)) < 0.7  # it does limit there (the test is not all ones)


def test_saturation_matches_its_fourier_integral(setup):
    limit = setup.hydraulics.rated_current
    for amp in np.geomspace(0.3 * limit, 50 * limit, 25):
        want = fundamental(np.clip(amp * np.sin(THETA), -limit, limit)) / amp
        assert abs(saturation(amp, limit) - want) <= TOL * abs(want), amp
        assert current_saturation(amp, setup.hydraulics) == saturation(amp, limit)


@pytest.mark.parametrize("breakaway", [1.0, 2.5])  # the default (no Stribeck drop) and the registry's plausible top
def test_friction_matches_its_fourier_integral(setup, breakaway):
    h = setup.hydraulics
    for v in np.geomspace(1e-2 * h.coulomb_velocity, 0.5, 30):
        force, _ = stribeck_friction(v * np.sin(THETA), h.coulomb_friction, breakaway, h.stribeck_velocity,
                                     h.coulomb_velocity)
        want = fundamental(force).real / v  # the odd memoryless law has no quadrature part
        got = friction(v, h.coulomb_friction, breakaway, h.stribeck_velocity, h.coulomb_velocity)
        assert abs(got - want) <= TOL * abs(want), (v, got, want)
        assert abs(fundamental(force).imag) <= 1e-9 * h.coulomb_friction
    assert seal_friction(0.1, h) == friction(0.1, h.coulomb_friction, h.breakaway_ratio, h.stribeck_velocity,
                                             h.coulomb_velocity)


def test_valve_reproduces_the_first_harmonic_of_its_flow(setup):
    """The two-input valve: K_q X - K_c P e^{j phi} against the first harmonic of the orifice law's load
    flow sampled over a period, at spool and load-pressure sines up to the 2 deg sweep's (spool near 1,
    ~20 MPa) and phases across the quadrant the loop produces; within 1 % of |Q_1|.  The null-point
    coefficients miss the large cases by far more (the test can tell)."""
    h, p_a, p_b = setup.hydraulics, None, None
    from engine_gimbal.sim.linear.linearize import linear_plant

    lp = linear_plant(setup.plant, h)
    p_a, p_b = lp.rest_pressures
    worst_null = 0.0
    for x_amp in (0.02, 0.2, 0.6, 0.95):
        for p_amp in (0.5e6, 5e6, 15e6, 20e6):
            for phi in np.radians([30.0, 60.0, 90.0, 120.0, 150.0]):
                x = x_amp * np.sin(THETA)
                p_l = p_amp * np.sin(THETA + phi)
                q_a, q_b = chamber_valve_flows(x, p_a + 0.5 * p_l, p_b - 0.5 * p_l, h.supply_pressure, h)
                want = fundamental(0.5 * (q_a - q_b))
                g = valve(x_amp, p_amp, phi, h, p_a, p_b)
                got = g.flow_gain * x_amp - g.flow_pressure * p_amp * np.exp(1j * phi)
                assert abs(got - want) <= TOL * abs(want), (x_amp, p_amp, np.degrees(phi), got, want)
                null = lp.valve.flow_gain * x_amp - lp.valve.flow_pressure * p_amp * np.exp(1j * phi)
                worst_null = max(worst_null, abs(null - want) / abs(want))
    assert worst_null > 0.1
