"""What each node of the payload-walking graph starts with, the same for both launchers (ROS-free).

`payload_walk up` (cli/up.py) and `ros2 launch centauro_payload_walk payload_walk.launch.py` both call
`graph_starts`, and both hand each node exactly one parameter file, written by `NodeStart.write_parameter_file`,
keyed by the node's fully qualified name and holding every resolved value. No precedence is left to rcl, whose
first-appearance rule (see parameter_files) would otherwise let config/<node>.yaml beat anything given later under
`/**`. The layers, a later one overriding an earlier one key by key:

  1. config/shared.yaml     `/**`: the terrain every node that needs it shares
  2. config/<node>.yaml     the node's defaults (the paper's Tables I-III)
  3. the run                the scenario's start parameters (`Scenario.node_parameters`: payload, terrain, planner
                            overrides), the mode (com_planner `use_estimated_offset`), lockstep or real time
                            (`run_mode.timing_parameters`), the loop nodes' `rt_priority`, `use_sim_time` (true
                            for every node but sim_bridge, which makes the clock), scenario_driver's `scenario`,
                            `mode` and `results_dir` (and `judge_bag_path` for a named bag in lockstep), bag_recorder's
                            `bag_path`
  4. the user's files       `--params-file` (repeatable) / `params_file:=`, in the order given. A file applies to a
                            node as rcl would apply that file alone: its entries matching the node (`/**`, `/*`,
                            `name`, `/name`) in the order their keys first appear in it. So a `/**` file and a
                            `ros2 param dump` file (`/name:` keys) both override layers 1-3.

The whole-body controller's servo gains (kp_/kd_<group>) are then set to the simulator's, whose actuators they
are; a user file giving the controller other values than the simulator's is refused.

A value whose type differs from the node's default in config/ (an int for a double, say) is refused here with the
layer that set it, before any node starts: rclpy would refuse it at start-up anyway.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.parameter_files import (
    ParameterLayer,
    ParameterValue,
    parameter_file_text,
    read_parameter_file,
    resolve,
    values_layer,
)
from centauro_payload_walk.resources import parameter_defaults
from centauro_payload_walk.robot_model import SERVO_GAIN_PARAMETERS
from centauro_payload_walk.rt_scheduling import graph_rt_priorities
from centauro_payload_walk.run_mode import (
    EVALUATION_NODES,
    MAX_NICENESS,
    default_rt_priority,
    evaluation_niceness,
    timing_parameters,
)
from centauro_payload_walk.scenario import load_scenario

MODES = ("reactive", "nominal")
GRAPH_NODES = ("sim_bridge", "com_estimator", "com_planner", "whole_body_controller", "scenario_driver")
RECORDER = "bag_recorder"


@dataclass(frozen=True)
class NodeStart:
    """One node process: its executable (console script / ament executable), node name and resolved parameters."""

    executable: str
    name: str
    parameters: Mapping[str, ParameterValue]
    niceness: int = 0  # nice increment the process starts with (0 = the launcher's priority)

    @property
    def fqn(self) -> str:
        return "/" + self.name

    def write_parameter_file(self, directory: Path) -> Path:
        """`<directory>/<name>.yaml`, the one --params-file of this node."""
        path = Path(directory) / f"{self.name}.yaml"
        path.write_text(parameter_file_text(self.fqn, self.parameters), encoding="utf-8")
        return path


def node_start(name: str, run: Mapping[str, object], user_layers: Sequence[ParameterLayer] = ()) -> NodeStart:
    """The node `name` with its layers resolved (`run` = layer 3); ConfigError on a value of the wrong type."""
    fqn = "/" + name
    defaults = parameter_defaults(name)  # layers 1 and 2
    run_layer = values_layer(f"{name}'s start parameters", fqn, run)
    _check_types(fqn, defaults, (run_layer, *user_layers))
    return NodeStart(name, name, {**defaults, **resolve(fqn, (run_layer, *user_layers))})


def _check_types(fqn: str, defaults: Mapping[str, ParameterValue], layers: Sequence[ParameterLayer]) -> None:
    for layer in layers:
        for key, value in layer.for_node(fqn).items():
            if key in defaults and _kind(value) != _kind(defaults[key]):
                raise ConfigError(f"{layer.source}: {fqn[1:]}.{key}",
                                  f"is {_kind(value)} ({value!r}) but the parameter is {_kind(defaults[key])} "
                                  f"(default {defaults[key]!r}); write it as the default is written")


def _kind(value: ParameterValue) -> str:
    if isinstance(value, list):
        return f"a list of {type(value[0]).__name__}"
    return {bool: "a bool", int: "an int", float: "a double", str: "a string"}[type(value)]


def default_results_dir(bag_path: str) -> str:
    """Where a recorded run's judged metrics.json goes unless told: `<bag>-judged/` beside the bag."""
    bag = Path(bag_path)
    return str(bag.parent / f"{bag.name}-judged")


def graph_starts(scenario: str, mode: str, user_files: Sequence[Path | str] = (), bag_path: str | None = None,
                 results_dir: str | None = None, realtime: bool = False,
                 evaluation_nice: int | None = None, rt_priority: int | None = None) -> tuple[NodeStart, ...]:
    """Every node of one run. `bag_path`: None = no recorder, "" = the recorder's own name (bags/run_<time>);
    `results_dir`: None = `default_results_dir(bag_path)` for a named bag, else none; `realtime`: the simulator
    on the wall clock and no node waiting for inputs, instead of lockstep; `evaluation_nice`: nice increment of
    the scenario driver and the recorder, 0..19 (None = run_mode.evaluation_niceness); `rt_priority`: the loop
    nodes' SCHED_FIFO priorities from this top one, 1..99 (rt_scheduling.graph_rt_priorities; 0 = none, None =
    run_mode.default_rt_priority). Raises ConfigError."""
    if mode not in MODES:
        raise ConfigError("mode", f"must be one of {list(MODES)}, got '{mode}'")
    niceness = evaluation_niceness(realtime) if evaluation_nice is None else evaluation_nice
    if isinstance(niceness, bool) or not isinstance(niceness, int) or not 0 <= niceness <= MAX_NICENESS:
        raise ConfigError("evaluation_nice", f"must be an integer in [0, {MAX_NICENESS}], got {niceness!r}")
    priorities = graph_rt_priorities(default_rt_priority(realtime) if rt_priority is None else rt_priority)
    start = load_scenario(scenario).node_parameters(reactive=mode == "reactive")
    user_layers = tuple(read_parameter_file(path) for path in user_files)
    if results_dir is None:
        results_dir = default_results_dir(bag_path) if bag_path else ""
    timing = timing_parameters(realtime)
    run: dict[str, dict[str, object]] = {
        name: {**start.get(name, {}), **timing.get(name, {}), "use_sim_time": name != "sim_bridge"}
        for name in GRAPH_NODES}
    run["scenario_driver"].update(scenario=scenario, mode=mode, results_dir=results_dir)
    if bag_path is not None:
        run[RECORDER] = {"bag_path": bag_path, "use_sim_time": True}
    # lockstep: the judge reads the recorder's samples from its bag, each judged message crosses DDS once. Not in real
    # time: the simulator steps from its start whether the recorder is up or not, and a bag that began 2.3 s late
    # judged 5541 of 6000 ZMP samples (test-1 30 s, a loaded machine, 2026-12-18), the live judge all of them
    if bag_path and not realtime:
        run["scenario_driver"]["judge_bag_path"] = bag_path
        # and the simulator's first step waits for the recorder to read the judged topics: a recorder up after the
        # first steps left a bag 3.2 s short at its start (5351 of 6000 ZMP samples judged, 2026-12-18)
        run["sim_bridge"]["startup_readers"] = RECORDER
    for name, values in run.items():
        if name in priorities:
            values["rt_priority"] = priorities[name]
    starts = {name: replace(node_start(name, values, user_layers), niceness=niceness if name in EVALUATION_NODES else 0)
              for name, values in run.items()}
    starts["whole_body_controller"] = _with_simulator_gains(starts["whole_body_controller"], starts["sim_bridge"],
                                                            user_layers)
    return tuple(starts.values())


def _with_simulator_gains(controller: NodeStart, simulator: NodeStart,
                          user_layers: Sequence[ParameterLayer]) -> NodeStart:
    """The controller with the simulator's servo gains, the ones the robot's joints run with (it reads the setpoint
    its predecessor left from them); ConfigError for a user file setting the controller's own to other values."""
    gains = {name: simulator.parameters[name] for name in SERVO_GAIN_PARAMETERS}
    for layer in user_layers:
        for name, value in layer.for_node(controller.fqn).items():
            if name in gains and value != gains[name]:
                raise ConfigError(f"{layer.source}: {controller.name}.{name}",
                                  f"is {value!r} but the simulator's is {gains[name]!r}: the controller's servo "
                                  f"gains are the simulator's; set {simulator.name}'s (or both under /**)")
    return replace(controller, parameters={**controller.parameters, **gains})
