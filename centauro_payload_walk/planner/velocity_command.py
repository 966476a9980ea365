"""The walking command: body-frame planar velocity of the CoM reference (ROS-free)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from centauro_payload_walk.errors import InputError

COMMAND_TIMEOUT_S = 0.5  # older than this = stale = stand
_ZERO_TOLERANCE = 1e-4  # below this (m/s, rad/s) a command means "stand"


@dataclass(frozen=True)
class VelocityCommand:
    """Reference velocity in the pelvis (yaw) frame received at `stamp_s` (sim time)."""

    stamp_s: float
    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float

    def __post_init__(self) -> None:
        for name in ("stamp_s", "vx_mps", "vy_mps", "yaw_rate_radps"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise InputError(f"VelocityCommand.{name} is NaN or inf")
            object.__setattr__(self, name, value)

    def is_fresh(self, time_s: float) -> bool:
        return time_s - self.stamp_s <= COMMAND_TIMEOUT_S

    def is_active(self, time_s: float) -> bool:
        """Fresh and not zero: the robot should walk."""
        moving = max(abs(self.vx_mps), abs(self.vy_mps), abs(self.yaw_rate_radps)) > _ZERO_TOLERANCE
        return moving and self.is_fresh(time_s)
