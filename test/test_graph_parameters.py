"""graph_parameters: the layers config/shared.yaml -> config/<node>.yaml -> the run -> the user's files (ROS-free)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from centauro_payload_walk.cli.process_graph import node_command
from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.graph_parameters import GRAPH_NODES, graph_starts
from centauro_payload_walk.parameter_files import read_parameter_file, resolve
from centauro_payload_walk.resources import parameter_defaults
from centauro_payload_walk.robot_model import SERVO_GAIN_PARAMETERS
from centauro_payload_walk.run_mode import EVALUATION_NODES, MAX_NICENESS, evaluation_niceness, timing_parameters
from centauro_payload_walk.runtime_parameters import (
    SERVO_GAINS_PARAMETER,
    dump_path,
    node_parameter_files,
    servo_gains_path,
    write_servo_gains,
)


def _by_name(*args: object, **kwargs: object) -> dict[str, dict[str, object]]:
    return {start.name: dict(start.parameters) for start in graph_starts(*args, **kwargs)}  # type: ignore[arg-type]


def _user_file(path: Path, document: dict[str, object]) -> Path:
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    return path


def test_the_run_overrides_config_and_the_config_is_complete() -> None:
    nodes = _by_name("test-3", "nominal")
    assert set(nodes) == set(GRAPH_NODES)  # no recorder without a bag path
    bridge, planner, driver = nodes["sim_bridge"], nodes["com_planner"], nodes["scenario_driver"]
    assert (bridge["payload_mass_left"], bridge["payload_mass_right"], bridge["use_sim_time"]) == (10.0, 10.0, False)
    assert (planner["use_estimated_offset"], planner["terrain_step_enabled"], planner["terrain_step_x_m"]) == (
        False, True, 0.9)
    assert (driver["scenario"], driver["mode"], driver["results_dir"], driver["use_sim_time"]) == (
        "test-3", "nominal", "", True)
    for name, values in nodes.items():
        assert parameter_defaults(name).keys() <= values.keys()  # every default reaches the node's one file
    assert _by_name("test-4", "reactive")["com_planner"]["gamma"] == 0.0  # scenario planner overrides


def test_user_files_come_last_whatever_their_keys(tmp_path: Path) -> None:
    wildcard = _user_file(tmp_path / "wildcard.yaml", {"/**": {"ros__parameters": {
        "payload_mass_left": 3.0, "gamma": 0.5, "use_sim_time": True}}})
    dumped = _user_file(tmp_path / "dumped.yaml", {  # `ros2 param dump` style, and a bare node name
        "/com_planner": {"ros__parameters": {"gamma": 0.75, "use_estimated_offset": False}},
        "sim_bridge": {"ros__parameters": {"payload_mass_right": 4.0}}})
    nodes = _by_name("test-1", "reactive", [wildcard, dumped])
    assert (nodes["sim_bridge"]["payload_mass_left"], nodes["sim_bridge"]["payload_mass_right"]) == (3.0, 4.0)
    assert nodes["sim_bridge"]["use_sim_time"] is True  # the user's word, even over the run's
    assert (nodes["com_planner"]["gamma"], nodes["com_planner"]["use_estimated_offset"]) == (0.75, False)
    assert _by_name("test-1", "reactive", [dumped, wildcard])["com_planner"]["gamma"] == 0.5  # the later file wins


def test_inside_one_user_file_the_entry_created_last_wins_as_with_rcl(tmp_path: Path) -> None:
    path = tmp_path / "ordered.yaml"
    path.write_text("com_planner:\n  ros__parameters: {gamma: 0.25}\n/**:\n  ros__parameters: {gamma: 0.5}\n")
    assert _by_name("test-1", "reactive", [path])["com_planner"]["gamma"] == 0.5


def test_realtime_is_part_of_the_run() -> None:
    lockstep, realtime = _by_name("test-1", "reactive"), _by_name("test-1", "reactive", realtime=True)
    assert (lockstep["sim_bridge"]["lockstep"], realtime["sim_bridge"]["lockstep"]) == (True, False)
    for name, values in timing_parameters(True).items():
        assert {k: realtime[name][k] for k in values} == values, name


def test_bag_path_and_results_dir() -> None:
    assert "bag_recorder" not in _by_name("test-1", "reactive")
    named = _by_name("test-1", "reactive", bag_path="bags/run-a")
    assert named["bag_recorder"]["bag_path"] == "bags/run-a" and named["bag_recorder"]["use_sim_time"] is True
    assert named["scenario_driver"]["results_dir"] == str(Path("bags/run-a-judged"))
    assert named["scenario_driver"]["judge_bag_path"] == "bags/run-a"  # the judge reads the recorder's bag
    assert named["sim_bridge"]["startup_readers"] == "bag_recorder"  # which has the run from its first step
    unnamed = _by_name("test-1", "reactive", bag_path="")
    assert (unnamed["bag_recorder"]["bag_path"], unnamed["scenario_driver"]["results_dir"]) == ("", "")
    assert unnamed["scenario_driver"]["judge_bag_path"] == ""  # the bag's name is the recorder's: judged live
    assert _by_name("test-1", "reactive")["scenario_driver"]["judge_bag_path"] == ""
    realtime = _by_name("test-1", "reactive", bag_path="b", realtime=True)
    assert realtime["scenario_driver"]["judge_bag_path"] == ""  # in real time the bag may miss the start: live
    for live in (unnamed, _by_name("test-1", "reactive"), realtime):
        assert live["sim_bridge"]["startup_readers"] == ""  # the start waits for nobody else
    explicit = _by_name("test-1", "reactive", bag_path="b", results_dir="out")
    assert explicit["scenario_driver"]["results_dir"] == "out"


def test_bad_input_is_refused_before_any_node_starts(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="mode: must be one of"):
        graph_starts("test-1", "sideways")
    with pytest.raises(ConfigError, match="no scenario 'test-9'"):
        graph_starts("test-9", "reactive")
    with pytest.raises(ConfigError, match="cannot read the parameter file"):
        graph_starts("test-1", "reactive", [tmp_path / "missing.yaml"])
    integer = _user_file(tmp_path / "int.yaml", {"/**": {"ros__parameters": {"gamma": 0}}})
    with pytest.raises(ConfigError, match=r"int.yaml: com_planner.gamma: is an int \(0\) but the parameter is a dou"):
        graph_starts("test-1", "reactive", [integer])


def test_real_time_lowers_only_the_evaluation_nodes_priority() -> None:
    lockstep = graph_starts("test-1", "reactive", bag_path="b")
    realtime = graph_starts("test-1", "reactive", bag_path="b", realtime=True)
    assert all(start.niceness == 0 for start in lockstep)  # the graph uses all the CPU: a niced judge falls behind
    assert {s.name: s.niceness for s in realtime} == {
        **{name: 0 for name in GRAPH_NODES}, **{name: evaluation_niceness(True) for name in EVALUATION_NODES}}
    assert evaluation_niceness(True) > 0
    chosen = graph_starts("test-1", "reactive", realtime=True, evaluation_nice=3)
    assert {s.name: s.niceness for s in chosen}["scenario_driver"] == 3
    for bad in (-1, MAX_NICENESS + 1, 2.5, True):
        with pytest.raises(ConfigError, match="evaluation_nice: must be an integer in"):
            graph_starts("test-1", "reactive", evaluation_nice=bad)  # type: ignore[arg-type]


def test_a_niced_node_starts_under_nice(tmp_path: Path) -> None:
    driver = {s.name: s for s in graph_starts("test-1", "reactive", realtime=True)}["scenario_driver"]
    command = node_command(driver, tmp_path)
    assert command[:3] == ["nice", "-n", str(driver.niceness)] and command[3].endswith("scenario_driver")
    bridge = {s.name: s for s in graph_starts("test-1", "reactive", realtime=True)}["sim_bridge"]
    assert node_command(bridge, tmp_path)[0].endswith("sim_bridge")


def test_the_controller_has_the_simulators_servo_gains_and_reads_what_the_simulator_writes(tmp_path: Path) -> None:
    """One source for the servos' gains, the simulator: a user file's sim_bridge gains reach the controller (whose
    restart seeds from them), a file setting the controller's to other values is refused with the reason, and the
    controller's parameter files (both launchers) take the gains file the simulator rewrites at every change,
    after its own resolved file and whatever its dump holds."""
    softer = _user_file(tmp_path / "softer.yaml", {"sim_bridge": {"ros__parameters": {"kp_leg": 3000.0}}})
    nodes = _by_name("test-1", "reactive", [softer])
    assert nodes["sim_bridge"]["kp_leg"] == nodes["whole_body_controller"]["kp_leg"] == 3000.0
    both = _user_file(tmp_path / "both.yaml", {"/**": {"ros__parameters": {"kd_arm": 20.0}}})
    assert _by_name("test-1", "reactive", [both])["whole_body_controller"]["kd_arm"] == 20.0
    own = _user_file(tmp_path / "own.yaml", {"whole_body_controller": {"ros__parameters": {"kp_leg": 3000.0}}})
    with pytest.raises(ConfigError, match=r"own.yaml: whole_body_controller.kp_leg: is 3000.0 but the simulator's "
                                          r"is 4500.0"):
        graph_starts("test-1", "reactive", [own])

    starts = {s.name: s for s in graph_starts("test-1", "reactive", [softer])}
    params = tmp_path / "params"
    params.mkdir()
    controller_files = node_parameter_files(starts["whole_body_controller"], params)  # before the simulator's
    simulator_files = node_parameter_files(starts["sim_bridge"], params)
    gains = servo_gains_path(params)
    assert controller_files == [params / "whole_body_controller.yaml", gains,
                                dump_path(params, "whole_body_controller")]
    assert read_parameter_file(simulator_files[0]).for_node("/sim_bridge")[SERVO_GAINS_PARAMETER] == str(gains)

    def controller_values() -> dict[str, object]:
        return resolve("/whole_body_controller", [read_parameter_file(f) for f in controller_files])

    assert controller_values()["kp_leg"] == 3000.0
    write_servo_gains(gains, {**{n: starts["sim_bridge"].parameters[n] for n in SERVO_GAIN_PARAMETERS},
                              "kp_leg": 2250.0})  # the simulator applied a change
    assert node_parameter_files(starts["whole_body_controller"], params) == controller_files  # the restart's
    assert controller_values()["kp_leg"] == 2250.0 and controller_values()["use_sim_time"] is True
    with pytest.raises(ConfigError, match="servo gains"):
        write_servo_gains(gains, {"kp_leg": 2250.0})
    assert controller_values()["kp_leg"] == 2250.0
