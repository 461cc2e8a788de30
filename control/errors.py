"""Exceptions of the controller package.

All subclass ``ValueError``: they report bad values (a parameter, an input shape, a config table),
and every message says what was expected and what arrived, on one line.
"""

__all__ = [
    "ControlError",
    "ParameterError",
    "ShapeError",
    "ConfigError",
    "UnknownKeyError",
    "UnknownPresetError",
]


class ControlError(ValueError):
    """Base class of every error raised by ``control``."""


class ParameterError(ControlError):
    """A block parameter outside its valid range (non-positive frequency, above Nyquist, ...)."""


class ShapeError(ControlError):
    """A ``step()`` input whose shape is not ``(n_instances,)``."""


class ConfigError(ControlError):
    """A malformed ``[control]`` configuration table (wrong type, missing key, ...)."""


class UnknownKeyError(ConfigError):
    """A key the ``[control]`` schema does not know; unknown keys are never ignored."""


class UnknownPresetError(ConfigError):
    """A preset name that is not defined in ``[control.presets]``."""
