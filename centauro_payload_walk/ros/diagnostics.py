"""One DiagnosticStatus per node on /diagnostics, rate-limited logging of rejected inputs, and the node's degraded
modes (centauro_payload_walk/degraded_modes.py): entered and left once each in the log, the worst active one sets
the status level and message, their counters go out as key/values."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from centauro_payload_walk.contract import topic_name
from centauro_payload_walk.degraded_modes import DegradedMode, DegradedModes, Level, SilenceDetector
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.rt_scheduling import PARAMETER as RT_PARAMETER
from centauro_payload_walk.rt_scheduling import scheduling_values

SENSOR_WATCH_PERIOD_S = 0.1  # wall clock


class NodeDiagnostics:
    """Publishes `stats` plus `extra()` key/values at `rate_hz` (wall clock, so it reports even if sim time stalls)."""

    def __init__(
        self,
        node: Node,
        stats: LoopStats,
        extra: Callable[[], dict[str, object]] | None = None,
        rate_hz: float = 1.0,
        modes: Sequence[DegradedMode] = (),
    ) -> None:
        self._node = node
        self.stats = stats
        self._extra = extra
        self.modes = DegradedModes(modes)
        self._wall_watches: dict[str, SilenceDetector] = {}
        self._started_wall_s = time.monotonic()
        self._level = DiagnosticStatus.OK
        self._message = "ok"
        self._last_reject_log_ns = 0
        self._publisher = node.create_publisher(DiagnosticArray, topic_name("diagnostics"), 10)
        from rclpy.clock import Clock, ClockType

        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(1.0 / rate_hz, self.publish, clock=self._wall)
        if any(mode.input == "joint_states" for mode in modes):
            node.create_timer(SENSOR_WATCH_PERIOD_S, self._check_wall_watches, clock=self._wall)

    def set_mode(self, name: str, active: bool, now_s: float) -> bool:
        """Mode `name` is (not) active at `now_s` (that mode's clock); True if it was entered or left just now."""
        event = self.modes.set(name, active, now_s)
        if event is None:
            return False
        logger = self._node.get_logger()
        mode = event.mode
        when = f"{event.at_s:.2f} s ({mode.clock} time)"
        if event.entered:
            text = f"degraded mode {mode.name} at {when}: {mode.input} silent; {mode.behaviour}"
            if mode.level >= Level.ERROR:  # one call site per severity: rclpy refuses to change it between calls
                logger.error(text)
            else:
                logger.warning(text)
        else:
            logger.info(f"left degraded mode {mode.name} at {when} after {event.lasted_s:.2f} s: {mode.input} is back")
        self.publish()  # at once, not at the next 1 Hz status
        return True

    def watch_wall(self, name: str, timeout_s: float) -> None:
        """Mode `name` turns active when `heard_wall(name)` was not called for `timeout_s` of wall clock (counted
        from the first call: before the input ever arrived the node is starting, not degraded)."""
        self._wall_watches[name] = SilenceDetector(timeout_s, 1.0)

    def heard_wall(self, name: str) -> None:
        watch = self._wall_watches[name]
        now = self._wall_s()
        watch.heard(now)
        if self.modes.is_active(name):
            self.set_mode(name, False, now)

    def _wall_s(self) -> float:
        """Wall clock since the node started [s] (the clock of its wall-clock modes)."""
        return time.monotonic() - self._started_wall_s

    def _check_wall_watches(self) -> None:
        now = self._wall_s()
        for name, watch in self._wall_watches.items():
            if watch.silent(now):
                self.set_mode(name, True, now)
            elif self.modes.is_active(name):
                self.set_mode(name, True, now)  # keeps its time counted

    def set_status(self, level: int, message: str) -> None:
        """level: DiagnosticStatus.OK / WARN / ERROR."""
        self._level = level
        self._message = message

    def reject(self, what: str, reason: str) -> None:
        """Count a dropped input; log at most once a second."""
        self.stats.reject()
        now_ns = self._wall.now().nanoseconds
        if now_ns - self._last_reject_log_ns >= 1_000_000_000:
            self._last_reject_log_ns = now_ns
            self._node.get_logger().warning(
                f"rejected {what}: {reason} ({self.stats.rejected_inputs} rejected so far)"
            )

    def publish(self) -> None:
        values: dict[str, object] = dict(self.stats.summary())
        if self._extra is not None:
            values.update(self._extra())
        values.update(self.modes.diagnostic_values())
        if self._node.has_parameter(RT_PARAMETER):  # declared once the process's nodes are built (node_main)
            # the policy the OS reports for this (the executor's) thread, beside the request
            values.update(scheduling_values(int(self._node.get_parameter(RT_PARAMETER).value)))
        degraded = self.modes.message()
        status = DiagnosticStatus(
            level=bytes([max(_level_number(self._level), int(self.modes.level))]),
            name=self._node.get_fully_qualified_name(),
            message=f"degraded: {degraded}" if degraded else self._message,
            hardware_id="centauro_sim",
            values=[KeyValue(key=k, value=_format(v)) for k, v in values.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)


def _level_number(level: bytes | int) -> int:
    return level[0] if isinstance(level, bytes) else int(level)


def _format(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
