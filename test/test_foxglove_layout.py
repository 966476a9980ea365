"""docs/foxglove/payload_walk_layout.json against Foxglove's layout format (LayoutData: configById, layout mosaic,
globalVariables, userNodes, playbackConfig; Plot paths with value / enabled / timestampMethod) and our contract."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

from centauro_payload_walk.contract import all_topics
from centauro_payload_walk.robot_model import load_robot_model

LAYOUT = json.loads((Path(__file__).resolve().parent.parent / "docs" / "foxglove" / "payload_walk_layout.json")
                    .read_text(encoding="utf-8"))
STORE = get_typestore(Stores.ROS2_JAZZY)
TOPICS = {spec.name: spec.type for spec in all_topics()}
SCRIPT = LAYOUT["userNodes"]["vertical_force_sum"]["sourceCode"]
SCRIPT_OUTPUT = re.search(r'export const output = "([^"]+)"', SCRIPT).group(1)  # type: ignore[union-attr]


def _leaves(node: object) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert isinstance(node, dict) and node["direction"] in ("row", "column"), node
    return _leaves(node["first"]) + _leaves(node["second"])


def _field_exists(type_name: str, fields: list[str]) -> bool:
    """Whether e.g. ["poses[0]", "pose", "position", "x"] is a path into `type_name` (rosbags' Jazzy definitions)."""
    for index, name in enumerate(fields):
        name = name.split("[")[0]
        entries = dict(STORE.fielddefs[type_name][1])
        if name not in entries:
            return False
        kind, detail = entries[name]
        if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            kind, detail = detail[0]
        if kind == Nodetype.BASE:
            return index == len(fields) - 1
        type_name = detail
    return False


def test_layout_has_foxgloves_structure() -> None:
    assert {"configById", "globalVariables", "userNodes", "layout", "playbackConfig"} <= set(LAYOUT)
    leaves = _leaves(LAYOUT["layout"])
    assert sorted(leaves) == sorted(LAYOUT["configById"]) and len(set(leaves)) == len(leaves)
    assert {panel.split("!")[0] for panel in leaves} == {"3D", "Plot"}


def test_3d_panel_follows_the_robot_and_shows_the_markers() -> None:
    panel = LAYOUT["configById"]["3D!robot"]
    assert panel["followTf"] == "pelvis" and load_robot_model().model.existFrame("pelvis")
    shown = {name for name, settings in panel["topics"].items() if settings["visible"]}
    assert shown == {"/robot_description", "/com_planner/markers", "/sim/ground_truth/markers", "/com_planner/plan",
                     "/com_planner/zmp_plan"}
    assert shown <= set(TOPICS)


@pytest.mark.parametrize("panel", [p for p in LAYOUT["configById"] if p.startswith("Plot!")])
def test_every_plotted_path_is_a_field_of_a_recorded_topic(panel: str) -> None:
    config = LAYOUT["configById"][panel]
    assert config["xAxisVal"] == "timestamp" and config["paths"]
    for path in config["paths"]:
        assert path["enabled"] is True and path["timestampMethod"] in ("receiveTime", "headerStamp")
        topic, *fields = path["value"].split(".")
        if topic == SCRIPT_OUTPUT:
            assert re.search(rf"\b{fields[0]}: number", SCRIPT), path
            continue
        assert topic in TOPICS, path
        assert _field_exists(TOPICS[topic], fields), path
        if path["timestampMethod"] == "headerStamp":
            assert "header" in dict(STORE.fielddefs[TOPICS[topic]][1]), path


def test_force_sum_script_reads_contract_topics() -> None:
    inputs = set(re.findall(r'"(/[a-z_/]+)"', SCRIPT.split("export const inputs")[0]))
    assert inputs == {f"/{source}/contact_forces/{foot}" for source in ("com_estimator", "sim/ground_truth")
                      for foot in ("lf", "rf", "lh", "rh")} | {"/sim/ground_truth/payload_mass"}
    assert inputs <= set(TOPICS)
    assert "export default function script" in SCRIPT and SCRIPT_OUTPUT.startswith("/studio_script/")
