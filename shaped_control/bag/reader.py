"""Read a recorded run: topics, counts, raw CDR messages, decoded messages and metadata.

A bag is a rosbag2 directory (``metadata.yaml`` and numbered ``.mcap`` files) or a
single ``.mcap`` file. The bag's distro and custom data come from metadata.yaml, or,
for a lone ``.mcap`` or a directory without one, from the ``rosbag2`` record that
rosbag2 (and our writer) keeps in every file. A file whose writer was killed has no
summary: it is scanned up to its last complete chunk, with a
:class:`TruncatedBagWarning`. Every failure to read is a
:class:`~shaped_control.core.errors.BagError` whose message names the file.
"""

from __future__ import annotations

import re
import struct
import warnings
import zlib
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

import lz4.frame
import numpy as np
import yaml
import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, ChunkIndex, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from shaped_control.bag import schemas
from shaped_control.bag.rosbag2 import (
    ROSBAG2_RECORD,
    SERIALIZED_METADATA,
    OfferedQos,
    qos_from_yaml,
)
from shaped_control.core.errors import BagError

__all__ = [
    "BagReader",
    "MessageBlock",
    "RawMessage",
    "TopicInfo",
    "TruncatedBagWarning",
    "open_bag",
]

_READ_ERRORS = (
    McapError, struct.error, EOFError, ValueError, KeyError, IndexError, RuntimeError,
    zstandard.ZstdError,
)  # fmt: skip
_FILE_INDEX = re.compile(r"_(\d+)\.mcap$")
_CHUNK, _MESSAGE, _MESSAGE_INDEX = 0x06, 0x05, 0x07  # MCAP opcodes
_MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log, publish
#: Messages per block when a file is read message by message (no summary, no index).
_BLOCK_MESSAGES = 8192
_LEGACY_DISTRO = "ROS_DISTRO"  # the rosbag2 record's only key before rosbag2 0.25 (Humble)


class TruncatedBagWarning(UserWarning):
    """A bag file was never finished; it is read up to its last complete chunk."""


class TopicInfo(NamedTuple):
    """One recorded topic."""

    type_name: str  # pkg/msg/Type
    count: int
    offered_qos: tuple[OfferedQos, ...]
    type_hash: str  # RIHS01_...
    definition: str  # complete ros2msg text


class MessageBlock(NamedTuple):
    """Messages of one topic, in log-time order, as slices of one buffer (no copy each).

    Message i is ``buffer[start[i] : start[i] + length[i]]``: its CDR bytes. Reading a bag
    block by block (a chunk at a time) keeps the memory of one chunk, whatever the bag's
    length, and lets a caller decode fixed-layout fields of all its messages at once.
    """

    topic: str
    type_name: str
    buffer: np.ndarray  # uint8: a chunk's records, or the messages' bytes joined
    log_time_ns: np.ndarray  # (n,) int64
    start: np.ndarray  # (n,) int64
    length: np.ndarray  # (n,) int64

    def data(self, i: int) -> bytes:
        """The CDR bytes of message ``i``."""
        return self.buffer[self.start[i] : self.start[i] + self.length[i]].tobytes()


class RawMessage(NamedTuple):
    """One recorded message, still CDR bytes."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int  # receive time
    publish_time_ns: int  # stamp (source) time


@dataclass
class _FileIndex:
    """What one MCAP file holds, from its summary or from a scan."""

    path: Path
    truncated: bool
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    chunks: list[ChunkIndex] = field(default_factory=list)  # from the summary


@contextmanager
def _translated(path: Path, action: str) -> Iterator[None]:
    """Turn a low-level read failure into one BagError sentence."""
    try:
        yield
    except OSError as exc:
        raise BagError(f"cannot read {path}: {exc.strerror or exc}") from None
    except _READ_ERRORS as exc:
        raise BagError(f"{path} is corrupt: {action} failed ({exc})") from None


def _check_header(path: Path, header: Header) -> None:
    if header.profile != "ros2":
        raise BagError(
            f"{path} is an MCAP file with profile {header.profile!r}, not a ROS 2 bag: "
            "expected profile 'ros2'"
        )


def _check_magic(path: Path) -> None:
    with path.open("rb") as stream:
        head = stream.read(8)
    if not head:
        raise BagError(f"{path} is empty: expected an MCAP file")
    if head != b"\x89MCAP0\r\n":
        raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")


def _summary_index(path: Path) -> _FileIndex | None:
    """Index a finished file from its summary; None if it has no valid footer and summary."""
    with path.open("rb") as stream:
        reader = SeekingReader(stream, validate_crcs=True)
        with _translated(path, "reading the header"):
            _check_header(path, reader.get_header())
        try:
            summary = reader.get_summary()
        except _READ_ERRORS:
            return None
        if summary is None or summary.statistics is None:
            return None
        with _translated(path, "reading the metadata"):
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    stats = summary.statistics
    return _FileIndex(
        path=path,
        truncated=False,
        schemas=dict(summary.schemas),
        channels=dict(summary.channels),
        counts=dict(stats.channel_message_counts),
        metadata=metadata,
        start_ns=stats.message_start_time,
        end_ns=stats.message_end_time,
        chunks=sorted(
            summary.chunk_indexes, key=lambda c: (c.message_start_time, c.chunk_start_offset)
        ),
    )


def _scan(path: Path) -> Iterator[Header | Schema | Channel | Message | Metadata]:
    """Yield the records of a file in order, stopping quietly at the first incomplete one."""
    with path.open("rb") as stream:
        records = StreamReader(stream, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except _READ_ERRORS:
                return
            if isinstance(record, Header | Schema | Channel | Message | Metadata):
                yield record


def _scan_index(path: Path) -> _FileIndex:
    """Index an unfinished file by reading it up to its last complete chunk."""
    index = _FileIndex(path=path, truncated=True, start_ns=2**63 - 1)
    for record in _scan(path):
        if isinstance(record, Header):
            _check_header(path, record)
        elif isinstance(record, Schema):
            index.schemas[record.id] = record
        elif isinstance(record, Channel):
            index.channels[record.id] = record
        elif isinstance(record, Metadata):
            index.metadata[record.name] = dict(record.metadata)
        else:
            index.counts[record.channel_id] = index.counts.get(record.channel_id, 0) + 1
            index.start_ns = min(index.start_ns, record.log_time)
            index.end_ns = max(index.end_ns, record.log_time)
    if not index.counts:
        index.start_ns = 0
    return index


def _index_file(path: Path) -> _FileIndex:
    _check_magic(path)
    index = _summary_index(path)
    if index is None:
        index = _scan_index(path)
        warnings.warn(
            f"{path} was never finished (recorder killed?): read up to its last complete "
            f"chunk, {sum(index.counts.values())} messages",
            TruncatedBagWarning,
            stacklevel=4,
        )
    return index


def _parse_bag_metadata(text: str, source: str) -> dict[str, Any]:
    """Parse rosbag2 bag metadata YAML (metadata.yaml's or a ``rosbag2`` record's)."""
    try:
        info = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        reason = str(exc).splitlines()[0]
        raise BagError(f"{source} is not rosbag2 metadata: invalid YAML ({reason})") from None
    if not isinstance(info, dict):
        raise BagError(f"{source} is not rosbag2 metadata: expected a mapping, got {info!r}")
    return info


def _metadata_yaml(path: Path) -> dict[str, Any] | None:
    """The ``rosbag2_bagfile_information`` of a bag directory; None without metadata.yaml."""
    listed = path / "metadata.yaml"
    if not listed.is_file():
        return None
    try:
        text = listed.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise BagError(f"{listed} is not rosbag2 metadata: not UTF-8 text ({exc.reason})") from None
    info = _parse_bag_metadata(text, str(listed))
    inner = info.get("rosbag2_bagfile_information")
    if not isinstance(inner, dict):
        raise BagError(f"{listed} is not rosbag2 metadata: no rosbag2_bagfile_information")
    return inner


def _bag_files(path: Path, info: dict[str, Any] | None) -> list[Path]:
    """The MCAP files of a bag directory, in order (metadata.yaml's, else by index)."""
    if info is not None:
        try:
            files = [path / Path(name).name for name in info["relative_file_paths"]]
        except (TypeError, KeyError) as exc:
            raise BagError(
                f"{path / 'metadata.yaml'} is not rosbag2 metadata: bad relative_file_paths "
                f"({exc!r})"
            ) from None
        if all(f.is_file() for f in files) and files:
            return files
    files = sorted(
        path.glob("*.mcap"),
        key=lambda f: (int(m[1]) if (m := _FILE_INDEX.search(f.name)) else -1, f.name),
    )
    if not files:
        raise BagError(f"bag directory {path} holds no .mcap file")
    return files


class BagReader:
    """A recorded run, opened with :func:`open_bag`; nothing stays open between calls."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"bag {self.path} does not exist")
        self._yaml_info = _metadata_yaml(self.path) if self.path.is_dir() else None
        self.files = _bag_files(self.path, self._yaml_info) if self.path.is_dir() else [self.path]
        with _translated(self.path, "opening"):
            self._indexes = [_index_file(f) for f in self.files]

    @property
    def truncated(self) -> bool:
        """True if some file was never finished and was read up to its last complete chunk."""
        return any(index.truncated for index in self._indexes)

    @property
    def message_count(self) -> int:
        """All messages in the bag."""
        return sum(sum(index.counts.values()) for index in self._indexes)

    @property
    def time_range_ns(self) -> tuple[int, int]:
        """First and last log (receive) time, ns; (0, 0) for an empty bag."""
        used = [index for index in self._indexes if index.counts]
        if not used:
            return (0, 0)
        return (min(i.start_ns for i in used), max(i.end_ns for i in used))

    def topics(self) -> dict[str, TopicInfo]:
        """Every recorded topic with its type, message count, offered QoS and hash."""
        found: dict[str, TopicInfo] = {}
        for index in self._indexes:
            for channel_id, channel in index.channels.items():
                count = index.counts.get(channel_id, 0)
                if channel.topic in found:
                    previous = found[channel.topic]
                    found[channel.topic] = previous._replace(count=previous.count + count)
                    continue
                schema = index.schemas.get(channel.schema_id)
                if schema is None or channel.message_encoding != "cdr":
                    raise BagError(
                        f"{index.path}: topic {channel.topic} has no ros2msg schema or is not CDR"
                    )
                found[channel.topic] = TopicInfo(
                    type_name=schema.name,
                    count=count,
                    offered_qos=qos_from_yaml(channel.metadata.get("offered_qos_profiles", "")),
                    type_hash=channel.metadata.get("topic_type_hash", ""),
                    definition=schema.data.decode("utf-8", errors="replace"),
                )
        return found

    @property
    def ros_distro(self) -> str:
        """The distro the bag was recorded with (``jazzy``); empty if it does not say."""
        return str(self._bag_information().get("ros_distro") or "")

    @property
    def custom_data(self) -> dict[str, str]:
        """rosbag2's ``custom_data``: the string pairs given at record time."""
        data = self._bag_information().get("custom_data") or {}
        if not isinstance(data, dict):
            raise BagError(f"bag {self.path}: custom_data is not a mapping: {data!r}")
        return {str(k): str(v) for k, v in data.items()}

    def metadata(self) -> dict[str, dict[str, str]]:
        """The MCAP metadata records by name (the last file's wins on a repeated name).

        rosbag2's own ``rosbag2`` record is left out: :attr:`ros_distro` and
        :attr:`custom_data` give what it holds.
        """
        merged: dict[str, dict[str, str]] = {}
        for index in self._indexes:
            merged.update(index.metadata)
        merged.pop(ROSBAG2_RECORD, None)
        return merged

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        """Yield the raw messages of ``topics`` (all if None), file by file in log-time order."""
        wanted = None if topics is None else set(topics)
        if wanted is not None and (unknown := wanted - self.topics().keys()):
            raise BagError(f"topics {sorted(unknown)} are not in bag {self.path}")
        for index in self._indexes:
            yield from self._file_messages(index, wanted)

    def decoded(self, topic: str) -> Iterator[tuple[int, Any]]:
        """Yield ``(log_time_ns, message)`` for ``topic``, deserialised to the rclpy class."""
        from rclpy.serialization import deserialize_message  # noqa: PLC0415 (bag/ stays ROS-free)

        info = self.topics().get(topic)
        if info is None:
            raise BagError(f"topic {topic} is not in bag {self.path}")
        message_class = schemas.message_class(info.type_name)
        for raw in self.messages([topic]):
            yield raw.log_time_ns, deserialize_message(raw.data, message_class)

    def blocks(self, topics: Iterable[str]) -> Iterator[MessageBlock]:
        """Yield the messages of ``topics`` block by block: a chunk's worth at a time.

        A finished file is read through its summary: only the chunks that hold a wanted
        topic, their messages located by the chunk's message index, never parsed one by
        one. An unfinished file (or a chunk without an index) is read message by message
        and handed out in blocks of the same form.
        """
        wanted = set(topics)
        if unknown := wanted - self.topics().keys():
            raise BagError(f"topics {sorted(unknown)} are not in bag {self.path}")
        for index in self._indexes:
            with _translated(index.path, "reading messages"):
                yield from self._file_blocks(index, wanted)

    def _file_blocks(self, index: _FileIndex, wanted: set[str]) -> Iterator[MessageBlock]:
        channels = {
            cid: (ch.topic, index.schemas[ch.schema_id].name)
            for cid, ch in index.channels.items()
            if ch.topic in wanted
        }
        if not channels:
            return
        if index.truncated or not index.chunks:
            yield from _joined_blocks(self._file_messages(index, wanted))
            return
        with index.path.open("rb") as stream:
            for chunk in index.chunks:
                present = [cid for cid in chunk.message_index_offsets if cid in channels]
                if not present:
                    continue
                if not chunk.message_index_length:
                    yield from _joined_blocks(_chunk_messages(stream, chunk, channels))
                    continue
                records = _chunk_records(stream, chunk)
                entries = _message_indexes(stream, chunk)
                for cid in present:
                    topic, type_name = channels[cid]
                    yield _block(topic, type_name, records, entries.get(cid), cid)

    def _bag_information(self) -> dict[str, Any]:
        """metadata.yaml's bag metadata, else the last ``rosbag2`` record's; {} if neither.

        As in rosbag2's reader, the record's ``serialized_metadata`` is the bag metadata
        and a ``ROS_DISTRO`` key (bags from before Jazzy) overrides its distro.
        """
        if self._yaml_info is not None:
            return self._yaml_info
        for index in reversed(self._indexes):
            record = index.metadata.get(ROSBAG2_RECORD)
            if record is None:
                continue
            info: dict[str, Any] = {}
            if SERIALIZED_METADATA in record:
                source = f"the {ROSBAG2_RECORD} record of {index.path}"
                info = _parse_bag_metadata(record[SERIALIZED_METADATA], source)
            if _LEGACY_DISTRO in record:
                info["ros_distro"] = record[_LEGACY_DISTRO]
            return info
        return {}

    def _file_messages(self, index: _FileIndex, wanted: set[str] | None) -> Iterator[RawMessage]:
        channels = {
            cid: (ch.topic, index.schemas[ch.schema_id].name)
            for cid, ch in index.channels.items()
            if wanted is None or ch.topic in wanted
        }
        if not channels:
            return
        if index.truncated:
            messages: Iterable[Message] = (r for r in _scan(index.path) if isinstance(r, Message))
            for message in messages:
                if message.channel_id in channels:
                    yield _raw(channels[message.channel_id], message)
            return
        with index.path.open("rb") as stream, _translated(index.path, "reading messages"):
            reader = SeekingReader(stream, validate_crcs=True)
            topics = sorted({topic for topic, _ in channels.values()})
            for _, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
                yield _raw(channels[channel.id], message)


def _raw(channel: tuple[str, str], message: Message) -> RawMessage:
    return RawMessage(
        topic=channel[0],
        type_name=channel[1],
        data=message.data,
        log_time_ns=message.log_time,
        publish_time_ns=message.publish_time,
    )


def _chunk_records(stream: BinaryIO, chunk: ChunkIndex) -> np.ndarray:
    """The uncompressed records of a chunk (CRC checked), as uint8."""
    stream.seek(chunk.chunk_start_offset)
    raw = stream.read(chunk.chunk_length)
    if len(raw) != chunk.chunk_length or raw[0] != _CHUNK:
        raise EOFError(f"no chunk record at offset {chunk.chunk_start_offset}")
    _, crc, name_length = struct.unpack_from("<QIi", raw, 1 + 8 + 16)
    body = 1 + 8 + 16 + 8 + 4 + 4 + name_length
    (size,) = struct.unpack_from("<Q", raw, body)
    data = memoryview(raw)[body + 8 : body + 8 + size]
    compression = raw[1 + 8 + 16 + 8 + 4 + 4 : body].decode()
    if compression == "zstd":
        records = zstandard.ZstdDecompressor().decompress(
            data, max_output_size=chunk.uncompressed_size
        )
    elif compression == "lz4":
        records = lz4.frame.decompress(data)
    elif not compression:
        records = bytes(data)
    else:
        raise ValueError(f"unknown chunk compression {compression!r}")
    if crc and zlib.crc32(records) != crc:
        raise ValueError(f"chunk at offset {chunk.chunk_start_offset} fails its CRC")
    return np.frombuffer(records, dtype=np.uint8)


def _message_indexes(stream: BinaryIO, chunk: ChunkIndex) -> dict[int, np.ndarray]:
    """The message index of a chunk: per channel, (n, 2) uint64 rows of log time, offset."""
    stream.seek(chunk.chunk_start_offset + chunk.chunk_length)
    raw = stream.read(chunk.message_index_length)
    found: dict[int, np.ndarray] = {}
    at = 0
    while at < len(raw):
        opcode, length = struct.unpack_from("<BQ", raw, at)
        if opcode == _MESSAGE_INDEX:
            channel, size = struct.unpack_from("<HI", raw, at + 9)
            found[channel] = np.frombuffer(
                raw, dtype="<u8", count=size // 8, offset=at + 15
            ).reshape(-1, 2)
        at += 9 + length
    return found


def _block(
    topic: str, type_name: str, records: np.ndarray, entries: np.ndarray | None, channel: int
) -> MessageBlock:
    """The block of ``channel``'s messages in ``records``, located by its index entries."""
    if entries is None:
        entries = np.empty((0, 2), dtype=np.uint64)
    order = np.lexsort((entries[:, 1], entries[:, 0]))  # by log time, then position
    log_time = entries[order, 0].astype(np.int64)
    offset = entries[order, 1].astype(np.int64)
    if offset.size and (offset.max() + _MESSAGE_HEADER > records.size):
        raise ValueError("a message index points past its chunk")
    head = records[offset[:, None] + np.arange(_MESSAGE_HEADER)]
    length = head[:, 1:9].copy().view("<u8")[:, 0].astype(np.int64) - (_MESSAGE_HEADER - 9)
    channels = head[:, 9:11].copy().view("<u2")[:, 0]
    if (head[:, 0] != _MESSAGE).any() or (channels != channel).any():
        raise ValueError("a message index does not point at a message of its channel")
    start = offset + _MESSAGE_HEADER
    if start.size and (start + length).max() > records.size:
        raise ValueError("a message runs past its chunk")
    return MessageBlock(topic, type_name, records, log_time, start, length)


def _chunk_messages(
    stream: BinaryIO, chunk: ChunkIndex, channels: dict[int, tuple[str, str]]
) -> Iterator[RawMessage]:
    """The wanted messages of a chunk without a message index, parsed one by one."""
    records = _chunk_records(stream, chunk).tobytes()
    at = 0
    while at < len(records):
        opcode, length = struct.unpack_from("<BQ", records, at)
        if opcode == _MESSAGE:
            cid, _, log_time, publish_time = struct.unpack_from("<HIQQ", records, at + 9)
            if cid in channels:
                data = records[at + _MESSAGE_HEADER : at + 9 + length]
                yield RawMessage(*channels[cid], data, log_time, publish_time)
        at += 9 + length


def _joined_blocks(messages: Iterable[RawMessage]) -> Iterator[MessageBlock]:
    """Blocks of up to _BLOCK_MESSAGES messages per topic, from messages read one by one."""
    pending: dict[str, list[RawMessage]] = {}
    for message in messages:
        batch = pending.setdefault(message.topic, [])
        batch.append(message)
        if len(batch) >= _BLOCK_MESSAGES:
            yield _joined(pending.pop(message.topic))
    for batch in pending.values():
        yield _joined(batch)


def _joined(batch: list[RawMessage]) -> MessageBlock:
    length = np.array([len(m.data) for m in batch], dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(length)[:-1]]).astype(np.int64)
    buffer = np.frombuffer(b"".join(m.data for m in batch), dtype=np.uint8)
    log_time = np.array([m.log_time_ns for m in batch], dtype=np.int64)
    order = np.argsort(log_time, kind="stable")
    first = batch[0]
    return MessageBlock(
        first.topic, first.type_name, buffer, log_time[order], start[order], length[order]
    )


def open_bag(path: str | Path) -> BagReader:
    """Open a bag directory or a single ``.mcap`` file for reading.

    Raises
    ------
    BagError
        If the path does not exist, is not a ROS 2 MCAP bag, or is corrupt.

    """
    return BagReader(path)
