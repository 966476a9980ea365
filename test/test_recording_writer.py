"""The ROS-free rosbag2/MCAP writer: what rosbags, mcap and rosbag2 Jazzy expect to find in the files."""

from __future__ import annotations

import shutil
import tracemalloc
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from centauro_payload_walk.analysis.bag_reader import read_bag
from centauro_payload_walk.errors import BagError, ConfigError
from centauro_payload_walk.recording.bag_writer import BagWriter
from centauro_payload_walk.recording.message_definitions import MessageDefinitions
from centauro_payload_walk.recording.recorder_config import RecorderConfig, parse_topic_list
from centauro_payload_walk.recording.topic_info import OfferedQos, RecordedTopic

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
INFINITE_NS = 2**63 - 1
QOS = OfferedQos("keep_last", 10, "reliable", "volatile", INFINITE_NS, INFINITE_NS, "automatic", INFINITE_NS)


def _point(i: int) -> bytes:
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=i, nanosec=7), frame_id="world")
    msg = T["geometry_msgs/msg/PointStamped"](header=header, point=T["geometry_msgs/msg/Point"](x=i, y=0.5, z=-1.0))
    return bytes(STORE.serialize_cdr(msg, "geometry_msgs/msg/PointStamped"))


def _count(i: int) -> bytes:
    return bytes(STORE.serialize_cdr(T["std_msgs/msg/UInt32"](data=i), "std_msgs/msg/UInt32"))


def _write(path: Path, compression: str, n: int = 300) -> None:
    with BagWriter(path, compression=compression, chunk_size_bytes=4096) as writer:
        writer.add_topic(RecordedTopic("/points", "geometry_msgs/msg/PointStamped", "", (QOS,)))
        writer.add_topic(RecordedTopic("/count", "std_msgs/msg/UInt32", ""))
        for i in range(n):
            writer.write("/points", 1_000_000_000 + 10_000_000 * i, _point(i))
            if i % 3 == 0:
                writer.write("/count", 1_000_000_000 + 10_000_000 * i, _count(i))


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_round_trip_with_rosbags_and_mcap(tmp_path: Path, compression: str) -> None:
    bag = tmp_path / "bag"
    _write(bag, compression)

    with Reader(bag) as reader:
        assert reader.message_count == 400
        by_topic = {c.topic: c for c in reader.connections}
        points = by_topic["/points"]
        assert points.msgtype == "geometry_msgs/msg/PointStamped"
        assert points.digest == STORE.hash_rihs01("geometry_msgs/msg/PointStamped")
        assert points.msgdef.data == STORE.generate_msgdef("geometry_msgs/msg/PointStamped", ros_version=2)[0]
        assert points.ext.offered_qos_profiles[0].depth == 10
        xs = [STORE.deserialize_cdr(data, c.msgtype).point.x for c, _, data in reader.messages([points])]
        assert xs == list(range(300))

    with (bag / "bag_0.mcap").open("rb") as stream:
        mcap = make_reader(stream)
        summary = mcap.get_summary()
        assert mcap.get_header().profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        channel = next(c for c in summary.channels.values() if c.topic == "/points")
        assert channel.message_encoding == "cdr"
        assert yaml.safe_load(channel.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
        assert channel.metadata["topic_type_hash"] == points.digest
        assert {c.compression for c in summary.chunk_indexes} == {compression}
        assert len(summary.chunk_indexes) > 1
        assert sum(1 for _ in mcap.iter_messages(topics=["/count"])) == 100
        (rosbag2_record,) = [m for m in mcap.iter_metadata() if m.name == "rosbag2"]
        embedded = yaml.safe_load(rosbag2_record.metadata["serialized_metadata"])
        assert embedded["version"] == 9 and embedded["message_count"] == 400
    with (bag / "bag_0.mcap").open("rb") as stream:
        chunks = [r for r in StreamReader(stream, emit_chunks=True).records if isinstance(r, Chunk)]
        assert chunks and all(c.uncompressed_crc != 0 for c in chunks)

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (info["version"], info["ros_distro"], info["storage_identifier"]) == (9, "jazzy", "mcap")
    assert info["relative_file_paths"] == ["bag_0.mcap"]
    assert info["starting_time"]["nanoseconds_since_epoch"] == 1_000_000_000
    assert info["duration"]["nanoseconds"] == 10_000_000 * 299
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert topics["/count"]["message_count"] == 100
    assert topics["/count"]["topic_metadata"]["type_description_hash"] == STORE.hash_rihs01("std_msgs/msg/UInt32")
    assert topics["/points"]["topic_metadata"]["offered_qos_profiles"][0]["deadline"] == {
        "sec": 9223372036, "nsec": 854775807
    }


def test_flushed_chunks_survive_a_killed_writer(tmp_path: Path) -> None:
    writer = BagWriter(tmp_path / "live", chunk_size_bytes=1 << 20)
    writer.add_topic(RecordedTopic("/points", "geometry_msgs/msg/PointStamped", ""))
    for i in range(50):
        writer.write("/points", i, _point(i))
    writer.flush()
    for i in range(50, 60):  # still in the open chunk when the process dies
        writer.write("/points", i, _point(i))
    killed = tmp_path / "killed"
    killed.mkdir()
    shutil.copy(writer.mcap_path, killed / "killed_0.mcap")  # the file as the OS holds it at that moment
    writer.close()

    contents = read_bag(killed, ["/points"])
    assert [_x_of(m) for _, m in contents.messages["/points"]] == list(range(50))
    assert any("not finalised" in w for w in contents.warnings)
    assert not (killed / "metadata.yaml").exists()


def _write_flushed(path: Path, topics: int, chunks: int) -> None:
    """`chunks` flushes (the recorder's once a second) of one message per topic, plus chunks closed by size."""
    with BagWriter(path, chunk_size_bytes=4096) as writer:
        names = [f"/count_{k}" for k in range(topics)]
        for name in names:
            writer.add_topic(RecordedTopic(name, "std_msgs/msg/UInt32", ""))
        for i in range(chunks):
            for k, name in enumerate(names):
                writer.write(name, 1_000_000 * i + k, _count(i))
            writer.flush()


def test_chunk_indexes_are_kept_packed_and_written_as_mcap_would(tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """The chunk indexes, kept serialised, make the file mcap-python writes with its own objects, byte for byte,
    and its summary indexes every chunk; what the writer holds per flushed chunk of 45 topics stays small (mcap's
    ChunkIndex objects: ~4 kB each, for the whole recording)."""
    _write_flushed(tmp_path / "packed" / "bag", topics=45, chunks=40)  # the same name: it is in the metadata
    with monkeypatch.context() as patch:
        patch.setattr(BagWriter, "_pack_chunk_indexes", lambda self: None)
        _write_flushed(tmp_path / "objects" / "bag", topics=45, chunks=40)
    packed = (tmp_path / "packed" / "bag" / "bag_0.mcap").read_bytes()
    assert packed == (tmp_path / "objects" / "bag" / "bag_0.mcap").read_bytes()
    with open(tmp_path / "packed" / "bag" / "bag_0.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
        assert summary is not None and summary.statistics is not None
        assert len(summary.chunk_indexes) == summary.statistics.chunk_count >= 40
        assert sum(1 for _ in make_reader(stream).iter_messages()) == 45 * 40  # read through the index

    writer = BagWriter(tmp_path / "memory", chunk_size_bytes=1 << 20)
    names = [f"/count_{k}" for k in range(45)]
    for name in names:
        writer.add_topic(RecordedTopic(name, "std_msgs/msg/UInt32", ""))
    data = _count(1)

    def flushed_chunks(n: int, first: int) -> None:
        for i in range(first, first + n):
            for k, name in enumerate(names):
                writer.write(name, 1_000_000 * i + k, data)
            writer.flush()

    flushed_chunks(20, 0)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        flushed_chunks(300, 20)
        per_chunk = (tracemalloc.get_traced_memory()[0] - before) / 300
    finally:
        tracemalloc.stop()
    writer.close()
    assert per_chunk < 1000, f"{per_chunk:.0f} bytes held per flushed chunk"


def _x_of(message: object) -> int:
    return int(message.point.x)  # type: ignore[attr-defined]


def test_definitions_of_types_outside_the_typestore(tmp_path: Path) -> None:
    share = tmp_path / "share"
    (share / "demo_msgs" / "msg").mkdir(parents=True)
    (share / "demo_msgs" / "msg" / "Sample.msg").write_text("std_msgs/Header header\ndemo_msgs/Part[] parts\n")
    (share / "demo_msgs" / "msg" / "Part.msg").write_text("float64 mass_kg\n")
    definitions = MessageDefinitions([share])
    sample = definitions.lookup("demo_msgs/msg/Sample")
    assert sample.known and sample.rihs01.startswith("RIHS01_")
    assert "MSG: demo_msgs/Part\nfloat64 mass_kg" in sample.text and "MSG: std_msgs/Header" in sample.text
    unknown = definitions.lookup("nowhere_msgs/msg/Thing")
    assert (unknown.known, unknown.encoding, unknown.text, unknown.rihs01) == (False, "", "", "")

    with BagWriter(tmp_path / "bag", definitions=definitions) as writer:
        stored = writer.add_topic(RecordedTopic("/thing", "nowhere_msgs/msg/Thing", ""))
        assert stored.type_description_hash == ""
        writer.write("/thing", 5, b"\x00\x01\x00\x00")
    with Reader(tmp_path / "bag") as reader:
        assert [c.msgtype for c in reader.connections] == ["nowhere_msgs/msg/Thing"]


def test_writer_refuses_bad_use(tmp_path: Path) -> None:
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(BagError, match="not overwriting"):
        BagWriter(tmp_path / "full")
    with pytest.raises(ConfigError, match="compression"):
        BagWriter(tmp_path / "a", compression="bz2")
    with BagWriter(tmp_path / "b") as writer:
        writer.add_topic(RecordedTopic("/p", "geometry_msgs/msg/PointStamped", ""))
        with pytest.raises(BagError, match="added twice"):
            writer.add_topic(RecordedTopic("/p", "geometry_msgs/msg/PointStamped", ""))
        with pytest.raises(BagError, match="not added"):
            writer.write("/q", 0, b"")
    with pytest.raises(BagError, match="closed"):
        writer.write("/p", 0, _point(0))
    with pytest.raises(ConfigError):
        RecordedTopic("relative", "geometry_msgs/msg/PointStamped", "")
    with pytest.raises(ConfigError):
        RecordedTopic("/p", "PointStamped", "")
    with pytest.raises(ConfigError, match="reliability"):
        OfferedQos("keep_last", 1, "sometimes", "volatile", 0, 0, "automatic", 0)


def test_recorder_config() -> None:
    values = {
        "bag_path": "", "topics": "/a, /b  /c", "exclude_topics": "/rosout", "compression": "lz4",
        "chunk_size_bytes": 4096, "flush_period_s": 1.0, "write_period_s": 0.05, "discovery_period_s": 1.0,
        "queue_depth": 10, "max_duration_s": 0.0,
    }
    config = RecorderConfig.from_parameters(values)
    assert config.topics == ("/a", "/b", "/c")
    assert config.selects("/b") and not config.selects("/d")
    everything = RecorderConfig.from_parameters({**values, "topics": ""})
    assert everything.selects("/d") and not everything.selects("/rosout")
    with pytest.raises(ConfigError, match="topics"):
        parse_topic_list("topics", "/a b")
    with pytest.raises(ConfigError, match="write_period_s"):
        RecorderConfig.from_parameters({**values, "write_period_s": 2.0})
