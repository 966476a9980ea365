"""A node's sim time from its own inputs' stamps instead of a /clock subscription of its own.

With `use_sim_time` rclpy's TimeSource subscribes every node to /clock and runs a Python callback per tick (200 Hz)
that deserialises the message and sets the node clock. The estimator, planner and controller read their node clock
only for their /diagnostics stamp, and the simulator stamps /clock and /joint_states of a tick with the same sim
time, one after the other: so a node that receives /joint_states (or /clock itself, raw) can set its clock from that
stamp and drop the TimeSource's subscription, which costs the simulator one delivery per tick and the node one
callback per tick. The node clock then reads the same sim time as with the TimeSource (the stamp of the newest tick
this node has received). Without `use_sim_time` nothing changes (wall time, no subscription); setting it at run
time keeps it so (the TimeSource's subscription is dropped again after each change).
"""

from __future__ import annotations

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from rclpy.time_source import CLOCK_TOPIC, USE_SIM_TIME_NAME, TimeSource

_MAX_TIME_NS = 1 << 63


class InputClock:
    """`advance(stamp_ns)` with every input that carries the tick's sim time; see the module docstring."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._clock = node.get_clock()
        self._drop_time_source_subscription()
        node.add_post_set_parameters_callback(self._on_parameters)

    def advance(self, stamp_ns: int) -> None:
        """The node clock reads `stamp_ns` of sim time from now on (as a /clock message with it would set it); a
        stamp no ROS time can hold (negative, past int64: a garbage input the node itself rejects or ignores) leaves
        it as it was instead of raising in the input's callback."""
        if self._clock.ros_time_is_active and 0 <= stamp_ns < _MAX_TIME_NS:  # type: ignore[attr-defined]
            self._clock.set_ros_time_override(Time(nanoseconds=stamp_ns))  # type: ignore[attr-defined]

    def advance_s(self, stamp_s: float) -> None:
        self.advance(round(stamp_s * 1e9))

    def _on_parameters(self, parameters: list[Parameter]) -> None:
        if any(p.name == USE_SIM_TIME_NAME for p in parameters):
            self._drop_time_source_subscription()  # the TimeSource subscribed again on the change

    def _drop_time_source_subscription(self) -> None:
        for subscription in list(self._node.subscriptions):
            owner = getattr(subscription.callback, "__self__", None)
            if subscription.topic_name == CLOCK_TOPIC and isinstance(owner, TimeSource):
                self._node.destroy_subscription(subscription)
