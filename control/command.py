"""Command side: gimbal angle to rod position through the geometry, with stroke and rate limits.

The command arrives as a gimbal angle theta_c (rad inside; degrees only at the edges).  The clevis
sits at arm R level with the gimbal axis and the actuator line is perpendicular to the arm at zero
angle, so the rod travel that tilts the engine by theta is X_c = R sin(theta).  The limiter then
clips X_c to the stroke limit and its change per control cycle to rate_limit * h (both in m, m/s),
vectorized over instances with explicit state.
"""

import numpy as np

from engine_gimbal.jitable import clip, jitable, sin

from ._checks import instance_array, instance_count, positive

__all__ = ["rod_command", "CommandLimiter", "limit_command"]


@jitable
def rod_command(angle_rad, arm_m: float):
    """Rod position X_c (m from mid-stroke) for a gimbal angle (rad) at arm R (m)."""
    return arm_m * sin(angle_rad)


@jitable
def limit_command(x_c, last, stroke_limit, step_limit):
    """X_c clipped to +/- stroke_limit, then its change from `last` to +/- step_limit (m per cycle)."""
    x = clip(x_c, -stroke_limit, stroke_limit)
    return last + clip(x - last, -step_limit, step_limit)


class CommandLimiter:
    """Clips X_c to +/- stroke_limit_m and its rate to rate_limit_m_s (per control cycle dt)."""

    def __init__(self, stroke_limit_m: float, rate_limit_m_s: float, dt: float, n_instances: int = 1):
        self.stroke_limit = positive(stroke_limit_m, "stroke_limit_m", " m")
        self.rate_limit = positive(rate_limit_m_s, "rate_limit_m_s", " m/s")
        self.dt = positive(dt, "dt", " s")
        self.n_instances = instance_count(n_instances)
        self.reset()

    def reset(self) -> None:
        """Back to the rod at mid-stroke (the co-simulation's start)."""
        self._last = np.zeros(self.n_instances)

    def step(self, x_c) -> np.ndarray:
        x = limit_command(instance_array(x_c, self.n_instances, "x_c"), self._last, self.stroke_limit,
                          self.rate_limit * self.dt)
        self._last = x
        return x
