"""``shaped-control reindex BAG``: finish the files of a killed recording, write metadata.yaml.

Named after ``ros2 bag reindex``. A recorder killed by SIGKILL (or a power cut) leaves
MCAP files without a summary and footer, and a bag directory without metadata.yaml:
rosbags refuses it ("File end magic is invalid"), the mcap CLI can only scan it, rosbag2
finds no metadata. Each unfinished file is rewritten from its complete records (schemas,
channels, metadata and every message of each complete chunk: bytes, log and publish
times and sequence numbers unchanged) into an ordinary finished file, which replaces it
atomically; finished files are left alone. metadata.yaml is then written from what the
files hold, as the recorder would have written it. Running it twice changes nothing.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.writer import Writer

from shaped_control.bag.reader import _scan, _summary_index
from shaped_control.bag.rosbag2 import ROSBAG2_RECORD, SERIALIZED_METADATA
from shaped_control.bag.writer import (
    LIBRARY,
    _FileInfo,
    _Topic,
    bag_metadata,
    write_metadata_yaml,
)
from shaped_control.core.errors import BagError

__all__ = ["Reindexed", "reindex"]

_INDEX = re.compile(r"_(\d+)\.mcap$")


@dataclass(frozen=True)
class Reindexed:
    """What ``reindex`` did: the files it finished, and every file with its message count."""

    bag_dir: Path
    finished: tuple[str, ...]  # names of the files that were rewritten
    counts: dict[str, int]  # file name -> messages it holds

    def summary(self) -> str:
        """One line for the user."""
        total = sum(self.counts.values())
        done = ", ".join(self.finished) if self.finished else "none (every file was finished)"
        return (
            f"reindexed {self.bag_dir}: {len(self.counts)} file(s), {total} messages; "
            f"finished {done}; wrote {self.bag_dir / 'metadata.yaml'}"
        )


def _files(bag_dir: Path) -> list[Path]:
    """The bag's MCAP files in recording order (``name_0.mcap``, ``name_1.mcap``, ...)."""
    if not bag_dir.is_dir():
        raise BagError(f"reindex: {bag_dir} is not a bag directory")
    files = sorted(bag_dir.glob("*.mcap"))
    if not files:
        raise BagError(f"reindex: {bag_dir} holds no .mcap file")

    def order(path: Path) -> tuple[int, str]:
        match = _INDEX.search(path.name)
        return (int(match.group(1)) if match else -1, path.name)

    return sorted(files, key=order)


def _records(path: Path) -> Iterator[Header | Schema | Channel | Message | Metadata]:
    """The complete records of an unfinished file, in order (BagError if it is not MCAP)."""
    with path.open("rb") as stream:
        if stream.read(8) != b"\x89MCAP0\r\n":
            raise BagError(f"reindex: {path} is not an MCAP file")
    yield from _scan(path)


def _rewrite(path: Path) -> None:
    """Write the complete part of ``path`` as a finished file, then put it in its place."""
    temporary = path.with_name(path.name + ".reindex")
    with temporary.open("wb") as stream:
        writer = Writer(stream)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for record in _records(path):
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library or LIBRARY)
            elif isinstance(record, Schema):
                schema_ids[record.id] = writer.register_schema(
                    record.name, record.encoding, record.data
                )
            elif isinstance(record, Channel):
                channel_ids[record.id] = writer.register_channel(
                    record.topic,
                    record.message_encoding,
                    schema_ids.get(record.schema_id, 0),
                    dict(record.metadata),
                )
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
            elif record.channel_id in channel_ids:
                writer.add_message(
                    channel_ids[record.channel_id],
                    record.log_time,
                    record.data,
                    record.publish_time,
                    record.sequence,
                )
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(temporary, path)


def _custom_data(metadata: dict[str, dict[str, str]]) -> dict[str, str]:
    """The ``custom_data`` that a file's ``rosbag2`` record keeps (``{}`` if none)."""
    text = metadata.get(ROSBAG2_RECORD, {}).get(SERIALIZED_METADATA, "")
    try:
        info = yaml.safe_load(text) if text else {}
    except yaml.YAMLError:
        return {}
    custom = info.get("custom_data") if isinstance(info, dict) else None
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}


def reindex(bag_dir: str | Path) -> Reindexed:
    """Finish every unfinished file of ``bag_dir`` and write its metadata.yaml.

    Raises BagError if the directory holds no MCAP file or a file is not a ROS 2 MCAP file.
    """
    bag_dir = Path(bag_dir)
    topics: dict[str, _Topic] = {}
    counts: dict[str, int] = {}
    files: list[_FileInfo] = []
    custom: dict[str, str] = {}
    finished: list[str] = []
    for path in _files(bag_dir):
        index = _summary_index(path)
        if index is None:
            _rewrite(path)
            finished.append(path.name)
            index = _summary_index(path)
            if index is None:
                raise BagError(f"reindex: {path} could not be finished")
        for channel_id, channel in index.channels.items():
            schema = index.schemas.get(channel.schema_id)
            topics.setdefault(
                channel.topic,
                _Topic(
                    schema.name if schema else "",
                    channel.metadata.get("offered_qos_profiles", "[]"),
                    channel.metadata.get("topic_type_hash", ""),
                ),
            )
            n = index.counts.get(channel_id, 0)
            counts[channel.topic] = counts.get(channel.topic, 0) + n
        held = sum(index.counts.values())
        files.append(_FileInfo(path.name, index.start_ns, index.end_ns - index.start_ns, held))
        custom = _custom_data(index.metadata) or custom
    write_metadata_yaml(bag_dir, bag_metadata(topics, counts, files, custom))
    return Reindexed(bag_dir, tuple(finished), {f.path: f.count for f in files})
