"""`node_group`: several of the graph's nodes in one process, e.g. `node_group scenario_driver bag_recorder
--ros-args --params-file driver.yaml --params-file recorder.yaml`.

Each node keeps its own executable (`ros2 run centauro_payload_walk scenario_driver`); this one builds the named
nodes, each under its own name, in one rclpy context and spins them on one executor (ros/node_main.run_nodes). Why:
nodes in one context share its DDS participant, and a writer sends a message once per participant it reaches, not
once per reader, so every topic both nodes read costs its publisher one delivery instead of two (and the process,
its interpreter and its DDS threads exist once). `payload_walk up --group scenario_driver+bag_recorder --group
com_estimator+com_planner` runs the graph so (docs/timing_history.md, seventh round). The nodes share
one thread, so their callbacks run one after another: in lockstep the estimator's and planner's steps do anyway;
in real time the driver's /cmd_vel (stale for the planner after 0.5 s) would queue behind the recorder's work.

Parameter files are keyed by node name (graph_parameters.NodeStart), so each node takes its own entries; a
`__node:=` remap would rename every node of the process and is refused. A node ending its own run (the driver
when its scenario is done) ends the process, and every node in it is destroyed (the recorder finalises its bag).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Sequence

from centauro_payload_walk.errors import BagError, ConfigError

# node name -> (module, class): the nodes a group may hold
NODE_CLASSES: dict[str, tuple[str, str]] = {
    "scenario_driver": ("centauro_payload_walk.ros.scenario_driver_node", "ScenarioDriver"),
    "bag_recorder": ("centauro_payload_walk.ros.recorder_node", "BagRecorder"),
    "com_estimator": ("centauro_payload_walk.ros.com_estimator_node", "ComEstimatorNode"),
    "com_planner": ("centauro_payload_walk.ros.com_planner_node", "ComPlannerNode"),
    "whole_body_controller": ("centauro_payload_walk.ros.whole_body_controller_node", "WholeBodyControllerNode"),
    "sim_bridge": ("sim_bridge.bridge_node", "SimBridgeNode"),
}
BUILT_UNINTERRUPTED = frozenset({"bag_recorder"})  # its constructor opens the bag: a stop waits until it is built


def group_names(argv: Sequence[str]) -> list[str]:
    """The node names before `--ros-args`; ConfigError for an unknown or repeated one, none, or a `__node` remap."""
    ros_args = list(argv[argv.index("--ros-args"):]) if "--ros-args" in argv else []
    names = list(argv[:len(argv) - len(ros_args)])
    if not names:
        raise ConfigError("node_group", f"name the nodes to run, of {sorted(NODE_CLASSES)}")
    unknown = sorted(set(names) - set(NODE_CLASSES))
    if unknown:
        raise ConfigError("node_group", f"unknown nodes {unknown}; known: {sorted(NODE_CLASSES)}")
    if len(set(names)) != len(names):
        raise ConfigError("node_group", f"a node named twice in {names}")
    if any("__node:=" in arg for arg in ros_args):
        raise ConfigError("node_group", "a __node:= remap would give every node of the group that name")
    return names


def _maker(name: str) -> Callable[[], object]:
    module, cls = NODE_CLASSES[name]
    return lambda: getattr(importlib.import_module(module), cls)()


def main(argv: Sequence[str] | None = None) -> int:
    from centauro_payload_walk.ros.node_main import run_nodes

    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        names = group_names(argv)
    except ConfigError as err:
        print(f"node_group: {err}", file=sys.stderr)
        return 2
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    try:
        return run_nodes([_maker(name) for name in names], args=[sys.argv[0], *ros_args],
                         interrupt_building=not BUILT_UNINTERRUPTED.intersection(names))
    except (BagError, ConfigError) as err:  # a node refused its parameters or its bag, as its own executable says
        print(f"node_group: error: {err}", file=sys.stderr)
        return 2
