"""The Jazzy node entry-point shape shared by every executable."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from centauro_payload_walk.ros_env import apply_local_dds_defaults


def run_node(make_node: Callable[[], object], args: Sequence[str] | None = None, multithreaded: bool = False) -> int:
    """rclpy.init / spin / catch KeyboardInterrupt + ExternalShutdownException / destroy / try_shutdown."""
    apply_local_dds_defaults()
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor

    rclpy.init(args=list(args) if args is not None else sys.argv)
    node = None
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=2) if multithreaded else SingleThreadedExecutor()
        executor.add_node(node)  # type: ignore[arg-type]
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()  # type: ignore[attr-defined]
        rclpy.try_shutdown()
    return 0
