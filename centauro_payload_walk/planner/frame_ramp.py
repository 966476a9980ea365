"""The gait frame's speed ramping up to the command after walking starts backwards or reverses (ROS-free).

The footholds are the nominal offsets around the gait frame at each foot's mid-stance (planner.footsteps). A frame
that takes the command at once asks the legs that lift last in the first crawl cycle for catch-up steps: at Table III
timing and 0.05 m/s 0.20, 0.28, 0.35 and 0.43 m against the 0.30 m stride after it, while the CoM, starting from
rest, lags the frame. Along a linear ramp of one crawl cycle the first cycle's steps are 0.07-0.28 m.

The ramp scales all three components of the command alike, so the frame runs along the same path as at the full
command, only later: its pose at t is the constant-command pose after the time `elapsed_s` gives, exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from centauro_payload_walk.errors import InputError


@dataclass(frozen=True)
class FrameRamp:
    """The frame's speed as a share of the command: 0 at `start_s`, rising linearly to 1 at start_s + duration_s."""

    start_s: float
    duration_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_s) and math.isfinite(self.duration_s) and self.duration_s >= 0.0):
            raise InputError(f"ramp start and duration must be finite, duration >= 0; got {self.start_s}, "
                             f"{self.duration_s}")

    def share(self, time_s: float) -> float:
        if time_s <= self.start_s:
            return 0.0
        if time_s >= self.start_s + self.duration_s:
            return 1.0
        return (time_s - self.start_s) / self.duration_s

    def _at_full_command_s(self, time_s: float) -> float:
        """How long at the full command takes the frame as far as the ramp does from start_s to `time_s`."""
        t = max(0.0, time_s - self.start_s)
        if t >= self.duration_s:
            return t - 0.5 * self.duration_s
        return 0.5 * t * t / self.duration_s

    def elapsed_s(self, from_s: float, to_s: float) -> float:
        """The time at the full command that moves the frame as far as the ramp does from `from_s` to `to_s`."""
        return self._at_full_command_s(to_s) - self._at_full_command_s(from_s)
