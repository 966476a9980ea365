"""launch/payload_walk.launch.py without a ROS install: its node list and parameters, against stand-ins of the launch
API (PyPI has no launch wheels). What is checked is ours: which nodes start, with which files and start parameters."""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path
from typing import Any

import pytest

from centauro_payload_walk.resources import share_dir
from centauro_payload_walk.run_mode import timing_parameters
from centauro_payload_walk.scenario import load_scenario

LAUNCH_FILE = Path(__file__).resolve().parent.parent / "launch" / "payload_walk.launch.py"


class _Recorded:
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: dict[str, str]) -> str:
        return context[self.name]


def _stub_modules() -> dict[str, types.ModuleType]:
    modules = {}
    for name, attributes in {
        "launch": {"LaunchDescription": _Recorded},
        "launch.actions": {"DeclareLaunchArgument": _Recorded, "OpaqueFunction": _Recorded,
                           "SetEnvironmentVariable": _Recorded},
        "launch.conditions": {"IfCondition": _Recorded},
        "launch.substitutions": {"LaunchConfiguration": _LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": _Recorded},
        "ament_index_python": {},
        "ament_index_python.packages": {"get_package_share_directory": lambda package: str(share_dir())},
    }.items():
        module = types.ModuleType(name)
        module.__dict__.update(attributes)
        modules[name] = module
    return modules


@pytest.fixture()
def launch_module(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    for name, module in _stub_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("payload_walk_launch", LAUNCH_FILE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _node_parameters(launch_module: types.ModuleType, **arguments: str) -> dict[str, list[Any]]:
    context = {"mode": "reactive", "params_file": "", "record": "false", "realtime": "false", "scenario": "test-1",
               **arguments}
    nodes = launch_module._nodes(context)
    return {node.kwargs["name"]: node.kwargs["parameters"] for node in nodes}


@pytest.mark.parametrize(("scenario", "mode"), [("test-3", "reactive"), ("test-4", "nominal")])
def test_launch_starts_the_graph_with_the_scenario_start_parameters(
    launch_module: types.ModuleType, scenario: str, mode: str
) -> None:
    parameters = _node_parameters(launch_module, scenario=scenario, mode=mode, params_file="/tmp/mine.yaml")
    assert set(parameters) == {"sim_bridge", "com_estimator", "com_planner", "whole_body_controller",
                               "scenario_driver", "bag_recorder"}
    expected = load_scenario(scenario).node_parameters(reactive=mode == "reactive")
    for name, values in parameters.items():
        if name == "bag_recorder":
            continue
        files, overrides, user_file = values[:2], values[2], values[3]
        assert [Path(f).name for f in files] == ["shared.yaml", f"{name}.yaml"]
        assert user_file == "/tmp/mine.yaml"  # last: it overrides everything
        for key, value in expected.get(name, {}).items():
            assert overrides[key] == value, (name, key)
        assert overrides["use_sim_time"] is (name != "sim_bridge")
    assert parameters["scenario_driver"][2]["scenario"] == scenario
    planner = parameters["com_planner"][2]
    assert planner["use_estimated_offset"] is (mode == "reactive")
    if scenario == "test-3":
        assert planner["terrain_step_enabled"] and parameters["sim_bridge"][2]["terrain_step_enabled"]
    else:
        assert planner["gamma"] == 0.0


def test_launch_refuses_an_unknown_mode(launch_module: types.ModuleType) -> None:
    with pytest.raises(RuntimeError, match="mode must be"):
        _node_parameters(launch_module, mode="sideways")


def test_launch_realtime_argument_sets_the_timing_parameters(launch_module: types.ModuleType) -> None:
    lockstep = _node_parameters(launch_module)
    realtime = _node_parameters(launch_module, realtime="true")
    assert "lockstep" not in lockstep["sim_bridge"][2]  # the config/ default: lockstep
    for name, values in timing_parameters(True).items():
        assert {k: realtime[name][2][k] for k in values} == values, name
    assert realtime["sim_bridge"][2]["lockstep"] is False
    with pytest.raises(RuntimeError, match="realtime must be"):
        _node_parameters(launch_module, realtime="maybe")
