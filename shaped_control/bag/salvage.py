"""Finish an MCAP file whose writer failed (a full disk): keep what is complete, index it.

When a write fails, the file holds complete records up to the last one that reached the
OS and perhaps part of the next. ``finish`` cuts the file there and appends what
``mcap.Writer.finish`` would have written for the complete part: the data end, a summary
(schemas, channels, statistics, chunk and metadata indexes, summary offsets) built by
scanning the file itself, and the footer. The result is an ordinary finished file, so
every reader (rosbags, mcap, ours) indexes it from its summary. The schemas and channels
are the writer's own (mcap's writer puts them in the chunks, where a scan does not look).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping, Sequence
from contextlib import suppress
from dataclasses import dataclass, field
from io import BytesIO
from typing import BinaryIO

from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

__all__ = ["Salvaged", "append_metadata", "contents", "finish"]

MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")  # opcode, length
_CHUNK_HEAD = struct.Struct("<QQQI")  # start and end time, uncompressed size and crc


@dataclass
class Salvaged:
    """What the finished file holds: messages per topic and their log-time range."""

    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0


@dataclass
class _Scan:
    chunks: list[ChunkIndex] = field(default_factory=list)
    metadata: list[MetadataIndex] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)


def append_metadata(stream: BinaryIO, name: str, data: Mapping[str, str]) -> None:
    """Append a metadata record at the stream's position (a salvaged file's data section)."""
    builder = RecordBuilder()
    Metadata(name=name, metadata=dict(data)).write(builder)
    stream.write(builder.end())


def contents(stream: BinaryIO, end: int, channels: Sequence[Channel]) -> Salvaged:
    """What the first ``end`` bytes of ``stream`` hold: messages per topic, log-time range."""
    scan = _scan(stream, end)
    topics = {channel.id: channel.topic for channel in channels}
    return Salvaged(
        counts={topics[cid]: n for cid, n in scan.counts.items()},
        start_ns=min((c.message_start_time for c in scan.chunks), default=0),
        end_ns=max((c.message_end_time for c in scan.chunks), default=0),
    )


def finish(
    stream: BinaryIO, end: int, schemas: Sequence[Schema], channels: Sequence[Channel]
) -> None:
    """Cut ``stream`` (opened ``r+b``) at ``end``, a record boundary, and finish it there.

    Raises OSError if the file cannot be written; it is then left cut at ``end``, readable
    up to its last complete chunk by a scan.
    """
    os.ftruncate(stream.fileno(), end)
    scan = _scan(stream, end)
    builder = RecordBuilder()
    DataEnd(data_section_crc=0).write(builder)
    summary_start = end + builder.count
    statistics = Statistics(
        attachment_count=0,
        channel_count=len(channels),
        channel_message_counts=dict(scan.counts),
        chunk_count=len(scan.chunks),
        message_count=sum(scan.counts.values()),
        message_end_time=max((c.message_end_time for c in scan.chunks), default=0),
        message_start_time=min((c.message_start_time for c in scan.chunks), default=0),
        metadata_count=len(scan.metadata),
        schema_count=len(schemas),
    )
    groups: list[tuple[int, Sequence[McapRecord]]] = [
        (Opcode.SCHEMA, schemas),
        (Opcode.CHANNEL, channels),
        (Opcode.STATISTICS, [statistics]),
        (Opcode.CHUNK_INDEX, scan.chunks),
        (Opcode.METADATA_INDEX, scan.metadata),
    ]
    offsets = []
    for opcode, records in groups:
        if records:
            group_start = end + builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(opcode, group_start, end + builder.count - group_start))
    summary_offset_start = end + builder.count
    for offset in offsets:
        offset.write(builder)
    Footer(summary_start, summary_offset_start, summary_crc=0).write(builder)
    try:
        stream.seek(end)
        stream.write(builder.end() + MAGIC)
        stream.flush()
    except OSError:
        with suppress(OSError):
            os.ftruncate(stream.fileno(), end)
        raise


def _scan(stream: BinaryIO, end: int) -> _Scan:
    """Index the records of ``stream`` between the magic and ``end``."""
    scan = _Scan()
    chunk: ChunkIndex | None = None
    position = len(MAGIC)
    while position < end:
        stream.seek(position)
        opcode, length = _RECORD.unpack(stream.read(_RECORD.size))
        body_start = position + _RECORD.size
        if opcode == Opcode.METADATA:
            record = Metadata.read(ReadDataStream(BytesIO(stream.read(length))))
            scan.metadata.append(MetadataIndex(position, _RECORD.size + length, record.name))
        elif opcode == Opcode.CHUNK:
            chunk = _chunk_index(stream, position, length)
            scan.chunks.append(chunk)
        elif opcode == Opcode.MESSAGE_INDEX and chunk is not None:
            (channel_id,) = struct.unpack("<H", stream.read(2))
            (entries,) = struct.unpack("<I", stream.read(4))
            chunk.message_index_offsets[channel_id] = position
            chunk.message_index_length = (
                body_start + length - (chunk.chunk_start_offset + chunk.chunk_length)
            )
            scan.counts[channel_id] = scan.counts.get(channel_id, 0) + entries // 16
        position = body_start + length
    return scan


def _chunk_index(stream: BinaryIO, position: int, length: int) -> ChunkIndex:
    """The index entry of the chunk record at ``position`` (its message indexes follow)."""
    start_ns, end_ns, uncompressed, _ = _CHUNK_HEAD.unpack(stream.read(_CHUNK_HEAD.size))
    (name_length,) = struct.unpack("<I", stream.read(4))
    compression = stream.read(name_length).decode()
    (compressed,) = struct.unpack("<Q", stream.read(8))
    return ChunkIndex(
        chunk_length=_RECORD.size + length,
        chunk_start_offset=position,
        compression=compression,
        compressed_size=compressed,
        message_end_time=end_ns,
        message_index_length=0,
        message_index_offsets={},
        message_start_time=start_ns,
        uncompressed_size=uncompressed,
    )
