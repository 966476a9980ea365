"""Reads the messages of selected topics from a rosbag2 MCAP directory or a single .mcap file.

The files are read sequentially (no summary or metadata.yaml needed), checking chunk and data CRCs. A file cut
off inside a record (a recorder killed mid-chunk, an interrupted copy) yields every message before the cut and a
warning. A complete record that fails its CRC or does not decompress is corruption: BagError, as is a file with
nothing readable in it.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Collection, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import lz4.frame
import zstandard
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.typesys import get_types_from_msg

from centauro_payload_walk.errors import BagError
from centauro_payload_walk.recording.message_definitions import MessageDefinitions

ProgressCallback = Callable[[int, int], None]  # (bytes read, bytes in total)
# What a damaged tail raises while being parsed: short reads, bad lengths, CRC mismatches, broken compression.
_DAMAGE = (McapError, struct.error, ValueError, EOFError, RuntimeError, zstandard.ZstdError)
_PROGRESS_EVERY_RECORDS = 2000
_SQLITE_MAGIC = b"SQLite format 3\x00"


@dataclass(frozen=True)
class BagContents:
    path: Path
    files: tuple[Path, ...]
    topic_types: Mapping[str, str]  # every topic in the bag -> its type
    message_counts: Mapping[str, int]  # every topic -> messages read
    messages: Mapping[str, tuple[tuple[int, Any], ...]]  # requested topic -> (log time [ns], decoded message)
    warnings: tuple[str, ...]


def mcap_files(path: Path) -> list[Path]:
    """The .mcap files of a bag directory (or the file itself); BagError if there are none."""
    if not path.exists():
        raise BagError(path, "does not exist")
    if path.is_file():
        return [path]
    files = sorted(path.glob("*.mcap"))
    if not files:
        others = sorted(p.name for p in path.iterdir())
        hint = " (sqlite3 bags are not supported: record with MCAP storage)" if any(
            name.endswith(".db3") for name in others
        ) else ""
        raise BagError(path, f"no .mcap file in the directory{hint}")
    return files


def read_bag(
    path: Path | str,
    topics: Collection[str],
    progress: ProgressCallback | None = None,
) -> BagContents:
    """Decoded messages of `topics` (others are only counted), in file order. BagError if the files are unreadable
    or hold no readable message because of a problem; a finalised bag without messages is returned empty."""
    path = Path(path)
    files = mcap_files(path)
    reader = _Reader(set(topics), progress, sum(f.stat().st_size for f in files))
    for file in files:
        reader.read_file(file)
    reader.finish_warnings()
    if not sum(reader.counts.values()) and reader.warnings:
        # A finalised bag without messages (recorder stopped before anything arrived) is valid and empty.
        raise BagError(path, "holds no readable message (" + "; ".join(reader.warnings) + ")")
    return BagContents(
        path=path,
        files=tuple(files),
        topic_types=dict(reader.topic_types),
        message_counts=dict(reader.counts),
        messages={topic: tuple(items) for topic, items in reader.messages.items()},
        warnings=tuple(reader.warnings),
    )


class _Reader:
    def __init__(self, topics: set[str], progress: ProgressCallback | None, total_bytes: int) -> None:
        self._topics = topics
        self._progress = progress
        self._total_bytes = max(total_bytes, 1)
        self._done_bytes = 0
        self._definitions = MessageDefinitions()
        self.topic_types: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self.messages: dict[str, list[tuple[int, Any]]] = {topic: [] for topic in topics}
        self.warnings: list[str] = []
        self._undecodable: set[str] = set()  # topics whose type cannot be decoded at all
        self._bad_messages: dict[str, int] = {}

    def read_file(self, file: Path) -> None:
        size = file.stat().st_size
        if size == 0:
            raise BagError(file, "is empty (0 bytes)")
        with file.open("rb") as stream:
            head = stream.read(len(_SQLITE_MAGIC))
            if head == _SQLITE_MAGIC:
                raise BagError(file, "is a sqlite3 bag; only MCAP storage is supported")
            stream.seek(0)
            schemas: dict[int, Schema] = {}
            channels: dict[int, tuple[str, str]] = {}  # id -> (topic, type)
            finished = False
            warnings_before = len(self.warnings)
            for record in self._records(file, stream, size):
                if isinstance(record, Message):
                    self._message(record, channels)
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    schema = schemas.get(record.schema_id)
                    type_name = schema.name if schema is not None else ""
                    channels[record.id] = (record.topic, type_name)
                    self.topic_types.setdefault(record.topic, type_name)
                    self.counts.setdefault(record.topic, 0)
                    if schema is not None and record.topic in self._topics:
                        self._ensure_type(record.topic, schema)
                elif isinstance(record, Footer):
                    finished = True
            if not finished and len(self.warnings) == warnings_before:
                self.warnings.append(f"{file.name}: not finalised (no summary); read up to its end")
        self._done_bytes += size

    def finish_warnings(self) -> None:
        for topic, count in sorted(self._bad_messages.items()):
            self.warnings.append(f"{topic}: {count} undecodable message(s) skipped")

    def _records(self, file: Path, stream: BinaryIO, size: int) -> Iterator[Any]:
        records = StreamReader(stream, validate_crcs=True, record_size_limit=size).records
        seen_header = False
        count = 0
        while True:
            position = stream.tell()
            try:
                record = next(records)
            except StopIteration:
                return
            except InvalidMagic:
                raise BagError(file, "is not an MCAP file (no MCAP magic at its start)") from None
            except _DAMAGE as err:
                if not seen_header:
                    raise BagError(file, f"is not a readable MCAP file ({_describe(err)})") from None
                if position == size:
                    return  # ends after a complete record: not finalised, but nothing is damaged
                if not _ends_inside_record(stream, position, size):
                    reason = f"is corrupt: the record at byte {position} is damaged ({_describe(err)})"
                    raise BagError(file, reason) from None
                self.warnings.append(f"{file.name}: cut off inside the record at byte {position} of {size}")
                return
            seen_header = seen_header or isinstance(record, Header)
            count += 1
            if self._progress is not None and count % _PROGRESS_EVERY_RECORDS == 0:
                self._progress(self._done_bytes + stream.tell(), self._total_bytes)
            yield record

    def _ensure_type(self, topic: str, schema: Schema) -> None:
        """Types the Jazzy typestore lacks are registered from the bag's own schema."""
        store = self._definitions.typestore
        if schema.name in store.fielddefs:
            return
        try:
            store.register(get_types_from_msg(schema.data.decode(), schema.name))
        except Exception as err:  # rosbags raises assorted parser errors on a definition it cannot read
            self._undecodable.add(topic)
            self.warnings.append(f"{topic}: cannot decode type {schema.name} ({_describe(err)})")

    def _message(self, record: Message, channels: dict[int, tuple[str, str]]) -> None:
        channel = channels.get(record.channel_id)
        if channel is None:
            return
        topic, type_name = channel
        self.counts[topic] += 1
        if topic not in self._topics or topic in self._undecodable:
            return
        try:
            decoded = self._definitions.typestore.deserialize_cdr(record.data, type_name)
        except Exception:  # a malformed payload must not end the analysis; count it and go on
            self._bad_messages[topic] = self._bad_messages.get(topic, 0) + 1
            return
        self.messages[topic].append((record.log_time, decoded))


def raw_messages(path: Path | str, topics: Collection[str]) -> Iterator[tuple[str, int, memoryview]]:
    """(topic, log time [ns], CDR bytes) of every message on `topics`, in file order, from the .mcap files of a bag
    its recorder may still be writing (a bag flushed by /bag_recorder/flush): no decoding, no CRC check, and a record
    the end of the file cuts off (the open chunk being written) ends the file. ~6x faster than read_bag's records
    for the scenario driver's judging of its own run (ros/scenario_driver_node.py). BagError if there is no file."""
    wanted = set(topics)
    for file in mcap_files(Path(path)):
        channels: dict[int, str] = {}  # channel id -> topic, of the wanted topics
        with file.open("rb") as stream:
            stream.seek(len(_MCAP_MAGIC))
            # one top-level record (a chunk, at most) in memory at a time, not the file: a 10 min soak's bag is
            # ~390 MB. A record cut off ends the file, as the recorder may append the rest while this reads: reading
            # on would take the middle of that record for the next one
            while len(header := stream.read(9)) == 9:
                length = struct.unpack_from("<Q", header, 1)[0]
                body = stream.read(length)
                if len(body) < length:
                    return
                yield from _raw_records(memoryview(header + body), 0, channels, wanted, inside_chunk=False)


_MCAP_MAGIC = b"\x89MCAP0\r\n"
_DECOMPRESS: dict[str, Callable[[memoryview, int], bytes]] = {
    "": lambda data, size: bytes(data),
    "zstd": lambda data, size: zstandard.ZstdDecompressor().decompress(data, max_output_size=size),
    "lz4": lambda data, size: lz4.frame.decompress(data),
}


def _raw_records(data: memoryview, position: int, channels: dict[int, str], wanted: set[str],
                 inside_chunk: bool) -> Iterator[tuple[str, int, memoryview]]:
    end = len(data)
    while position + 9 <= end:
        opcode = data[position]
        body = position + 9
        position = body + struct.unpack_from("<Q", data, position + 1)[0]
        if position > end:
            return  # cut off by the end of the file
        if opcode == Opcode.CHANNEL:
            channel_id, topic_length = struct.unpack_from("<H2xI", data, body)
            topic = bytes(data[body + 8:body + 8 + topic_length]).decode()
            if topic in wanted:
                channels[channel_id] = topic
        elif opcode == Opcode.MESSAGE:
            channel_id, log_time_ns = struct.unpack_from("<H4xQ", data, body)
            wanted_topic = channels.get(channel_id)
            if wanted_topic is not None:
                yield wanted_topic, log_time_ns, data[body + 22:position]
        elif opcode == Opcode.CHUNK and not inside_chunk:
            size, compression_length = struct.unpack_from("<Q4xI", data, body + 16)
            compression = bytes(data[body + 32:body + 32 + compression_length]).decode()
            start = body + 32 + compression_length + 8
            length = struct.unpack_from("<Q", data, start - 8)[0]
            records = memoryview(_DECOMPRESS[compression](data[start:start + length], size))
            yield from _raw_records(records, 0, channels, wanted, inside_chunk=True)


def _ends_inside_record(stream: BinaryIO, position: int, size: int) -> bool:
    """True if the record starting at `position` (opcode, uint64 length, body) runs past the end of the file."""
    stream.seek(position)
    head = stream.read(9)
    return len(head) < 9 or position + 9 + struct.unpack("<Q", head[1:])[0] > size


def _describe(err: BaseException) -> str:
    if isinstance(err, (struct.error, EndOfFile)):
        return "the file ends inside a record"
    text = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return f"{type(err).__name__}: {text}" if text else type(err).__name__
