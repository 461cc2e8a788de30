"""Domain errors of the simulator.  Each says what was expected and what arrived, in one line."""


class InputError(ValueError):
    """Bad user input: a file, a configuration value, an option.  The CLI exits with code 2."""


class ConfigError(InputError):
    """A configuration file is missing, malformed, or holds an unknown or out-of-range key."""


class ModelError(InputError):
    """An MJCF model is missing, malformed, or lacks a required named element."""
