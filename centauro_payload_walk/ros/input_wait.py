"""Lockstep across the node graph: a step held until the upstream output it needs arrives, at most a wall-clock wait.

In lockstep the simulator waits for every tick's command, so the output of the previous step of an upstream node
always comes; how soon depends on CPU load. Holding the step for it makes the result independent of the load (the
data flow of sim_bridge/headless_runner.py); the wall-clock bound keeps a dead or stalled upstream node from stopping
the graph: the step then goes on with what the node has, counted as late.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.timer import Timer

from centauro_payload_walk.ros.parameters import ParamSpec

INPUT_WAIT_PARAM = ParamSpec(
    "input_wait_s",
    "wall-clock wait for the upstream output of the previous step before a step goes on without it; "
    "0 = do not wait [s]",
    0.0,
    5.0,
)


class InputWait:
    """At most one held step: runs when an input stamped in [needed_s, before_s) is offered, or after `wait_s`."""

    def __init__(self, node: Node, wait_s: float) -> None:
        self._node = node
        self.wait_s = wait_s
        self.late_steps = 0  # steps that went on without their input
        self._step: Callable[[], None] | None = None
        self._needed_s = 0.0
        self._before_s = math.inf
        self._timer: Timer | None = None
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)

    def hold(self, needed_s: float, step: Callable[[], None], before_s: float = math.inf) -> None:
        """Run `step` once an input stamped in [needed_s, before_s) arrives; a step still held goes on first."""
        self.release()
        if self.wait_s <= 0.0:
            self.late_steps += 1
            step()
            return
        self._step, self._needed_s, self._before_s = step, needed_s, before_s
        self._timer = self._node.create_timer(self.wait_s, self.release, clock=self._wall)

    def offer(self, stamp_s: float) -> None:
        """An input stamped `stamp_s` arrived: the held step runs if it waits for that one."""
        if self._step is not None and self._needed_s <= stamp_s < self._before_s:
            self._run()

    def release(self) -> None:
        """The held step goes on now with what the node has (the wait ran out, or the graph moved on)."""
        if self._step is not None:
            self.late_steps += 1
            self._run()

    def cancel(self) -> None:
        """Drop the held step (its run is gone, e.g. the simulator was reset)."""
        self._stop_timer()
        self._step = None

    def _run(self) -> None:
        self._stop_timer()
        step, self._step = self._step, None
        if step is not None:
            step()

    def _stop_timer(self) -> None:
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
