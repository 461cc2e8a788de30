"""Shared fixtures: the committed models, loaded once per session.

The checkout root comes off sys.path before anything of the project is imported: `python -m pytest`
puts the working folder there, and with it the bare folder names `control`, `sim` and `hydraulics`
would shadow python-control (installed with the test extra) and hide a stray bare import. The suite
imports `engine_gimbal` exactly as an installed user does.
"""

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path[:] = [p for p in sys.path if Path(p or os.curdir).resolve() != REPO]

from sweep_jobs import dense_job  # noqa: E402

from engine_gimbal import resources  # noqa: E402
from engine_gimbal.sim.frequency.sweep import resolve, run_sweep  # noqa: E402
from engine_gimbal.sim.plant.setup import load_setup  # noqa: E402


def pytest_addoption(parser):
    parser.addoption("--engine", choices=("compiled", "reference"), default="compiled",
                     help="the co-simulation the physics tests run on (default compiled; the kernel's equality "
                          "tests compare both whatever this says)")


@pytest.fixture(scope="session")
def engine(request) -> str:
    """The co-simulation engine the physics tests run on (pytest --engine, default compiled)."""
    return request.config.getoption("--engine")


@pytest.fixture(scope="session")
def setup6():
    return load_setup()


@pytest.fixture(scope="session")
def setup4():
    return load_setup(resources.model_path(4))


@pytest.fixture(scope="session")
def dense_sweep(engine):
    """dense_sweep(order): the uncompensated 0.1 deg --dense sweep of a model, run once per session and
    shared by the resonance and identification tests (synthetic data)."""
    cache = {}

    def get(order: int):
        if order not in cache:
            cache[order] = run_sweep(resolve(dense_job(order)), engine=engine)
        return cache[order]

    return get


@pytest.fixture(scope="session")
def calibrated4():
    """The full 4th-order calibration (the committed model's fit) with the default configuration, run
    once per session."""
    from engine_gimbal.sim.calibration.calibrate import calibrate
    from engine_gimbal.sim.config import load_config

    return calibrate(4, load_config().hydraulics)


@pytest.fixture(scope="session")
def config_with(tmp_path_factory):
    """config_with((old, new), ...): a copy of the default configuration with lines replaced (each old
    text must occur), as a path."""
    folder = tmp_path_factory.mktemp("configs")
    made = []

    def make(*edits):
        text = resources.default_config().read_text()
        for old, new in edits:
            assert old in text, old
            text = text.replace(old, new, 1)
        path = folder / f"config{len(made)}.toml"
        path.write_text(text)
        made.append(path)
        return path

    return make
