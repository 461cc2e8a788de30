"""The batched harmonic balance (linear.balance.QuasiLinearLoop.balance_many) and its parts against the
one-frequency forms: balance_many per frequency against balance, the stacked plant (LinearPlant.a_at_many)
against a_at, the stacked matrix exponential (linear.loop.expm) against scipy.linalg.expm, a stack of
sampled plants against each one alone, the batched undriven loop (linear.limitcycle) against one
frequency.

Tolerance of the balances, 1e-8 relative: both run the same iteration per frequency, so they differ only
by the rounding of the batched linear algebra (the stack's one balancing similarity and squaring count,
stacked solves), some 1e-13 in the plant's responses, carried through the iteration (measured: 4e-12 on
the sweep's grid, 1e-11 in the relaxed case below, 7e-10 near the Nyquist frequency, where the small
responses are differences of large terms).  That is well below the balance's own stopping tolerance
BALANCE_TOL = 1e-7, so an iteration that stopped one step apart (a change straddling BALANCE_TOL) would
show; the iteration counts are asserted equal as well.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from engine_gimbal.hydraulics.describing import ValveGains
from engine_gimbal.sim.config import Setting
from engine_gimbal.sim.frequency.sweep import DEFAULT_FREQUENCIES
from engine_gimbal.sim.linear import balance as balance_module
from engine_gimbal.sim.linear.balance import (
    QuasiLinearLoop,
    entry,
    gimbal_sine_fundamental,
    injection_amplitude,
    take,
)
from engine_gimbal.sim.linear.limitcycle import undriven, undriven_many
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.linear.loop import SampledPlant, expm
from engine_gimbal.sim.plant.setup import load_setup

REL = 1e-8  # balance_many against balance (see the module docstring)
AMPLITUDE_DEG = 0.5  # the sweep's default


def _loop(preset="paper", sets=()):
    setup = load_setup(preset=preset, sets=sets)
    return QuasiLinearLoop(setup, linear_plant(setup.plant, setup.hydraulics))


@pytest.fixture(scope="module")
def paper():
    return _loop()


def _command(loop, amplitude_deg):
    return gimbal_sine_fundamental(np.radians(amplitude_deg), loop.setup.plant.arm)


def _injection(loop, amplitude_deg):
    return injection_amplitude(loop.setup.plant.arm, np.radians(amplitude_deg), loop.current_per_metre)


def _relative(a, b) -> float:
    """|a - b| / |b| (0 when both are 0)."""
    return 0.0 if a == b else abs(a - b) / max(abs(b), 1e-300)


def _worst(many, single) -> float:
    """The largest relative difference between two balances at one frequency (amplitudes, gains, phasors,
    loop gain; the valve's phase in rad), after checking what must match exactly."""
    assert many.omega_rad_s == single.omega_rad_s
    assert (many.iterations, many.converged) == (single.iterations, single.converged)
    a, b = many.amplitudes.as_dict(), single.amplitudes.as_dict()
    phase = "load_pressure_phase_rad"
    diffs = [abs(a.pop(phase) - b.pop(phase))] + [_relative(a[k], b[k]) for k in a]
    g, h = many.gains.as_dict(), single.gains.as_dict()
    diffs += [abs(g.pop("command_phase_deg") - h.pop("command_phase_deg")) * np.pi / 180]
    diffs += [_relative(g[k], h[k]) for k in g if h[k] is not None]
    assert many.phasors.keys() == single.phasors.keys()
    diffs += [_relative(many.phasors[k], single.phasors[k]) for k in single.phasors]
    return max(diffs + [_relative(many.loop_gain, single.loop_gain)])


def _assert_balances_agree(loop, omega, command_m=0.0, injection_a=0.0):
    omega = np.asarray(omega, float)
    command = np.broadcast_to(command_m, omega.shape)
    injection = np.broadcast_to(injection_a, omega.shape)
    many = loop.balance_many(omega, command_m, injection_a)
    assert len(many) == len(omega)
    worst = max(_worst(m, loop.balance(float(w), float(c), float(i)))
                for m, w, c, i in zip(many, omega, command, injection))
    assert worst < REL, worst
    return many


def test_balance_many_is_balance_at_each_frequency_under_the_sweeps_command(paper):
    many = _assert_balances_agree(paper, DEFAULT_FREQUENCIES, _command(paper, AMPLITUDE_DEG))
    assert all(b.converged for b in many)


def test_balance_many_is_balance_under_the_injection_twin(paper):
    many = _assert_balances_agree(paper, DEFAULT_FREQUENCIES, injection_a=_injection(paper, AMPLITUDE_DEG))
    assert all(b.converged and b.phasors["x_c"] == 0 for b in many)


def test_balance_many_takes_one_command_per_frequency_with_a_delay():
    """One command amplitude per frequency (0.1 to 2 deg), on a loop with a computation delay of 0.4
    cycles (the modified z-transform's two holds), at repeated frequencies too."""
    loop = _loop(sets=(Setting.parse("control.delay_s=0.0004"),))
    omega = np.array([2.0, 20.0, 60.0, 60.0, 120.0, 160.0])
    _assert_balances_agree(loop, omega, [_command(loop, a) for a in np.geomspace(0.1, 2.0, len(omega))])


def test_balance_many_follows_each_frequencys_own_relaxation(paper, monkeypatch):
    """A large injection (5 deg) near the 90 rad/s resonance: the iteration stalls and relaxes to the
    second level (a quarter step) at 86-88 rad/s and converges after hundreds of iterations, while
    92 rad/s stays on the first; balanced together, each follows its own course."""
    steps = []
    relaxed_step = balance_module.relaxed_step

    def spy(old, new, step):
        steps.append(np.min(step))
        return relaxed_step(old, new, step)

    monkeypatch.setattr(balance_module, "relaxed_step", spy)
    many = _assert_balances_agree(paper, [86.0, 87.0, 88.0, 92.0], injection_a=_injection(paper, 5.0))
    assert min(steps) == balance_module.RELAXATION[1]
    assert all(b.converged for b in many) and min(b.iterations for b in many[:3]) > 200 > many[3].iterations


def test_channels_and_loop_gain_are_the_batched_balances(paper):
    omega, command = np.array([10.0, 90.0]), _command(paper, AMPLITUDE_DEG)
    channels, driven, injected = paper.channels(omega, command, _injection(paper, AMPLITUDE_DEG))
    assert max(_worst(d, s) for d, s in zip(driven, paper.balance_many(omega, command))) == 0.0
    np.testing.assert_array_equal(channels["open_loop_direct"], [b.loop_gain for b in injected])
    np.testing.assert_array_equal(paper.loop_gain(omega, command), [b.loop_gain for b in driven])


def _coefficients(plant, k, seed=1):
    """k sets of (valve, seal damping, bearing damping) over the range a balance visits and beyond."""
    rng = np.random.default_rng(seed)
    valve = ValveGains(plant.valve.flow_gain * rng.uniform(0.3, 1.5, k),
                       plant.valve.flow_pressure * rng.uniform(0.0, 50.0, k))
    return valve, rng.uniform(0.0, 5e4, k), rng.uniform(0.0, 2e3, k)


def test_a_at_many_is_a_at(paper):
    plant = paper.plant
    valve, seal, bearing = _coefficients(plant, 30)
    many = plant.a_at_many(valve, seal, bearing)
    one = np.array([plant.a_at(ValveGains(q, c), s, b)
                    for q, c, s, b in zip(valve.flow_gain, valve.flow_pressure, seal, bearing)])
    assert many.shape == one.shape
    np.testing.assert_allclose(many, one, rtol=1e-12, atol=0.0)


def test_stacked_expm_is_scipys(paper):
    """The ZOH blocks [[A h, B h], [0, 0]] of 30 plants (and over 10 h, 4 more squarings) against
    scipy.linalg.expm one by one, in the stack's balanced coordinates (an entry relative to the others
    of its row and column: the states span metres to megapascals, and a structurally zero entry is exactly
    zero here but not in scipy's): within 1e-12 at h (measured 1.3e-13), 1e-10 at 10 h (5e-12)."""
    plant = paper.plant
    a = plant.a_at_many(*_coefficients(plant, 30))
    n, b = a.shape[-1], plant.small_signal.b
    for tau, tol in ((paper.h, 1e-12), (10 * paper.h, 1e-10)):
        block = np.zeros((len(a), n + 1, n + 1))
        block[:, :n, :n], block[:, :n, n:] = a * tau, b * tau
        got, want = expm(block), np.array([sla.expm(m) for m in block])
        _, (scale, _) = sla.matrix_balance(np.abs(block).max(axis=0), permute=False, separate=True)
        similar = scale[:, None] / scale[None, :]
        error = np.abs(got - want) / similar
        assert error.max() / np.abs(want / similar).max() < tol
        np.testing.assert_array_equal(expm(block[3]), expm(block[3:4])[0])  # one matrix is a stack of one


@pytest.mark.parametrize("delay_cycles", [0.0, 0.4, 1.3])
def test_a_stack_of_sampled_plants_evaluates_each_at_its_frequency(paper, delay_cycles):
    plant, h = paper.plant, paper.h
    a = plant.a_at_many(*_coefficients(plant, 6, seed=2))
    ss = plant.state_space_at()
    omega = np.geomspace(1.0, 0.9 * np.pi / h, len(a))
    stacked = SampledPlant.of(a, ss.b[:, 0], h, delay_cycles * h).response(ss.c, ss.d[:, 0], omega)
    alone = np.column_stack([SampledPlant.of(m, ss.b[:, 0], h, delay_cycles * h).response(ss.c, ss.d[:, 0], [w])
                             for m, w in zip(a, omega)])
    np.testing.assert_allclose(stacked, alone, rtol=1e-10, atol=0.0)


def test_undriven_many_is_undriven_at_each_frequency(paper):
    """The limit-cycle search's loop at a fixed error sine, batched over frequency: from the small signal
    against `undriven`, and from the gains of the amplitude below (the search's warm start) against the
    same start one frequency at a time."""
    omega, error = np.array([5.0, 53.0, 90.0, 300.0]), 2e-4
    values, gains, amps = undriven_many(paper, omega, error)
    for k, w in enumerate(omega):
        value, gain, amp = undriven(paper, float(w), error)
        assert _relative(values[k], value) < REL
        assert all(_relative(x, y) < REL for x, y in zip(entry(amps, k).as_dict().values(), amp.as_dict().values()))
        assert _relative(entry(gains, k).valve.flow_gain, gain.valve.flow_gain) < REL
    warm, _, _ = undriven_many(paper, omega, 3 * error, gains)
    for k in range(len(omega)):
        alone, _, _ = undriven_many(paper, omega[k:k + 1], 3 * error, take(gains, [k]))
        assert _relative(warm[k], alone[0]) < REL
