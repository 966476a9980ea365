"""What a bag stores about a topic besides its messages: type, type hash and the publishers' offered QoS."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from centauro_payload_walk.errors import ConfigError

# rmw's string names of the QoS policies (rosbag2 metadata version 9 writes these, not the enum integers).
HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown", "best_available")
_TYPE_NAME = re.compile(r"^[A-Za-z][\w]*/(msg|srv|action)/[A-Za-z][\w]*$")


def _check_choice(field: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(field, f"'{value}' is not one of {choices}")


def _duration(total_ns: int) -> dict[str, int]:
    # rmw's infinite duration (INT64_MAX ns) splits into exactly what rosbag2 writes: 9223372036 s, 854775807 ns.
    return {"sec": total_ns // 1_000_000_000, "nsec": total_ns % 1_000_000_000}


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's QoS profile, as rosbag2 records it for replay (policies by their rmw string names)."""

    history: str
    depth: int
    reliability: str
    durability: str
    deadline_ns: int
    lifespan_ns: int
    liveliness: str
    liveliness_lease_duration_ns: int
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        _check_choice("history", self.history, HISTORY)
        _check_choice("reliability", self.reliability, RELIABILITY)
        _check_choice("durability", self.durability, DURABILITY)
        _check_choice("liveliness", self.liveliness, LIVELINESS)
        for name in ("depth", "deadline_ns", "lifespan_ns", "liveliness_lease_duration_ns"):
            if getattr(self, name) < 0:
                raise ConfigError(name, f"must be >= 0, got {getattr(self, name)}")

    def to_metadata(self) -> dict[str, Any]:
        """The rosbag2 (metadata version 9) mapping of this profile."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _duration(self.deadline_ns),
            "lifespan": _duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }


@dataclass(frozen=True)
class RecordedTopic:
    """A topic as a bag declares it: name, ROS 2 interface type, RIHS01 type hash, offered QoS of its publishers."""

    name: str
    type: str  # e.g. "geometry_msgs/msg/PointStamped"
    type_description_hash: str  # "RIHS01_<64 hex>" or "" when unknown
    offered_qos: tuple[OfferedQos, ...] = ()
    serialization_format: str = "cdr"

    def __post_init__(self) -> None:
        if not self.name.startswith("/"):
            raise ConfigError("name", f"topic name '{self.name}' must be fully qualified (start with '/')")
        if not _TYPE_NAME.match(self.type):
            raise ConfigError("type", f"'{self.type}' is not a ROS 2 interface name like 'pkg/msg/Type'")
        if self.type_description_hash and not re.fullmatch(r"RIHS01_[0-9a-f]{64}", self.type_description_hash):
            raise ConfigError("type_description_hash", f"'{self.type_description_hash}' is not a RIHS01 hash")
