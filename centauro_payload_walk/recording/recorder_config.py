"""The recorder's configuration (frozen, validated); defaults live in config/bag_recorder.yaml."""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.recording.bag_writer import COMPRESSIONS


def parse_topic_list(field: str, text: str) -> tuple[str, ...]:
    """"/a /b,/c" -> ("/a", "/b", "/c"); every name must be fully qualified."""
    names = tuple(name for name in re.split(r"[\s,]+", text.strip()) if name)
    relative = [name for name in names if not name.startswith("/")]
    if relative:
        raise ConfigError(field, f"topic names must start with '/': {relative}")
    return names


@dataclass(frozen=True)
class RecorderConfig:
    bag_path: str  # "" = bags/run_<local date_time>
    topics: tuple[str, ...]  # empty = all discovered topics
    exclude_topics: tuple[str, ...]
    compression: str
    chunk_size_bytes: int
    flush_period_s: float
    write_period_s: float
    discovery_period_s: float
    queue_depth: int
    max_duration_s: float  # 0 = until stopped

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise ConfigError("compression", f"'{self.compression}' is not one of {sorted(COMPRESSIONS)}")
        if self.chunk_size_bytes < 1024:
            raise ConfigError("chunk_size_bytes", f"must be >= 1024, got {self.chunk_size_bytes}")
        for name in ("flush_period_s", "write_period_s", "discovery_period_s"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(name, f"must be > 0, got {getattr(self, name)}")
        if self.write_period_s > self.flush_period_s:
            raise ConfigError("write_period_s", f"{self.write_period_s} s > flush_period_s {self.flush_period_s} s")
        if self.queue_depth < 1:
            raise ConfigError("queue_depth", f"must be >= 1, got {self.queue_depth}")
        if self.max_duration_s < 0.0:
            raise ConfigError("max_duration_s", f"must be >= 0 (0 = until stopped), got {self.max_duration_s}")

    @classmethod
    def from_parameters(cls, values: dict[str, Any]) -> RecorderConfig:
        return cls(
            bag_path=str(values["bag_path"]),
            topics=parse_topic_list("topics", str(values["topics"])),
            exclude_topics=parse_topic_list("exclude_topics", str(values["exclude_topics"])),
            compression=str(values["compression"]),
            chunk_size_bytes=int(values["chunk_size_bytes"]),
            flush_period_s=float(values["flush_period_s"]),
            write_period_s=float(values["write_period_s"]),
            discovery_period_s=float(values["discovery_period_s"]),
            queue_depth=int(values["queue_depth"]),
            max_duration_s=float(values["max_duration_s"]),
        )

    def selects(self, topic_name: str) -> bool:
        if topic_name in self.exclude_topics:
            return False
        return not self.topics or topic_name in self.topics

    def resolved_bag_path(self, now: datetime) -> Path:
        if self.bag_path:
            return Path(self.bag_path)
        return Path("bags") / now.strftime("run_%Y%m%d_%H%M%S")
