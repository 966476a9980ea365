"""The runtime parameter dump that a restarted node starts from (ROS-free).

Every parameter a node accepts while it runs (`payload_walk param set`, `ros2 param set`, the scenario driver's
payload changes) is written at once into one parameter file for that node, replaced atomically (write + rename),
so a kill at any moment leaves the previous or the new file, never half of one. Both launchers hand this file to
the node as its LAST --params-file, after its resolved parameters: a node restarted with `payload_walk up
--respawn` or `respawn:=true` starts with every change made to its predecessor (rcl: the entry created last wins).
Before any change the file holds only the node's `use_sim_time`, which rcl needs as a non-empty entry.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import yaml

DUMP_PARAMETER = "parameter_dump_file"  # where the node writes its runtime changes ('' = nowhere)


def dump_path(directory: Path, node_name: str) -> Path:
    return Path(directory) / f"{node_name}.runtime.yaml"


def write_dump(path: Path, node_fqn: str, values: Mapping[str, object]) -> None:
    """`values` as the node's parameter file at `path`, atomically."""
    path = Path(path)
    text = yaml.safe_dump({node_fqn: {"ros__parameters": dict(values)}}, sort_keys=True)
    partial = path.with_name(path.name + ".partial")
    with open(partial, "w", encoding="utf-8") as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(partial, path)


def read_dump(path: Path, node_fqn: str) -> dict[str, object]:
    """The values of a dump written by `write_dump` ({} if there is none)."""
    path = Path(path)
    if not path.exists():
        return {}
    document = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    return dict((document.get(node_fqn) or {}).get("ros__parameters") or {})
