"""Progress of a running node graph on a terminal: sim time from /clock against the scenario's duration.

On a terminal only (analysis/progress decides): elsewhere `wait` just sleeps and no ROS context is created.
The /clock subscription lives in a context of its own, so it never touches a caller's rclpy.init().
"""

from __future__ import annotations

import time
from typing import Any

from centauro_payload_walk.analysis.progress import StderrProgress
from centauro_payload_walk.contract import topic_name


class SimClockProgress:
    def __init__(self, what: str, total_sim_s: float | None) -> None:
        self._total_s = total_sim_s
        self._progress = StderrProgress(what, unit="s of sim", scale=1.0, quiet_for_s=0.0)
        self._latest_s = 0.0
        self._context: Any = None
        if total_sim_s is None or not self._progress.enabled:
            return
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock

        self._context = rclpy.Context()
        self._context.init()
        self._node = rclpy.create_node("payload_walk_progress", context=self._context)
        self._node.create_subscription(Clock, topic_name("clock"), self._on_clock, qos_profile_sensor_data)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)

    def _on_clock(self, msg: Any) -> None:
        self._latest_s = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def wait(self, timeout_s: float) -> None:
        """Sleeps `timeout_s`, updating the progress line meanwhile (if shown)."""
        if self._context is None:
            time.sleep(timeout_s)
            return
        self._executor.spin_once(timeout_sec=timeout_s)
        assert self._total_s is not None
        self._progress.update(min(self._latest_s, self._total_s), self._total_s)  # the graph runs on while it ends

    def close(self) -> None:
        self._progress.finish()
        if self._context is not None:
            self._executor.shutdown()
            self._node.destroy_node()
            self._context.try_shutdown()
            self._context = None
