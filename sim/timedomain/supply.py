"""Supply-pressure histories: prescribed P_s(t) in Pa (no pump, line or accumulator dynamics)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from engine_gimbal.jitable import jitable


class SupplyProfile(Protocol):
    def __call__(self, t: float) -> float: ...


@dataclass(frozen=True)
class ConstantSupply:
    pressure: float  # Pa

    def __call__(self, t: float) -> float:
        return self.pressure


@jitable
def supply_change_at(t, start, end, t0, duration):
    """`start` until t0, then linearly to `end` over `duration`, then `end` (Pa, s; t a scalar)."""
    if t <= t0:
        return start
    if t >= t0 + duration:
        return end
    return start + (end - start) * (t - t0) / duration


@dataclass(frozen=True)
class SupplyChange:
    """`start` until t0, then linearly to `end` over `duration`, then `end` (Pa, s): a start-up ramp
    (start the reservoir pressure, end nominal) or a supply loss (start nominal, end the remaining level)."""

    start: float
    end: float
    t0: float
    duration: float

    def __call__(self, t: float) -> float:
        return supply_change_at(t, self.start, self.end, self.t0, self.duration)


def startup_ramp(reservoir: float, pressure: float, duration: float) -> SupplyChange:
    """Supply from the reservoir pressure at t = 0 (the pump at rest: the line stands at the return
    pressure, never at vacuum) to `pressure` (Pa) over `duration` (s)."""
    return SupplyChange(reservoir, pressure, 0.0, duration)


def supply_loss(pressure: float, t_loss: float, level: float, duration: float = 0.05) -> SupplyChange:
    """Supply at `pressure` until t_loss, then down to `level` over `duration` (Pa, s)."""
    return SupplyChange(pressure, level, t_loss, duration)
