"""Shared fixtures: the committed models, loaded once per session."""

from pathlib import Path

import pytest

from sim.plant import load_setup

REPO = Path(__file__).resolve().parent.parent
MODEL_6TH = REPO / "models" / "engine_gimbal.xml"
MODEL_4TH = REPO / "models" / "engine_gimbal_4th.xml"


@pytest.fixture(scope="session")
def setup6():
    return load_setup(MODEL_6TH)


@pytest.fixture(scope="session")
def setup4():
    return load_setup(MODEL_4TH)
