"""The console-script entry points of the node executables: signal handlers first, the heavy imports after.

A node executable spends its first seconds importing rclpy, numpy, pinocchio and MuJoCo (3 s and more on a loaded
machine). With Python's default handlers a SIGINT there ended the process with a KeyboardInterrupt traceback
(exit -2) and a SIGTERM with exit -15: `payload_walk up` or `ros2 launch` stopped during start-up reported dead
nodes. So the entry point installs handlers before anything else is imported; a signal during the imports ends the
process at once with exit code 0 (nothing was created yet; a KeyboardInterrupt raised there came out of MuJoCo's
import as "ImportError: initialization failed"), and ros/node_main.run_node takes over from there.
Only the standard library is imported here. The interpreter's own start-up (0.1-0.3 s) comes before even this:
`payload_walk up` therefore starts each node with SIGINT and SIGTERM blocked (cli/process_graph.py), and they are
unblocked here, once handled, so a stop sent in that instant is delivered now.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from typing import Any

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _leave(signum: int, frame: Any) -> None:
    os._exit(0)  # nothing exists yet to close; an exception here would surface inside some extension's init


# Set by `payload_walk up` (cli/process_graph.py) and by the launch file to the launcher's pid: the node stops
# (SIGTERM) when its parent dies, even by SIGKILL. A SIGKILLed launcher's real-time graph lived on as orphans at ~0.9
# of a core for an hour (2026-12-16). The parent is the launcher, or a launch prefix (e.g. gdb) in between, whose
# death ends the node too.
LAUNCHER_PID_ENV = "PAYLOAD_WALK_LAUNCHER_PID"
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _stop_with_launcher() -> None:
    launcher = os.environ.get(LAUNCHER_PID_ENV, "")
    if not launcher.isdigit() or not sys.platform.startswith("linux"):
        return
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM))
    try:
        os.kill(int(launcher), 0)
    except ProcessLookupError:  # it died before the prctl
        os.kill(os.getpid(), signal.SIGTERM)
    except PermissionError:  # alive, another user's
        pass


def _run(module: str) -> int:
    for sig in _STOP_SIGNALS:
        signal.signal(sig, _leave)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)
    _stop_with_launcher()
    return int(importlib.import_module(module).main())


def sim_bridge() -> int:
    return _run("sim_bridge.bridge_node")


def stand_commander() -> int:
    return _run("centauro_payload_walk.ros.stand_commander_node")


def com_estimator() -> int:
    return _run("centauro_payload_walk.ros.com_estimator_node")


def com_planner() -> int:
    return _run("centauro_payload_walk.ros.com_planner_node")


def whole_body_controller() -> int:
    return _run("centauro_payload_walk.ros.whole_body_controller_node")


def scenario_driver() -> int:
    return _run("centauro_payload_walk.ros.scenario_driver_node")


def bag_recorder() -> int:
    return _run("centauro_payload_walk.ros.recorder_node")


def node_group() -> int:
    return _run("centauro_payload_walk.ros.node_group")


def sim_bridge_with_controller() -> int:
    return _run("sim_bridge.bridge_with_controller")
