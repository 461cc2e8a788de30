"""One engine's run in the physics tests, on either co-simulation engine (tests/conftest.py `engine`).

`run_one(engine, setup, seconds, ...)` runs one Instance (timedomain.batch) of `setup`'s plant: by
default as the tests' hand-built loops always did -- no command limiter, no computation delay -- with
the Instance fields given (command, supply, hydraulics, controller, ...) on top.
"""

from engine_gimbal.control import ControllerSpec
from engine_gimbal.sim.timedomain.batch import instance_of, run_instances

H = 1e-3  # control cycle, Table 1


def proportional(k_o: float, factor: float = 1.0) -> ControllerSpec:
    """A plain proportional controller: rod-loop gain k_o x factor (rad/s)."""
    return ControllerSpec("test", k_o, proportional_factor=factor)


def run_one(engine: str, setup, seconds: float, **values):
    """The InstanceRun of one instance of `setup` for `seconds` (whole control cycles)."""
    inst = instance_of(setup, int(round(seconds / H)), **{"limits": None, "delay_s": 0.0, **values})
    return run_instances([inst], H, engine, workers=1)[0]
