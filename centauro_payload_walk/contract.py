"""The topic contract (msg_defs/topics.yaml) as data: the one place code gets topic names from."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import yaml

from centauro_payload_walk.errors import ContractError
from centauro_payload_walk.resources import share_dir

FOOT_KEYS = ("lf", "rf", "lh", "rh")  # contract order of the legs: LF, RF, LH, RH = legs 1..4


@dataclass(frozen=True)
class TopicSpec:
    key: str
    name: str
    type: str  # ROS 2 interface name, e.g. "sensor_msgs/msg/JointState"
    frame: str
    rate_hz: Any
    fields: dict[str, str]


@lru_cache(maxsize=1)
def _contract() -> dict[str, Any]:
    with open(share_dir() / "msg_defs" / "topics.yaml", encoding="utf-8") as stream:
        return yaml.safe_load(stream)


def topic(key: str) -> TopicSpec:
    """The contract entry `key` (e.g. "joint_states")."""
    topics = _contract()["topics"]
    if key not in topics:
        raise ContractError(f"topic key '{key}' is not in msg_defs/topics.yaml; known: {sorted(topics)}")
    entry = topics[key]
    return TopicSpec(
        key=key,
        name=entry["name"],
        type=entry["type"],
        frame=entry.get("frame", ""),
        rate_hz=entry.get("rate_hz"),
        fields=dict(entry.get("fields", {})),
    )


def topic_name(key: str) -> str:
    return topic(key).name


def service_name(key: str) -> str:
    services = _contract()["services"]
    if key not in services:
        raise ContractError(f"service key '{key}' is not in msg_defs/topics.yaml; known: {sorted(services)}")
    return str(services[key]["name"])


def all_topics() -> list[TopicSpec]:
    return [topic(key) for key in _contract()["topics"]]
