"""Hydraulic actuator: servo-valve, two chambers, friction.  Knows nothing of MuJoCo.

The chamber ODE is a plain function of (state, inputs, frozen parameters); all arrays are
vectorized over independent instances (shape (N,)).  SI units throughout.  `describing` holds the
describing functions of the current limit, the seal friction and the valve (the actuator at an amplitude).
"""

from . import describing
from .actuator import Stepper, chamber_flows, derivatives, holding_state, rest_pressure, rest_state, rod_force
from .linear import NullPointCoefficients, linearize, null_point_coefficients
from .params import HoldingStateError, HydraulicParams, HydraulicParamsError
from .state import HydraulicInputs, HydraulicState

__all__ = [
    "describing",
    "HydraulicParams",
    "HydraulicParamsError",
    "HoldingStateError",
    "HydraulicInputs",
    "HydraulicState",
    "Stepper",
    "chamber_flows",
    "derivatives",
    "holding_state",
    "rest_pressure",
    "rod_force",
    "rest_state",
    "NullPointCoefficients",
    "null_point_coefficients",
    "linearize",
]
