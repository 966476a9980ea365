"""Test-wide setup: DDS stays on this machine, each pytest run gets its own ROS domain."""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def rclpy_session() -> Iterator[None]:
    """rclpy initialised once for the whole run (node tests share one process and one domain)."""
    import rclpy

    rclpy.init()
    yield
    rclpy.try_shutdown()


class SpinningExecutor:
    """A MultiThreadedExecutor spinning in a background thread; add nodes, wait for conditions."""

    def __init__(self) -> None:
        from rclpy.executors import MultiThreadedExecutor

        self.executor = MultiThreadedExecutor(num_threads=4)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def add(self, node):  # type: ignore[no-untyped-def]
        self.executor.add_node(node)
        return node

    @staticmethod
    def wait_for(predicate: Callable[[], bool], timeout_s: float, what: str = "condition") -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return
            time.sleep(0.01)
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")

    def shutdown(self) -> None:
        for node in list(self.executor.get_nodes()):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown(timeout_sec=2.0)


@pytest.fixture
def spinner(rclpy_session: None) -> Iterator[SpinningExecutor]:
    executor = SpinningExecutor()
    yield executor
    executor.shutdown()
