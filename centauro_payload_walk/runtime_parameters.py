"""The runtime parameter dump that a restarted node starts from, and each node's parameter files (ROS-free).

Every parameter a node accepts while it runs (`payload_walk param set`, `ros2 param set`, the scenario driver's
payload changes) is written at once into one parameter file for that node, replaced atomically (write + rename),
so a kill at any moment leaves the previous or the new file, never half of one. Both launchers hand a RESPAWNABLE
node this file as its second and last --params-file, after its one resolved file (graph_parameters): both files
are keyed by the node's fully qualified name, so rcl adds the dump's values to the entry the first file created
and they win (parameter_files, rule 1). A node restarted by `payload_walk up --respawn` or `respawn:=true` thus
starts with every change made to its predecessor. Before any change the dump holds only the node's `use_sim_time`,
which rcl needs as a non-empty entry.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

from centauro_payload_walk.graph_parameters import NodeStart
from centauro_payload_walk.parameter_files import ParameterValue, parameter_file_text, read_parameter_file

DUMP_PARAMETER = "parameter_dump_file"  # where the node writes its runtime changes ('' = nowhere)
# Restarted by --respawn / respawn:=true when they die: the nodes whose state the robot can do without for a while.
# The simulator is the world (its death ends the run), the scenario driver's exit ends the run, and a restarted
# recorder could not write into its bag again.
RESPAWNABLE = ("com_estimator", "com_planner", "whole_body_controller")


def dump_path(directory: Path, node_name: str) -> Path:
    return Path(directory) / f"{node_name}.runtime.yaml"


def node_parameter_files(start: NodeStart, directory: Path) -> list[Path]:
    """The --params-file arguments of `start`, written into `directory`, for both launchers: its resolved file
    (with `parameter_dump_file` for a RESPAWNABLE node) and that node's runtime dump, created if missing (a
    restarted node is given the one its predecessor wrote)."""
    if start.name not in RESPAWNABLE:
        return [start.write_parameter_file(directory)]
    dump = dump_path(directory, start.name)
    resolved = replace(start, parameters={**start.parameters, DUMP_PARAMETER: str(dump)})
    if not dump.exists():
        write_dump(dump, start.fqn, {"use_sim_time": start.parameters.get("use_sim_time", False)})
    return [resolved.write_parameter_file(directory), dump]


def write_dump(path: Path, node_fqn: str, values: Mapping[str, ParameterValue]) -> None:
    """`values` as the node's parameter file at `path`, atomically."""
    path = Path(path)
    partial = path.with_name(path.name + ".partial")
    with open(partial, "w", encoding="utf-8") as stream:
        stream.write(parameter_file_text(node_fqn, dict(values)))
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(partial, path)


def read_dump(path: Path, node_fqn: str) -> dict[str, ParameterValue]:
    """The values of a dump written by `write_dump` ({} if there is none), typed as rcl types them."""
    path = Path(path)
    if not path.exists():
        return {}
    return read_parameter_file(path).for_node(node_fqn)
