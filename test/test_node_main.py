"""The node process shape (ros/node_main.py) in a real process with real rclpy: a stop signal that lands where
Python cannot raise it still ends the process with exit code 0 and no traceback; a node refusing its start-up
configuration exits 2 with the reason in one line."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from centauro_payload_walk.ros_env import USER_DATA_TRANSPORT_ENV

# The signal is raised inside a weakref callback, as importlib's module-lock callback did during a node's imports
# (CI of 1ecadeb, test_shutdown SIGINT 2 s into start-up): Python drops the handler's KeyboardInterrupt there and
# prints it as "Exception ignored in ...".
_STOP_INSIDE_A_WEAKREF_CALLBACK = textwrap.dedent("""
    import signal, sys, weakref
    import rclpy.node
    from centauro_payload_walk.ros.node_main import run_node

    class Holder:
        pass

    def callback(_ref):
        signal.raise_signal(signal.SIGINT)
        total = 0
        for i in range(100000):  # the Python handler runs here, inside the callback
            total += i

    def make_node():
        holder = Holder()
        ref = weakref.ref(holder, callback)
        del holder  # the callback runs now
        print("built after the stop", flush=True)
        return rclpy.node.Node("stopped_while_building")

    sys.exit(run_node(make_node))
""")


def test_a_stop_python_drops_in_a_callback_still_stops_the_node_quietly() -> None:
    done = subprocess.run([sys.executable, "-c", _STOP_INSIDE_A_WEAKREF_CALLBACK], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert "built after the stop" in done.stdout  # the interrupt was dropped, not raised out of make_node
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr


@pytest.mark.parametrize(("extra_env", "ros_args", "reason"), [
    ({}, ["--ros-args", "-p", "beta:=-5.0"], "out of range"),
    ({USER_DATA_TRANSPORT_ENV: "tcp"}, [], USER_DATA_TRANSPORT_ENV),
    # renamed, it still reads config/com_planner.yaml (it looked for left_planner.yaml: FileNotFoundError, exit 1)
    ({}, ["--ros-args", "-r", "__node:=left_planner", "-p", "beta:=-5.0"], "out of range"),
])
def test_a_refused_start_up_configuration_exits_2_with_one_line(extra_env: dict[str, str], ros_args: list[str],
                                                                  reason: str) -> None:
    planner = Path(sys.executable).parent / "com_planner"  # the console script `ros2 run` starts
    done = subprocess.run([str(planner), *ros_args], capture_output=True, text=True, timeout=120,
                          env={**os.environ, **extra_env})
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("com_planner: ") and reason in lines[0], done.stderr


# The stop signal lands while the spin loop's `spin_until_future_complete` holds its future's threading.Lock (it adds
# and removes its done callback on that future every slice), forced here: the future's callback list raises SIGINT
# inside `remove`, which Future.remove_done_callback calls with the lock held, and runs Python code so the handler
# runs there. A handler that completed that future deadlocked on the lock and the process never ended (com_planner
# killed after 10 s in a loaded CI, 2026-12-18; docs/faults_history.md, "Session 22").
_STOP_WHILE_THE_SPIN_FUTURE_IS_LOCKED = textwrap.dedent("""
    import signal, sys
    import rclpy.node, rclpy.task
    from centauro_payload_walk.ros.node_main import run_node

    class SignalInsideTheLock(list):
        sent = False

        def remove(self, item):
            if not SignalInsideTheLock.sent:
                SignalInsideTheLock.sent = True
                print("stop sent with the future locked", flush=True)
                signal.raise_signal(signal.SIGINT)
                total = 0
                for i in range(1000):  # the Python handler runs here
                    total += i
            super().remove(item)

    future_init = rclpy.task.Future.__init__

    def init(self, *args, **kwargs):
        future_init(self, *args, **kwargs)
        self._callbacks = SignalInsideTheLock()

    rclpy.task.Future.__init__ = init
    sys.exit(run_node(lambda: rclpy.node.Node("stopped_with_the_spin_future_locked")))
""")


def test_a_stop_while_the_spin_future_is_locked_still_stops_the_node() -> None:
    try:
        done = subprocess.run([sys.executable, "-c", _STOP_WHILE_THE_SPIN_FUTURE_IS_LOCKED], capture_output=True,
                              text=True, timeout=30)
    except subprocess.TimeoutExpired as hung:
        raise AssertionError(f"the node did not stop: {hung.stdout!r} {hung.stderr!r}") from None
    assert "stop sent with the future locked" in done.stdout, (done.stdout, done.stderr)  # the race was forced
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
