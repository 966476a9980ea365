"""The scenario driver refuses to judge silently a run whose world is not its scenario's: the ROS-free check, then
the driver over real DDS against a real sim_bridge and com_planner that were started wrong, and started right."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from rclpy.parameter import Parameter

from centauro_payload_walk.scenario import load_scenario, parse_scenario
from centauro_payload_walk.scenario_check import ScenarioCheck


def _observe_right(check: ScenarioCheck, t_s: float = 0.1) -> None:
    check.observe_parameters("sim_bridge", {"payload_mass_left": 10.0, "payload_mass_right": 10.0,
                                            "terrain_step_enabled": True, "terrain_step_x_m": 0.9,
                                            "terrain_step_height_m": 0.15}, t_s)
    check.observe_parameters("com_planner", {"use_estimated_offset": False, "terrain_step_enabled": True,
                                             "terrain_step_x_m": 0.9, "terrain_step_height_m": 0.15}, t_s)
    check.observe_payload(t_s, 10.0, 10.0)


def test_a_matching_world_is_applied() -> None:
    check = ScenarioCheck(load_scenario("test-3"), "nominal")
    assert check.parameter_names("com_planner") == ["terrain_step_enabled", "terrain_step_height_m",
                                                    "terrain_step_x_m", "use_estimated_offset"]
    _observe_right(check)
    assert check.result() == {"scenario_applied": True, "scenario_mismatches": []}


def test_what_differs_is_named_once() -> None:
    check = ScenarioCheck(load_scenario("test-3"), "nominal")
    _observe_right(check)
    found = check.observe_parameters("com_planner", {"use_estimated_offset": True}, 12.0)
    assert found == ["t=12.00 s: /com_planner use_estimated_offset = True, but scenario test-3 (nominal) says False"]
    assert check.observe_parameters("com_planner", {"use_estimated_offset": True}, 17.0) == []  # logged once
    assert check.observe_payload(20.0, 0.0, 0.0) == [
        "t=20.00 s: the simulated payload is (0, 0) kg, but scenario test-3 (nominal) says (10, 10) kg"]
    assert check.observe_parameters("sim_bridge", {"terrain_step_enabled": False, "terrain_step_x_m": 1}, 0.0) == [
        "t=0.00 s: /sim_bridge terrain_step_enabled = False, but scenario test-3 (nominal) says True",
        "t=0.00 s: /sim_bridge terrain_step_x_m = 1, but scenario test-3 (nominal) says 0.9"]
    assert check.result()["scenario_applied"] is False and len(check.result()["scenario_mismatches"]) == 4


def test_nothing_seen_is_not_applied() -> None:
    assert ScenarioCheck(load_scenario("test-1"), "reactive").result()["scenario_mismatches"] == [
        "/sim_bridge's parameters were never read", "/com_planner's parameters were never read",
        "no ground-truth payload was received from the simulator"]


def test_planner_overrides_and_payload_changes_are_followed() -> None:
    scenario = parse_scenario("changing", {"duration_s": 10.0, "payload_kg": {"left": 5.0, "right": 5.0},
                                           "payload_changes": [{"t": 4.0, "left": 8.0, "right": 2.0}],
                                           "planner": {"gamma": 0.0}}, {})
    check = ScenarioCheck(scenario, "reactive", settle_s=1.0)
    assert check.observe_parameters("com_planner", {"gamma": 0.0, "use_estimated_offset": True}, 1.0) == []
    assert check.observe_payload(3.9, 5.0, 5.0) == []
    assert check.observe_payload(4.5, 5.0, 5.0) == []  # the change is still on its way
    assert check.observe_payload(4.5, 8.0, 2.0) == []
    assert check.observe_payload(5.5, 5.0, 5.0) != []  # never arrived
    assert check.observe_parameters("com_planner", {"gamma": 1.0}, 6.0) != []


SHORT = {"description": "test-3 world, 1.5 s", "duration_s": 1.5, "payload_kg": {"left": 10.0, "right": 10.0},
         "terrain": {"step_enabled": True, "step_x_m": 0.9, "step_height_m": 0.15},
         "arm_poses": [{"t": 0.0, "pose": "pose-1"}], "cmd_vel": [{"t": 0.0, "vx": 0.0}]}


def _driven_run(spinner: Any, tmp_path: Path, payload_kg: float, reactive_planner: bool) -> dict[str, Any]:
    from centauro_payload_walk.ros.com_planner_node import ComPlannerNode
    from centauro_payload_walk.ros.scenario_driver_node import ScenarioDriver
    from sim_bridge.bridge_node import SimBridgeNode

    scenario_file = tmp_path / "short-test-3.yaml"
    scenario_file.write_text(yaml.safe_dump(SHORT))
    terrain = [Parameter(k, value=v) for k, v in (("terrain_step_enabled", True), ("terrain_step_x_m", 0.9),
                                                  ("terrain_step_height_m", 0.15))]
    spinner.add(SimBridgeNode(parameter_overrides=[
        Parameter("lockstep", value=False), *terrain,
        Parameter("payload_mass_left", value=payload_kg), Parameter("payload_mass_right", value=payload_kg)]))
    spinner.add(ComPlannerNode(parameter_overrides=[Parameter("input_wait_s", value=0.0), *terrain,
                                                    Parameter("use_estimated_offset", value=reactive_planner)]))
    results = tmp_path / "results"
    spinner.add(ScenarioDriver(parameter_overrides=[
        Parameter("scenario", value=str(scenario_file)), Parameter("mode", value="nominal"),
        Parameter("results_dir", value=str(results)), Parameter("exit_when_done", value=False)]))
    metrics: list[dict[str, Any]] = []

    def written() -> bool:
        try:
            metrics.append(json.loads((results / "metrics.json").read_text()))
        except (OSError, ValueError):  # not yet, or half written
            return False
        return True

    spinner.wait_for(written, 120.0, "the driver to finish its 1.5 s scenario and write metrics.json")
    return metrics[0]


@pytest.mark.parametrize("world", ["started wrong", "started right"])
def test_the_driver_flags_a_world_that_is_not_its_scenario(spinner: Any, tmp_path: Path, world: str) -> None:
    wrong = world == "started wrong"
    metrics = _driven_run(spinner, tmp_path, payload_kg=0.0 if wrong else 10.0, reactive_planner=wrong)
    mismatches = metrics["scenario_mismatches"]
    assert metrics["scenario_applied"] is not wrong, mismatches
    if wrong:  # what issue 12's launch produced: no payload, the planner in the default (reactive) mode
        assert any("/sim_bridge payload_mass_left = 0.0" in m for m in mismatches), mismatches
        assert any("/com_planner use_estimated_offset = True" in m for m in mismatches), mismatches
        assert any("the simulated payload is (0, 0) kg" in m for m in mismatches), mismatches
