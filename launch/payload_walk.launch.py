"""The payload-walking node graph for users with a full ROS 2 Jazzy install.

    ros2 launch centauro_payload_walk payload_walk.launch.py scenario:=test-1 mode:=reactive record:=true

A thin shell over graph_parameters.graph_starts, which `payload_walk up` uses too: the same nodes, and each node gets
the same single parameter file (config/shared.yaml, config/<node>.yaml, the scenario's start parameters, the mode
and use_sim_time, then `params_file` last, resolved with the precedence documented in graph_parameters). The
launch ends when the scenario driver does, like `payload_walk up`.
Not `parameters=[files..., {dict}]`: launch_ros writes a dict under `/**`, which loses to the node-name entries of
config/*.yaml whatever the order (parameter_files explains rcl's rule).
"""

import os
import shutil
import tempfile
from pathlib import Path

from launch.actions import (
    DeclareLaunchArgument,
    OpaqueFunction,
    RegisterEventHandler,
    SetEnvironmentVariable,
    Shutdown,
)
from launch.event_handlers import OnShutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from centauro_payload_walk.graph_parameters import graph_starts
from launch import LaunchDescription

PACKAGE = "centauro_payload_walk"
STOP_TIMEOUT_S = "10"  # SIGINT -> SIGTERM after this, as payload_walk up (ProcessGraph.stop); the driver takes ~4.5 s
ARGUMENTS = (  # name, default, description
    ("scenario", "test-1", "scenario name (scenarios/*.yaml) or path"),
    ("mode", "reactive", "reactive | nominal"),
    ("params_file", "", "ROS 2 parameter file applied after config/ and the scenario (see graph_parameters.py)"),
    ("record", "false", "true: record an MCAP bag"),
    ("realtime", "false", "true: the simulator steps on the wall clock, no node waits for inputs (default: lockstep)"),
    ("bag_path", "", "with record: the bag directory ('' = bags/run_<time> under the working directory)"),
    ("results_dir", "", "where the scenario driver writes metrics.json ('' = <bag_path>-judged with a bag_path, "
                        "else none)"),
)


def _flag(name, text):
    if text.lower() not in ("true", "false", "1", "0"):
        raise ValueError(f"{name} must be true or false, got '{text}'")
    return text.lower() in ("true", "1")


def _nodes(context, *args, **kwargs):
    value = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    starts = graph_starts(value["scenario"], value["mode"], [value["params_file"]] if value["params_file"] else [],
                          bag_path=value["bag_path"] if _flag("record", value["record"]) else None,
                          results_dir=value["results_dir"] or None, realtime=_flag("realtime", value["realtime"]))
    directory = Path(tempfile.mkdtemp(prefix="payload_walk_params_"))
    return [
        RegisterEventHandler(OnShutdown(on_shutdown=lambda event, context: shutil.rmtree(directory, True))),
        *(Node(package=PACKAGE, executable=start.executable, name=start.name, output="screen",
               parameters=[str(start.write_parameter_file(directory))], sigterm_timeout=STOP_TIMEOUT_S,
               on_exit=Shutdown(reason="the scenario is done") if start.name == "scenario_driver" else None)
          for start in starts),
    ]


def generate_launch_description():
    return LaunchDescription([
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE",
                               os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")),
        *(DeclareLaunchArgument(name, default_value=default, description=description)
          for name, default, description in ARGUMENTS),
        OpaqueFunction(function=_nodes),
    ])
