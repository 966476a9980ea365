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
    """Spins each added node in its own SingleThreadedExecutor thread; wait for conditions with `wait_for`.

    One executor per node: rclpy's MultiThreadedExecutor with several nodes in one process stalls lockstep
    round trips by hundreds of milliseconds, single-threaded executors do not.
    """

    def __init__(self) -> None:
        self._executors: list = []
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()

    def add(self, node):  # type: ignore[no-untyped-def]
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor()
        executor.add_node(node)
        thread = threading.Thread(target=self._spin, args=(executor,), daemon=True)
        thread.start()
        self._executors.append(executor)
        self._threads.append(thread)
        return node

    @staticmethod
    def wait_for(predicate: Callable[[], bool], timeout_s: float, what: str = "condition") -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return
            time.sleep(0.01)
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")

    def set_parameters(self, client, atomic: bool = False, **values: object) -> list:  # type: ignore[no-untyped-def]
        """Set parameters through an AsyncParameterClient; one SetParametersResult per value (one if atomic)."""
        from rclpy.parameter import Parameter

        parameters = [Parameter(name, value=value) for name, value in values.items()]
        future = client.set_parameters_atomically(parameters) if atomic else client.set_parameters(parameters)
        self.wait_for(future.done, 10.0, f"parameter set {sorted(values)}")
        result = future.result()
        return [result.result] if atomic else list(result.results)

    def _spin(self, executor) -> None:  # type: ignore[no-untyped-def]
        while not self._stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    def shutdown(self) -> None:
        nodes = [node for executor in self._executors for node in executor.get_nodes()]  # shutdown() forgets them
        # The spin threads end before their executors go: an executor shut down under a thread still in a callback
        # destroyed the guard condition that callback's handler then triggered (InvalidHandle in the thread).
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=30.0)
        for executor in self._executors:
            executor.shutdown(timeout_sec=30.0)
        for node in nodes:  # a node left alive keeps its services on the graph, answering nothing, for later tests
            node.destroy_node()


@pytest.fixture
def spinner(rclpy_session: None) -> Iterator[SpinningExecutor]:
    executor = SpinningExecutor()
    yield executor
    executor.shutdown()
