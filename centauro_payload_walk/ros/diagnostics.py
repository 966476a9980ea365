"""One DiagnosticStatus per node on /diagnostics, and rate-limited logging of rejected inputs."""

from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from centauro_payload_walk.contract import topic_name
from centauro_payload_walk.loop_stats import LoopStats


class NodeDiagnostics:
    """Publishes `stats` plus `extra()` key/values at `rate_hz` (wall clock, so it reports even if sim time stalls)."""

    def __init__(
        self,
        node: Node,
        stats: LoopStats,
        extra: Callable[[], dict[str, object]] | None = None,
        rate_hz: float = 1.0,
    ) -> None:
        self._node = node
        self.stats = stats
        self._extra = extra
        self._level = DiagnosticStatus.OK
        self._message = "ok"
        self._last_reject_log_ns = 0
        self._publisher = node.create_publisher(DiagnosticArray, topic_name("diagnostics"), 10)
        from rclpy.clock import Clock, ClockType

        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(1.0 / rate_hz, self.publish, clock=self._wall)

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
        status = DiagnosticStatus(
            level=self._level,
            name=self._node.get_fully_qualified_name(),
            message=self._message,
            hardware_id="centauro_sim",
            values=[KeyValue(key=k, value=_format(v)) for k, v in values.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)


def _format(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
