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
