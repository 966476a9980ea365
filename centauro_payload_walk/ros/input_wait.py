"""A step that needs an upstream output of an earlier tick which has not arrived yet: held until it does.

In lockstep the simulator publishes tick k+1 only after the outputs due at tick k arrived (sim_bridge/lockstep.py),
so what a step needs was published before the sensors that trigger it, and the node normally has it. DDS does not
order deliveries across topics, though: the sensors of tick k+1 can overtake the upstream output of tick k on their
way to this node. Holding the step until that output arrives keeps the result that of the headless runner's data
flow; it is rare and short (the output is already on its way). Liveness: a step that waited `wait_s` of wall clock
goes on with what the node has (counted late) and the input is marked absent: later steps do not wait for it until
it publishes again, so a dead upstream node costs one wait, not one per step. `wait_s` = 0 (real-time mode): never
hold, every step uses the newest input.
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
    "lockstep: wall-clock wait for an upstream output of an earlier tick that has not arrived; after it the input "
    "counts as absent until it publishes again; 0 = never wait (real-time mode) [s]",
    0.0,
    5.0,
)

SENSOR_TIMEOUT_PARAM = ParamSpec(
    "sensor_timeout_s",
    "wall clock without /joint_states after the first one: degraded mode no_joint_states (the simulator, hence "
    "sim time, stopped) [s]",
    0.05,
    600.0,
)


class InputWait:
    """At most one held step: runs when an input stamped in [needed_s, before_s) is offered, or after `wait_s`."""

    def __init__(self, node: Node, wait_s: float) -> None:
        self._node = node
        self.wait_s = wait_s
        self.late_steps = 0  # steps that went on without their input
        self.held_steps = 0  # steps held for an input that had not arrived yet
        self.absent = False  # the input missed a wait and has not published since
        self._step: Callable[[], None] | None = None
        self._needed_s = 0.0
        self._before_s = math.inf
        self._timer: Timer | None = None
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)

    def hold(self, needed_s: float, step: Callable[[], None], before_s: float = math.inf) -> None:
        """Run `step` once an input stamped in [needed_s, before_s) arrives; a step still held goes on first."""
        self.release()
        if self.wait_s <= 0.0 or self.absent:
            self.late_steps += 1
            step()
            return
        self.held_steps += 1
        self._step, self._needed_s, self._before_s = step, needed_s, before_s
        self._timer = self._node.create_timer(self.wait_s, self.release, clock=self._wall)

    def offer(self, stamp_s: float) -> None:
        """An input stamped `stamp_s` arrived: the held step runs if it waits for that one."""
        self.absent = False
        if self._step is not None and self._needed_s <= stamp_s < self._before_s:
            self._run()

    def release(self) -> None:
        """The held step goes on now with what the node has (the wait ran out, or the graph moved on)."""
        if self._step is not None:
            self.late_steps += 1
            self.absent = True
            self._run()

    def cancel(self) -> None:
        """Drop the held step (its run is gone, e.g. the simulator was reset)."""
        self._stop_timer()
        self._step = None
        self.absent = False

    def _run(self) -> None:
        self._stop_timer()
        step, self._step = self._step, None
        if step is not None:
            step()

    def _stop_timer(self) -> None:
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None
