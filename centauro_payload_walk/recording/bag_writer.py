"""Writes a rosbag2 directory with MCAP storage, the way rosbag2's MCAP plugin in ROS 2 Jazzy lays it out.

`<bag>/<bag name>_0.mcap` (profile "ros2", schemas "ros2msg" with the full definition text, channels "cdr" with
`offered_qos_profiles` and `topic_type_hash` metadata, a "rosbag2" metadata record) plus `<bag>/metadata.yaml`.
Chunks are compressed (zstd or lz4) and carry CRCs. `flush()` puts the open chunk on disk, so a killed process
loses at most what arrived since the last flush; the metadata.yaml is written only by `close()`.
"""

from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType
from typing import Any

from mcap.data_stream import RecordBuilder
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from centauro_payload_walk.errors import BagError, ConfigError
from centauro_payload_walk.recording.bag_metadata import (
    BagSummary,
    metadata_yaml,
    qos_profiles_yaml,
    serialized_metadata,
)
from centauro_payload_walk.recording.message_definitions import MessageDefinitions
from centauro_payload_walk.recording.topic_info import RecordedTopic

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
METADATA_FILE = "metadata.yaml"
_LIBRARY = "centauro_payload_walk (mcap-python)"


class _PackedChunkIndexes:
    """Chunk index records already serialised, in chunk order, standing in the MCAP writer's list of chunk indexes:
    `finish()` writes them into the summary section as it would its own `ChunkIndex` objects (same bytes).

    mcap-python keeps one ChunkIndex per chunk until `finish()`, a dict entry and an int per channel: ~4 kB a chunk
    with the graph's 45 topics. The recorder closes a chunk at least once a second of wall clock (flush_period_s),
    so that grew the recorder by ~4 kB per wall second, the whole run (docs/faults_history.md: soak); as bytes,
    ~0.5 kB."""

    def __init__(self) -> None:
        self.records = bytearray()
        self.count = 0

    def write(self, stream: RecordBuilder) -> None:
        stream.write(self.records)


class BagWriter:
    """One bag being written. Not thread-safe: the caller serialises add_topic/write/flush/close."""

    def __init__(
        self,
        bag_dir: Path | str,
        compression: str = "zstd",
        chunk_size_bytes: int = 1 << 20,
        definitions: MessageDefinitions | None = None,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ConfigError("compression", f"'{compression}' is not one of {sorted(COMPRESSIONS)}")
        if chunk_size_bytes < 1024:
            raise ConfigError("chunk_size_bytes", f"must be >= 1024, got {chunk_size_bytes}")
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and (not self.bag_dir.is_dir() or any(self.bag_dir.iterdir())):
            raise BagError(self.bag_dir, "exists already and is not an empty directory; not overwriting")
        try:
            self.bag_dir.mkdir(parents=True, exist_ok=True)
            self.mcap_path = self.bag_dir / f"{self.bag_dir.name}_0.mcap"
            self._file = self.mcap_path.open("xb")
        except OSError as err:
            raise BagError(self.bag_dir, f"cannot create the bag: {err.strerror or err}") from None
        self._definitions = definitions or MessageDefinitions()
        self._mcap = McapWriter(
            self._file,
            chunk_size=chunk_size_bytes,
            compression=COMPRESSIONS[compression],
            enable_crcs=True,
            enable_data_crcs=True,
        )
        self._mcap.start(profile="ros2", library=_LIBRARY)
        # mcap-python 1.6's own list (private: requirements.txt pins the version; test_recording_writer checks the
        # file is byte for byte what mcap writes without this and that the index no longer grows per chunk)
        self._chunk_indexes: list[Any] | None = getattr(self._mcap, "_Writer__chunk_indices", None)
        self._packed_indexes = _PackedChunkIndexes()
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._topics: dict[str, RecordedTopic] = {}
        self._counts: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self.closed = False

    @property
    def topics(self) -> tuple[RecordedTopic, ...]:
        return tuple(self._topics.values())

    def has_topic(self, name: str) -> bool:
        return name in self._topics

    def add_topic(self, topic: RecordedTopic) -> RecordedTopic:
        """Declares a topic (schema once per type, one channel per topic); returns it with its type hash filled in."""
        self._check_open()
        if topic.name in self._topics:
            raise BagError(self.bag_dir, f"topic {topic.name} was added twice")
        definition = self._definitions.lookup(topic.type)
        if not topic.type_description_hash and definition.rihs01:
            topic = RecordedTopic(
                name=topic.name,
                type=topic.type,
                type_description_hash=definition.rihs01,
                offered_qos=topic.offered_qos,
                serialization_format=topic.serialization_format,
            )
        if topic.type not in self._schema_ids:
            self._schema_ids[topic.type] = self._mcap.register_schema(
                name=topic.type, encoding=definition.encoding, data=definition.text.encode()
            )
        self._channel_ids[topic.name] = self._mcap.register_channel(
            topic=topic.name,
            message_encoding=topic.serialization_format,
            schema_id=self._schema_ids[topic.type],
            metadata={"offered_qos_profiles": qos_profiles_yaml(topic), "topic_type_hash": topic.type_description_hash},
        )
        self._topics[topic.name] = topic
        self._counts[topic.name] = 0
        return topic

    def write(self, topic_name: str, log_time_ns: int, data: bytes) -> None:
        """One serialized (CDR) message received at `log_time_ns` (also stored as its publish time)."""
        self._check_open()
        channel_id = self._channel_ids.get(topic_name)
        if channel_id is None:
            raise BagError(self.bag_dir, f"topic {topic_name} was not added before writing to it")
        if log_time_ns < 0:
            raise BagError(self.bag_dir, f"negative log time {log_time_ns} ns on {topic_name}")
        sequence = self._counts[topic_name]
        self._mcap.add_message(
            channel_id=channel_id, log_time=log_time_ns, data=data, publish_time=log_time_ns, sequence=sequence
        )
        self._counts[topic_name] = sequence + 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)

    def flush(self) -> None:
        """Closes the open chunk and hands everything to the OS (survives a killed process, not a power cut)."""
        self._check_open()
        self._mcap.flush()
        self._pack_chunk_indexes()

    def summary(self) -> BagSummary:
        return BagSummary(
            relative_file_path=self.mcap_path.name,
            topics=self.topics,
            message_counts=dict(self._counts),
            start_time_ns=self._start_ns or 0,
            end_time_ns=self._end_ns,
        )

    def close(self) -> BagSummary:
        """Finalises the MCAP file (summary, index, CRCs) and writes metadata.yaml. Idempotent."""
        summary = self.summary()
        if self.closed:
            return summary
        self.closed = True
        try:
            self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata(summary)})
            self._mcap.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()
        temporary = self.bag_dir / f".{METADATA_FILE}.tmp"
        temporary.write_text(metadata_yaml(summary), encoding="utf-8")
        temporary.replace(self.bag_dir / METADATA_FILE)
        return summary

    def _pack_chunk_indexes(self) -> None:
        """The chunk indexes the MCAP writer added since the last call, serialised into the packed ones."""
        indexes = self._chunk_indexes
        if indexes is None:
            return
        new = [index for index in indexes if index is not self._packed_indexes]
        if not new:
            return
        builder = RecordBuilder()
        for index in new:
            index.write(builder)
        self._packed_indexes.records += builder.end()
        self._packed_indexes.count += len(new)
        indexes[:] = [self._packed_indexes]

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(self.bag_dir, "the bag is closed")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
