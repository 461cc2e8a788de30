"""The batched harmonic balance's parts against their one-matrix forms: the stacked plant
(LinearPlant.a_at_many) against a_at, the stacked matrix exponential (linear.loop.expm) against
scipy.linalg.expm, a stack of sampled plants against each one alone.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from engine_gimbal.hydraulics.describing import ValveGains
from engine_gimbal.sim.linear.balance import QuasiLinearLoop
from engine_gimbal.sim.linear.linearize import linear_plant
from engine_gimbal.sim.linear.loop import SampledPlant, expm
from engine_gimbal.sim.plant.setup import load_setup


def _loop(preset="paper", sets=()):
    setup = load_setup(preset=preset, sets=sets)
    return QuasiLinearLoop(setup, linear_plant(setup.plant, setup.hydraulics))


@pytest.fixture(scope="module")
def paper():
    return _loop()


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
