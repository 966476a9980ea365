"""The payload-walking node graph for users with a full ROS 2 Jazzy install.

    ros2 launch centauro_payload_walk payload_walk.launch.py scenario:=test-1 mode:=reactive record:=true

The same nodes, parameter files and scenario start parameters (terrain, payload, planner overrides:
`Scenario.node_parameters`) as `payload_walk up` (the pip route). `params_file` (optional) is applied last to every
node, so it can override any default of config/*.yaml.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from centauro_payload_walk.run_mode import timing_parameters
from centauro_payload_walk.scenario import load_scenario
from launch import LaunchDescription

PACKAGE = "centauro_payload_walk"
NODES = ("sim_bridge", "com_estimator", "com_planner", "whole_body_controller", "scenario_driver")


def _nodes(context, *args, **kwargs):
    share = get_package_share_directory(PACKAGE)
    mode = LaunchConfiguration("mode").perform(context)
    if mode not in ("reactive", "nominal"):
        raise RuntimeError(f"mode must be 'reactive' or 'nominal', got '{mode}'")
    user_params = LaunchConfiguration("params_file").perform(context)
    scenario = LaunchConfiguration("scenario").perform(context)
    start = load_scenario(scenario).node_parameters(reactive=mode == "reactive")  # terrain, payload, planner
    realtime = LaunchConfiguration("realtime").perform(context).lower()
    if realtime not in ("true", "false"):
        raise RuntimeError(f"realtime must be 'true' or 'false', got '{realtime}'")
    timing = timing_parameters(realtime == "true")  # lockstep (default) or real time
    actions = []
    for name in NODES:
        params = [os.path.join(share, "config", "shared.yaml"), os.path.join(share, "config", f"{name}.yaml")]
        overrides = {"use_sim_time": name != "sim_bridge", **start.get(name, {}), **timing.get(name, {})}
        if name == "scenario_driver":
            overrides["scenario"] = scenario
        params.append(overrides)
        if user_params:
            params.append(user_params)
        actions.append(Node(package=PACKAGE, executable=name, name=name, parameters=params, output="screen"))
    actions.append(Node(
        package=PACKAGE, executable="bag_recorder", name="bag_recorder", output="screen",
        parameters=[os.path.join(share, "config", "bag_recorder.yaml"), {"use_sim_time": True}],
        condition=IfCondition(LaunchConfiguration("record")),
    ))
    return actions


def generate_launch_description():
    return LaunchDescription([
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE",
                               os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")),
        DeclareLaunchArgument("scenario", default_value="test-1", description="scenario name (scenarios/*.yaml)"),
        DeclareLaunchArgument("mode", default_value="reactive", description="reactive | nominal"),
        DeclareLaunchArgument("params_file", default_value="", description="extra parameter file, applied last"),
        DeclareLaunchArgument("record", default_value="false", description="record an MCAP bag"),
        DeclareLaunchArgument("realtime", default_value="false",
                              description="true: the simulator steps on the wall clock, no node waits for inputs"),
        OpaqueFunction(function=_nodes),
    ])
