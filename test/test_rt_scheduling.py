"""rt_scheduling: the rt_priority request, its validation, the rate-monotonic split and the EPERM fallback (ROS-free;
the OS calls mocked where they would need privileges)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.graph_parameters import graph_starts
from centauro_payload_walk.resources import parameter_defaults
from centauro_payload_walk.rt_scheduling import (
    MAX_RT_PRIORITY,
    POLICY_NAMES,
    apply_rt_priority,
    graph_rt_priorities,
    process_thread_ids,
    scheduling_values,
    validate_rt_priority,
)


def test_validation_takes_0_to_99_and_nothing_else() -> None:
    assert [validate_rt_priority(v) for v in (0, 1, 80, MAX_RT_PRIORITY)] == [0, 1, 80, 99]
    for bad in (-1, 100, 1.0, "10", True, None):
        with pytest.raises(ConfigError, match=r"rt_priority: must be an integer in \[0, 99\]"):
            validate_rt_priority(bad)


def test_rate_monotonic_split_and_evaluation_nodes_get_the_lowest() -> None:
    assert graph_rt_priorities(0) == {}
    assert graph_rt_priorities(80) == {"sim_bridge": 80, "whole_body_controller": 80, "com_estimator": 79,
                                       "com_planner": 78, "scenario_driver": 1, "bag_recorder": 1}
    assert graph_rt_priorities(1) == {"sim_bridge": 1, "whole_body_controller": 1, "com_estimator": 1,
                                      "com_planner": 1, "scenario_driver": 1,
                                      "bag_recorder": 1}  # never below 1: 0 would mean "off"
    with pytest.raises(ConfigError):
        graph_rt_priorities(100)


def test_the_launcher_sets_it_per_node_and_config_keeps_it_off() -> None:
    assert all(parameter_defaults(name)["rt_priority"] == 0 for name in ("sim_bridge", "bag_recorder"))
    starts = {s.name: dict(s.parameters) for s in graph_starts("test-1", "reactive", bag_path="", realtime=True,
                                                               rt_priority=50)}
    assert {name: values["rt_priority"] for name, values in starts.items()} == {
        "sim_bridge": 50, "whole_body_controller": 50, "com_estimator": 49, "com_planner": 48,
        "scenario_driver": 1, "bag_recorder": 1}
    defaults = {s.name: s.parameters["rt_priority"] for s in graph_starts("test-1", "reactive", realtime=True)}
    assert (defaults["sim_bridge"], defaults["com_planner"], defaults["scenario_driver"]) == (80, 78, 1)
    assert all(s.parameters["rt_priority"] == 0 for s in graph_starts("test-1", "reactive"))  # lockstep: none
    off = graph_starts("test-1", "reactive", realtime=True, rt_priority=0)
    assert all(s.parameters["rt_priority"] == 0 for s in off)
    with pytest.raises(ConfigError, match="rt_priority"):
        graph_starts("test-1", "reactive", rt_priority=-3)


def test_every_thread_gets_the_policy_until_the_os_refuses() -> None:
    calls: list[tuple[int, int, int]] = []

    def allowed(tid: int, policy: int, param: os.sched_param) -> None:
        calls.append((tid, policy, param.sched_priority))

    result = apply_rt_priority(20, [11, 12, 13], allowed)
    assert calls == [(11, os.SCHED_FIFO, 20), (12, os.SCHED_FIFO, 20), (13, os.SCHED_FIFO, 20)]
    assert (result.threads_set, result.refused, result.warning()) == (3, "", "")

    def gone_then_refused(tid: int, policy: int, param: os.sched_param) -> None:
        if tid == 11:
            raise ProcessLookupError(3, "No such process")  # a thread that ended meanwhile
        raise PermissionError(1, "Operation not permitted")

    refused = apply_rt_priority(20, [11, 12, 13], gone_then_refused)
    assert (refused.threads_set, refused.refused) == (0, "EPERM: Operation not permitted")
    assert "rt_priority 20 refused by the OS" in refused.warning() and "ulimit -r" in refused.warning()

    def never(tid: int, policy: int, param: os.sched_param) -> None:
        raise AssertionError("0 must not touch the scheduler")

    assert apply_rt_priority(0, [11], never).threads_set == 0
    with pytest.raises(ConfigError):
        apply_rt_priority(120, [11], allowed)


def test_the_reported_policy_is_the_os_answer() -> None:
    values = scheduling_values(30, get_scheduler=lambda pid: os.SCHED_FIFO,
                               get_param=lambda pid: os.sched_param(30))
    assert values == {"scheduling_policy": "SCHED_FIFO", "rt_priority": 30, "rt_priority_requested": 30}
    refused = scheduling_values(30, get_scheduler=lambda pid: os.SCHED_OTHER, get_param=lambda pid: os.sched_param(0))
    assert refused == {"scheduling_policy": "SCHED_OTHER", "rt_priority": 0, "rt_priority_requested": 30}
    here = scheduling_values(0)  # this test process, unmocked
    assert here["scheduling_policy"] in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH", "SCHED_IDLE")
    assert os.getpid() in process_thread_ids() or os.get_native_id() in process_thread_ids()


_TRY_FIFO = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"


def _may_set_fifo() -> bool:
    """Whether a process with this test's credentials may take SCHED_FIFO (root / CAP_SYS_NICE / `ulimit -r`)."""
    return subprocess.run([sys.executable, "-c", _TRY_FIFO], capture_output=True, timeout=30).returncode == 0


def _policy_of_every_thread(pid: int) -> set[tuple[int, int]]:
    return {(os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
            for tid in process_thread_ids(f"/proc/{pid}/task")}


@pytest.mark.parametrize("requested", [0, 2])
def test_a_node_started_alone_reports_the_policy_the_os_gives_it(spinner: Any, requested: int) -> None:
    """`com_estimator --ros-args -p rt_priority:=N`, as `ros2 run` starts it, no inputs (it idles: nothing to
    starve): its /diagnostics names the policy the OS reports for its process, SCHED_FIFO at N on every thread where
    this test's credentials allow it, else the normal policy after a warning (and the node runs on)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from centauro_payload_walk.contract import topic_name

    heard: list[dict[str, str]] = []
    probe = spinner.add(Node("rt_scheduling_probe"))
    probe.create_subscription(DiagnosticArray, topic_name("diagnostics"), lambda msg: heard.extend(
        {kv.key: kv.value for kv in s.values} for s in msg.status if s.name == "/com_estimator"), 10)
    node = subprocess.Popen([str(Path(sys.executable).with_name("com_estimator")), "--ros-args",
                             "-p", f"rt_priority:={requested}"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        spinner.wait_for(lambda: any("scheduling_policy" in h for h in heard), 60.0, "the estimator's /diagnostics")
        reported = next(h for h in heard if "scheduling_policy" in h)
        threads = _policy_of_every_thread(node.pid)
        actual = os.sched_getscheduler(node.pid)
    finally:
        node.send_signal(signal.SIGINT)
        output, _ = node.communicate(timeout=30)
    assert node.returncode == 0, output
    assert reported["scheduling_policy"] == POLICY_NAMES[actual]
    assert int(reported["rt_priority_requested"]) == requested
    if requested == 0:
        assert actual == os.SCHED_OTHER and reported["rt_priority"] == "0"
    elif _may_set_fifo():
        assert actual == os.SCHED_FIFO and int(reported["rt_priority"]) == requested
        assert threads == {(os.SCHED_FIFO, requested)}  # every thread, Fast DDS's among them
    else:  # refused: one warning, the normal policy, and the node ran on
        assert actual == os.SCHED_OTHER and "refused by the OS" in output, output
