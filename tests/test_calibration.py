"""The committed models are the calibration's output, and the calibration is deterministic."""

import re

import pytest

from sim.calibrate import calibrate, comparison_table, header, within_tolerance
from sim.config import load_config
from sim.design import mjcf_text

from tests.conftest import MODEL_4TH

NUMBER = re.compile(r"-?\d+\.?\d*(?:e[-+]?\d+)?")


def test_4th_order_calibration_reproduces_committed_model():
    """Re-running the (fast) 4th-order fit gives the committed file's numbers (rel. 1e-6: BLAS rounding)."""
    hyd = load_config().hydraulics
    design = calibrate(4, hyd)
    text = mjcf_text(design, MODEL_4TH.stem, header(design, hyd))
    got = [float(x) for x in NUMBER.findall(text)]
    want = [float(x) for x in NUMBER.findall(MODEL_4TH.read_text())]
    assert len(got) == len(want)
    assert got == pytest.approx(want, rel=1e-6, abs=1e-12)


def test_calibrated_design_is_within_tolerance_and_deterministic():
    hyd = load_config().hydraulics
    a, b = calibrate(4, hyd), calibrate(4, hyd)
    assert a == b
    assert all(within_tolerance(*row[1:]) for row in comparison_table(a, hyd))
