"""The Jazzy node entry-point shape shared by every executable.

The executor is rclpy's EventsExecutor (C++ event queue; rclpy.experimental in 7.1.6): on the node graph it took
the executor's own Python work out of every callback (bench/profile_graph.py). Its `spin()` does not return when
the context shuts down (SIGINT/SIGTERM, rclpy 7.1.6: measured, it hangs), so the loop spins once at a time while the
context is ok; each `spin_once` waits at most `_SPIN_TIMEOUT_S` and returns as soon as one callback ran.

Signals: SIGINT/SIGTERM only set a flag that the loop reads between callbacks, so a shutdown never raises inside a
callback (KeyboardInterrupt there is logged by the EventsExecutor as a fatal callback error with its traceback, and
the SingleThreadedExecutor could die in take_message on a context shut down under it). The process then destroys
its nodes (the recorder finalises its bag) and exits 0. A node ends its own run with `node.context.try_shutdown()`.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Sequence

from centauro_payload_walk.ros_env import apply_local_dds_defaults

_SPIN_TIMEOUT_S = 0.1
# "events" (default) or "single" (rclpy's SingleThreadedExecutor): the switch bench/bench_graph.py measures it with
EXECUTOR_ENV = "PAYLOAD_WALK_EXECUTOR"
# A directory: the process profiles its main thread's CPU time while spinning (cProfile on time.thread_time) and
# writes <node name>.prof there when it ends (bench/profile_graph.py)
PROFILE_ENV = "PAYLOAD_WALK_CPROFILE"


def make_executor(context: object | None = None) -> object:
    """The executor every node process spins (see the module docstring)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    if os.environ.get(EXECUTOR_ENV, "events") == "single":
        return SingleThreadedExecutor(context=context)  # type: ignore[arg-type]
    return EventsExecutor(context=context)  # type: ignore[arg-type]


def _start_profiler() -> object | None:
    if not os.environ.get(PROFILE_ENV):
        return None
    import cProfile
    import time

    profiler = cProfile.Profile(time.thread_time)
    profiler.enable()
    return profiler


def run_node(make_node: Callable[[], object], args: Sequence[str] | None = None) -> int:
    """rclpy.init / spin until SIGINT, SIGTERM or shutdown / destroy / try_shutdown."""
    apply_local_dds_defaults()
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    stop_requested: list[int] = []
    spinning = False

    def on_signal(signum: int, frame: object) -> None:
        stop_requested.append(signum)
        if not spinning:  # still building the node (model loading takes seconds): no callback to spoil, leave now
            raise KeyboardInterrupt

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=list(args) if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        executor = make_executor()
        node = make_node()
        executor.add_node(node)  # type: ignore[attr-defined]
        spinning = True
        profiler = _start_profiler()
        try:
            while rclpy.ok() and not stop_requested:
                executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)  # type: ignore[attr-defined]
        finally:
            if profiler is not None:
                profiler.disable()
                profiler.dump_stats(os.path.join(os.environ[PROFILE_ENV], f"{node.get_name()}.prof"))  # type: ignore[attr-defined]
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()  # type: ignore[attr-defined]
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
