"""rosbag2's bag description (metadata.yaml, version 9 = ROS 2 Jazzy), also embedded in the MCAP file."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from centauro_payload_walk.recording.topic_info import RecordedTopic

METADATA_VERSION = 9  # rosbag2 in ROS 2 Jazzy
ROS_DISTRO = "jazzy"
STORAGE_IDENTIFIER = "mcap"


@dataclass(frozen=True)
class BagSummary:
    """Counts and time span of what was written; times are the messages' log times [ns]."""

    relative_file_path: str
    topics: tuple[RecordedTopic, ...]
    message_counts: Mapping[str, int]  # topic name -> messages written
    start_time_ns: int
    end_time_ns: int

    @property
    def message_count(self) -> int:
        return sum(self.message_counts.values())

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_time_ns - self.start_time_ns) if self.message_count else 0


def qos_profiles_yaml(topic: RecordedTopic) -> str:
    """The `offered_qos_profiles` string rosbag2's MCAP plugin stores in each channel's metadata."""
    return _dump([qos.to_metadata() for qos in topic.offered_qos]) if topic.offered_qos else ""


def bag_information(summary: BagSummary) -> dict[str, Any]:
    """The `rosbag2_bagfile_information` mapping (what `ros2 bag info` shows)."""
    start_ns = summary.start_time_ns if summary.message_count else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": summary.duration_ns},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": summary.message_count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": topic.name,
                    "type": topic.type,
                    "serialization_format": topic.serialization_format,
                    "offered_qos_profiles": [qos.to_metadata() for qos in topic.offered_qos],
                    "type_description_hash": topic.type_description_hash,
                },
                "message_count": summary.message_counts.get(topic.name, 0),
            }
            for topic in summary.topics
        ],
        # Chunk compression is an MCAP storage detail; rosbag2 leaves these empty for it.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [summary.relative_file_path],
        "files": [
            {
                "path": summary.relative_file_path,
                "starting_time": {"nanoseconds_since_epoch": start_ns},
                "duration": {"nanoseconds": summary.duration_ns},
                "message_count": summary.message_count,
            }
        ],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }


def metadata_yaml(summary: BagSummary) -> str:
    """The full metadata.yaml text."""
    return _dump({"rosbag2_bagfile_information": bag_information(summary)})


def serialized_metadata(summary: BagSummary) -> str:
    """The MCAP "rosbag2" metadata record's `serialized_metadata` value (the mapping without the top key)."""
    return _dump(bag_information(summary))


def _dump(document: Sequence[Any] | Mapping[str, Any]) -> str:
    return yaml.safe_dump(document, sort_keys=False, default_flow_style=False)
