"""Several nodes in one process (ros/node_group.py, `payload_walk up --group A+B`)."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from centauro_payload_walk.analysis.bag_reader import read_bag
from centauro_payload_walk.cli.process_graph import ProcessGraph, group_command
from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.graph_parameters import graph_starts
from centauro_payload_walk.ros.node_group import group_names

BIN = Path(sys.executable).parent


def test_group_names_are_the_known_nodes_before_the_ros_arguments() -> None:
    assert group_names(["scenario_driver", "bag_recorder", "--ros-args", "--params-file", "a.yaml"]) == [
        "scenario_driver", "bag_recorder"]
    for argv, reason in [([], "name the nodes"), (["--ros-args"], "name the nodes"),
                         (["scenario_driver", "no_such_node"], "unknown nodes"),
                         (["bag_recorder", "bag_recorder"], "named twice"),
                         (["bag_recorder", "--ros-args", "-r", "__node:=x"], "__node")]:
        with pytest.raises(ConfigError, match=reason):
            group_names(argv)


def test_node_group_executable_refuses_an_unknown_node_and_starts_nothing() -> None:
    result = subprocess.run([str(BIN / "node_group"), "scenario_driver", "no_such_node"], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2
    assert "unknown nodes ['no_such_node']" in result.stderr


@pytest.mark.parametrize(("args", "reason"), [
    (["--group", "scenario_driver"], "two nodes or more"),
    (["--group", "scenario_driver+no_such_node"], "unknown nodes"),
    (["--group", "com_estimator+com_planner", "--group", "com_planner+scenario_driver"], "a node in two processes"),
    (["--respawn", "--group", "com_estimator+com_planner"], "restart alone"),
])
def test_up_refuses_a_bad_group_before_starting_a_node(args: list[str], reason: str) -> None:
    result = subprocess.run([str(BIN / "payload_walk"), "up", "--scenario", "test-1", *args], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 2, result.stdout[-2000:] + result.stderr[-2000:]
    assert reason in result.stderr
    assert "[sim_bridge]" not in result.stdout  # nothing started


def test_a_group_holds_each_node_file_and_no_node_that_respawns(tmp_path: Path) -> None:
    starts = {s.name: s for s in graph_starts("test-1", "reactive", bag_path=str(tmp_path / "bag"), realtime=True)}
    command = group_command([starts["scenario_driver"], starts["bag_recorder"]], tmp_path)
    assert command[:3] == ["nice", "-n", "10"]  # real time: the evaluation nodes' priority
    assert command[4:7] == ["scenario_driver", "bag_recorder", "--ros-args"]
    files = [command[i + 1] for i, arg in enumerate(command) if arg == "--params-file"]
    assert [Path(f).name for f in files] == ["scenario_driver.yaml", "bag_recorder.yaml"]
    assert "__node:=" not in " ".join(command)
    with pytest.raises(ConfigError, match="restart alone"):  # --respawn restarts the planner on its own
        ProcessGraph(list(starts.values()), respawn=True, groups=[("scenario_driver", "com_planner")])


@pytest.mark.scenario
def test_grouped_nodes_judge_and_record_the_run(tmp_path: Path) -> None:
    """The driver and the recorder in one process, the estimator and the planner in another: the graph stands its
    scenario, the driver ends the run, the recorder's bag is finalised with it, every node exits 0."""
    scenario = tmp_path / "short.yaml"
    scenario.write_text(yaml.safe_dump({"description": "standing, for CI", "duration_s": 3.0,
                                        "cmd_vel": [{"t": 0.0, "vx": 0.0}]}))
    bag = tmp_path / "bag"
    result = subprocess.run([str(BIN / "payload_walk"), "up", "--scenario", str(scenario), "--record", str(bag),
                             "--results-dir", str(tmp_path / "judged"), "--group", "scenario_driver+bag_recorder",
                             "--group", "com_estimator+com_planner"],
                            capture_output=True, text=True, timeout=300)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert "Traceback" not in output, output[-5000:]
    # one process's output: the recorder logs under the group's prefix
    assert re.search(r"^\[scenario_driver\+bag_recorder\] .*\[bag_recorder\]: recording into", output, re.M), \
        output[-3000:]
    codes = ast.literal_eval(re.findall(r"every node stopped; exit codes (\{.*\})", output)[-1])
    assert set(codes) == {"sim_bridge", "com_estimator", "com_planner", "whole_body_controller", "scenario_driver",
                          "bag_recorder"} and not any(codes.values()), codes
    metrics = json.loads((tmp_path / "judged" / "metrics.json").read_text())
    # the driver read the planner's and the simulator's parameters over their services: both answered
    assert metrics["scenario_applied"] is True, metrics["scenario_mismatches"]
    assert not metrics["falls"]["fell"], metrics["falls"]
    assert metrics["zmp_violation"]["samples"] > 300  # ~2 s judged at 200 Hz
    contents = read_bag(bag, topics={"/clock"})
    assert not contents.warnings, contents.warnings  # finalised: read to its end, every CRC right
    last = contents.messages["/clock"][-1][1].clock
    assert last.sec + 1e-9 * last.nanosec >= 2.5  # recorded until the driver ended the run
    assert contents.message_counts["/joint_states"] > 400
