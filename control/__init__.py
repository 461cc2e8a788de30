"""Discrete-time controller of the TVC actuator (Zhao et al., Sec. 3, Eq. 20-27, Fig. 12-13).

Signals and scaling: error e = X_c - X_p in metres of rod travel; the controller output v is in
metres too. The simulator converts v into valve current i = v K_o A_p / K_qi, so at null the rod
velocity is K_o v and the rod-loop gain is K_o times the proportional factor. K_i is in 1/s, K_d and
K_f in s (K_f = 1/K_o would be perfect velocity feedforward), K_dpf in m/Pa. Every block runs once
per control cycle h (default 1 ms), is vectorized over N independent instances (arrays of shape
(N,)), keeps explicit state and knows nothing of MuJoCo or hydraulics.

Modules: ``notch`` (Eq. 20), ``pid`` (Eq. 21-25), ``feedforward`` (Eq. 26-27), ``dpf`` (Fig. 13),
``controller`` (Fig. 12, the simulator's seam), ``presets`` (TOML presets), ``describing``
(describing functions of the gain band, the Eq. 25 taper and the command's rate limit), ``sos`` and
``derivative`` (discrete building blocks), ``errors``.
"""

from . import describing
from .command import CommandLimiter, rod_command
from .controller import SIGNAL_NAMES, CombinedController, Controller, LinearResponse, ProportionalController
from .dpf import DpfParams, DynamicPressureFeedback
from .errors import ConfigError, ControlError, ParameterError, ShapeError, UnknownKeyError, UnknownPresetError
from .feedforward import (
    InverseModelFeedforward,
    InverseModelParams,
    NoiseAmplification,
    VelocityFeedforward,
    VelocityFeedforwardParams,
    noise_amplification,
)
from .notch import NotchNetwork, NotchSection
from .pid import NonlinearPid, PidParams, PidTerms
from .presets import ControllerSpec, build_controller, load_presets, preset_names, select_preset
from .sos import SosFilter

__all__ = [
    "describing",
    "CommandLimiter",
    "rod_command",
    "SIGNAL_NAMES",
    "CombinedController",
    "Controller",
    "LinearResponse",
    "ProportionalController",
    "DpfParams",
    "DynamicPressureFeedback",
    "ConfigError",
    "ControlError",
    "ParameterError",
    "ShapeError",
    "UnknownKeyError",
    "UnknownPresetError",
    "InverseModelFeedforward",
    "InverseModelParams",
    "NoiseAmplification",
    "VelocityFeedforward",
    "VelocityFeedforwardParams",
    "noise_amplification",
    "NotchNetwork",
    "NotchSection",
    "NonlinearPid",
    "PidParams",
    "PidTerms",
    "ControllerSpec",
    "build_controller",
    "load_presets",
    "preset_names",
    "select_preset",
    "SosFilter",
]
