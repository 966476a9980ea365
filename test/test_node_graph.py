"""The node graph as users run it: `payload_walk up` (separate processes over DDS) and `payload_walk param`."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter

from centauro_payload_walk.scenario import load_scenario
from sim_bridge.bridge_node import SimBridgeNode
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

BIN = Path(sys.executable).parent
SHORT_TEST_1 = {
    "description": "test-1, shortened for CI",
    "duration_s": 9.0,
    "payload_kg": {"left": 10.0, "right": 10.0},
    "arm_poses": [{"t": 0.0, "pose": "pose-1"}],
    "cmd_vel": [{"t": 0.0, "vx": 0.0}, {"t": 3.0, "vx": 0.05}],
}


def _payload_walk(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(BIN / "payload_walk"), *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.scenario
def test_node_graph_and_headless_runner_give_the_same_outcome(tmp_path: Path) -> None:
    scenario_file = tmp_path / "short-test-1.yaml"
    scenario_file.write_text(yaml.safe_dump(SHORT_TEST_1))
    result = _payload_walk("up", "--scenario", str(scenario_file), "--mode", "reactive", "--quiet",
                           "--results-dir", str(tmp_path / "results"))
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    graph = json.loads((tmp_path / "results" / "metrics.json").read_text())
    assert graph["scenario_applied"] is True, graph["scenario_mismatches"]
    headless = HeadlessRunner(RunConfig(scenario=load_scenario(str(scenario_file)), reactive=True)).run().metrics
    distances = (graph["distance_walked"]["forward_m"], headless["distance_walked"]["forward_m"])
    assert graph["falls"]["fell"] == headless["falls"]["fell"], (graph["falls"], headless["falls"])
    assert distances[0] == pytest.approx(distances[1], abs=0.05), distances
    assert headless["distance_walked"]["forward_m"] > 0.1  # it walked, so the comparison means something
    assert graph["payload_identification"]["available"], graph["payload_identification"]  # recorded, judged
    # the bridge thins the true CoM, offset, payload and pelvis to 100 Hz (ground_truth_rate_hz) and keeps the ZMP at
    # 200 Hz: the driver judges as many samples as the headless runner, which logs every tick; it never subscribed
    # to the true contact forces
    for group in ("zmp_violation", "com_offset_error", "com_error", "model_gap"):
        samples = (graph[group]["samples"], headless[group]["samples"])
        assert samples[0] == pytest.approx(samples[1], rel=0.1), (group, samples)
    assert "scenario_driver" in graph["missing_topics"]["gt_contact_force_lf"]


@pytest.mark.scenario
@pytest.mark.xfail(reason="depends on the machine's load (issue 13): with separate processes the real-time graph "
                   "missed 1300-2800 controller ticks in 30 s even when quiet and walked (8 of 8 bench runs, "
                   "2026-12-17); with the controller in the bridge (the real-time default since) it misses none, but "
                   "at load 10-20 the one loop fell behind real time and the estimator and planner over DDS with it: "
                   "it fell in 1 of 6 runs; in a quiet window 4 of 4 walked, loop p99 7.7-10.4 ms against 5 "
                   "(README, Timing of the node graph)",
                   strict=False)
def test_node_graph_walks_in_real_time(tmp_path: Path) -> None:
    """--realtime: the simulator on the wall clock, no node waits, the controller in the bridge's loop (the
    default); the short test-1 still walks without a fall."""
    scenario_file = tmp_path / "short-test-1.yaml"
    scenario_file.write_text(yaml.safe_dump(SHORT_TEST_1))
    result = _payload_walk("up", "--scenario", str(scenario_file), "--realtime", "--quiet",
                           "--results-dir", str(tmp_path / "results"))
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    graph = json.loads((tmp_path / "results" / "metrics.json").read_text())
    assert not graph["falls"]["fell"], graph["falls"]
    assert graph["distance_walked"]["forward_m"] > 0.1


def test_up_exits_non_zero_when_a_node_dies(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"com_planner": {"ros__parameters": {"w_min": 0.5}}}))  # 4 w_min > 1: infeasible
    result = _payload_walk("up", "--scenario", "test-1", "--params-file", str(bad), "--quiet", "--wall-timeout", "120")
    assert result.returncode == 1
    assert "died" in result.stderr and "com_planner" in result.stderr


def test_up_rejects_an_unknown_scenario() -> None:
    result = _payload_walk("up", "--scenario", "no-such-scenario")
    assert result.returncode == 2
    assert "no scenario 'no-such-scenario'" in result.stderr and "test-1" in result.stderr


def test_param_command_mirrors_ros2_param(spinner) -> None:  # type: ignore[no-untyped-def]
    # nobody answers: held at tick 0 for the whole test (it only talks to the parameter services)
    bridge = spinner.add(SimBridgeNode(parameter_overrides=[Parameter("startup_timeout", value=600.0)]))
    listed = _payload_walk("param", "list", "/sim_bridge", timeout=60)
    assert listed.returncode == 0 and "  payload_mass_left\n" in listed.stdout
    got = _payload_walk("param", "get", "/sim_bridge", "payload_mass_left", timeout=60)
    assert (got.returncode, got.stdout) == (0, "Double value is: 0.0\n")
    ok = _payload_walk("param", "set", "/sim_bridge", "payload_mass_left", "12.5", timeout=60)
    assert (ok.returncode, ok.stdout) == (0, "Set parameter successful\n")
    assert bridge.sim.payload_mass_kg[0] == 12.5
    refused = _payload_walk("param", "set", "/sim_bridge", "payload_mass_left", "45.0", timeout=60)
    assert refused.returncode == 0 and refused.stderr.startswith("Setting parameter failed")  # as ros2 param
    assert bridge.sim.payload_mass_kg[0] == 12.5
    atomic = _payload_walk("param", "set", "--atomic", "/sim_bridge", "payload_mass_right", "5.0",
                           "control_period", "0.0055", timeout=60)
    assert atomic.stderr.startswith("Setting parameters atomically failed") and bridge.sim.payload_mass_kg[1] == 0.0
    dumped = yaml.safe_load(_payload_walk("param", "dump", "/sim_bridge", timeout=60).stdout)
    assert dumped["/sim_bridge"]["ros__parameters"]["payload_mass_left"] == 12.5
    missing = _payload_walk("param", "get", "/sim_bridge", "nope", timeout=60)
    assert (missing.returncode, missing.stderr) == (1, "Parameter not set\n")
    absent = _payload_walk("param", "get", "/no_such_node", "x", "--timeout", "1", timeout=60)
    assert (absent.returncode, absent.stderr) == (1, "Node not found\n")


def test_nodes_exit_cleanly_on_a_signal_while_running(spinner) -> None:  # type: ignore[no-untyped-def]
    """The simulator (SIGTERM) and the controller (SIGINT, Ctrl-C) in lockstep, signalled mid-run: both exit 0
    without a traceback."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from centauro_payload_walk.contract import topic_name
    from centauro_payload_walk.resources import config_file

    watcher = spinner.add(Node("signal_watcher"))
    commands: list[JointState] = []
    watcher.create_subscription(JointState, topic_name("joint_command"), commands.append, 10)
    bridge_args = ["--params-file", str(config_file("shared")), "--params-file", str(config_file("sim_bridge")),
                   "-p", "lockstep_outputs:=[joint_command]"]
    controller_args = ["--params-file", str(config_file("whole_body_controller")), "-p", "use_sim_time:=true"]
    processes = [subprocess.Popen([str(BIN / name), "--ros-args", *args], stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True)
                 for name, args in (("sim_bridge", bridge_args), ("whole_body_controller", controller_args))]
    try:
        spinner.wait_for(lambda: len(commands) > 50, 120.0, "the controller commanding the simulator")
    finally:
        for process, sig in zip(processes, (signal.SIGTERM, signal.SIGINT)):
            process.send_signal(sig)
        outputs = [process.communicate(timeout=30)[0] for process in processes]
    for process, output in zip(processes, outputs):
        assert process.returncode == 0, output[-3000:]
        assert "Traceback" not in output and "Exception" not in output, output[-3000:]
