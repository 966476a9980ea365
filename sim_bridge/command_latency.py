"""The command of tick k drives the robot from the step at tick k + latency_ticks on (ROS-free).

On the robot the measurement of tick k goes to the controller and its command comes back to the drives one tick
later (EtherCAT cycle): the loop has one tick of latency by design, and the controller has a whole period to
answer. `command_latency_ticks` (config/shared.yaml) models it in the headless runner, in lockstep (the simulator
then steps tick k + 1 while the controller computes tick k's command: sim_bridge/lockstep.py) and in real time. It
walks because the controller tracks the reference its latency calls for (controller/reference.py
`reference_stamp_s`: before that, one tick of latency fell at 10.6 s in 30 s of headless test-1 reactive while two
ticks walked, see there); the default stays 0 (why: config/shared.yaml).
The queue keeps the commands that arrived, by stamp, and hands out the one due: the newest stamped at or before
tick - latency_ticks (an older one when the due one is late, which counts as missed; a newer one is never used
early, so the latency stays fixed).
"""

from __future__ import annotations

from collections import deque

from centauro_payload_walk.controller.reference import MAX_COMMAND_LATENCY_TICKS as MAX_LATENCY_TICKS
from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.sensor_samples import JointCommand

_SAME_STAMP_S = 1e-6


class CommandLatency:
    """The commands waiting for their step; `due(tick_s)` is what the step from `tick_s` on applies."""

    def __init__(self, latency_ticks: int, control_period_s: float) -> None:
        if not 0 <= latency_ticks <= MAX_LATENCY_TICKS:
            raise ConfigError("command_latency_ticks", f"must be in [0, {MAX_LATENCY_TICKS}], got {latency_ticks}")
        if control_period_s <= 0.0:
            raise ConfigError("control_period", f"must be positive, got {control_period_s}")
        self.latency_ticks = latency_ticks
        self.control_period_s = control_period_s
        self._waiting: deque[JointCommand] = deque()  # ascending stamps

    def offer(self, command: JointCommand) -> None:
        """A command arrived; one not newer than the last one kept replaces nothing and is dropped."""
        if self._waiting and command.stamp_s <= self._waiting[-1].stamp_s + _SAME_STAMP_S:
            return
        self._waiting.append(command)

    def due_stamp_s(self, tick_s: float) -> float:
        """Stamp of the command the step from `tick_s` should apply."""
        return tick_s - self.latency_ticks * self.control_period_s

    def due(self, tick_s: float) -> JointCommand | None:
        """The newest command stamped at or before the due stamp (older ones are dropped); None if there is none
        (nothing arrived yet, or every waiting command is for a later step)."""
        limit = self.due_stamp_s(tick_s) + _SAME_STAMP_S
        chosen = None
        while self._waiting and self._waiting[0].stamp_s <= limit:
            chosen = self._waiting.popleft()
        return chosen

    def clear(self) -> None:
        self._waiting.clear()
