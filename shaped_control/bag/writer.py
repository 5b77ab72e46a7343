"""A rosbag2-compatible MCAP writer: one run is a bag directory of numbered MCAP files.

The layout is the one ``ros2 bag record -s mcap`` makes for Jazzy: ``<bag>/<bag>_0.mcap``
(``_1``, ``_2``, ... after a split) and ``<bag>/metadata.yaml`` (version 9), profile
``ros2``, ``ros2msg`` schemas named ``pkg/msg/Type``, ``cdr`` messages, channel
metadata ``offered_qos_profiles`` and ``topic_type_hash``, and in every file a ``rosbag2``
metadata record whose ``serialized_metadata`` is the bag's metadata as YAML, written when
the file is opened and again before it is finished (rosbag2's ``update_metadata``): a
file read without metadata.yaml keeps the distro and custom data. Messages are chunked,
indexed and summarised; every finished chunk is handed to the OS at once, so a killed
process leaves a file that is readable up to its last chunk. A write that the file system
refuses (a full disk) stops the writer: the file is cut after its last complete chunk and
finished there (``bag.salvage``), and metadata.yaml counts what the bag holds.
"""

from __future__ import annotations

import enum
import os
import threading
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import BinaryIO, NamedTuple, NoReturn

import yaml
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer

from shaped_control import __version__, startup
from shaped_control.bag import salvage, schemas
from shaped_control.bag.rosbag2 import ROSBAG2_RECORD, SERIALIZED_METADATA, OfferedQos, qos_to_yaml
from shaped_control.core.errors import BagError, require_choice, require_non_negative

__all__ = ["BagWriteError", "BagWriter", "Compression", "fresh_directory"]

METADATA_VERSION = 9  # rosbag2 metadata.yaml version written by Jazzy
ROS_DISTRO = "jazzy"
LIBRARY = f"shaped_control/{__version__}"


def fresh_directory(parent: Path, name: str) -> Path:
    """Create and return ``parent/name``, or ``name-2``, ``name-3``, ... if it exists.

    Each folder is claimed by its ``mkdir``: two processes started in the same second (so
    with the same time-stamped name) get one folder each, never the same.
    """
    suffix = 1
    while True:
        folder = parent / (name if suffix == 1 else f"{name}-{suffix}")
        try:
            folder.mkdir(parents=True)
        except FileExistsError:
            suffix += 1
        else:
            return folder


class BagWriteError(BagError):
    """The file system refused a write (full disk, file size limit): the bag takes no more."""


class Compression(enum.Enum):
    """Compression of each MCAP chunk."""

    NONE = "none"
    ZSTD = "zstd"
    LZ4 = "lz4"


_MCAP_COMPRESSION = {
    Compression.NONE: CompressionType.NONE,
    Compression.ZSTD: CompressionType.ZSTD,
    Compression.LZ4: CompressionType.LZ4,
}


@dataclass(frozen=True)
class _Topic:
    """A topic as the bag metadata and each file's channel describe it."""

    type_name: str
    qos_yaml: str
    type_hash: str


class _FileInfo(NamedTuple):
    """One file's entry in the bag metadata (metadata.yaml's ``files``)."""

    path: str
    start_ns: int
    duration_ns: int
    count: int

    def to_dict(self) -> dict[str, object]:
        return {
            "path": self.path,
            "starting_time": {"nanoseconds_since_epoch": self.start_ns},
            "duration": {"nanoseconds": self.duration_ns},
            "message_count": self.count,
        }


class _Sink:
    """The file as the mcap writer sees it: appends, and counts what it was given.

    mcap writes to its stream only when it finishes a chunk (and for the header and the
    summary), so comparing ``offset`` with the handed-over size tells, per message and
    without a system call, whether a chunk was finished.
    """

    def __init__(self, stream: BinaryIO) -> None:
        self.stream = stream
        self.offset = 0

    def write(self, data: bytes) -> int:
        """Append ``data`` to the file."""
        self.offset += len(data)
        return self.stream.write(data)

    def tell(self) -> int:
        """The size of the file so far."""
        return self.offset

    def flush(self) -> None:
        """Hand the buffered bytes to the OS."""
        self.stream.flush()


class _File:
    """One open MCAP file of the bag.

    ``good`` is the size of its complete part: every byte up to it has reached the OS and
    ends a record. After a failed write, ``salvage`` cuts the file there and it is finished
    from a scan of itself instead of by the mcap writer (whose state then is unknown).
    """

    def __init__(self, path: Path, compression: Compression, chunk_size_bytes: int) -> None:
        self.path = path
        self.stream: BinaryIO = path.open("xb")
        self.sink = _Sink(self.stream)
        self.mcap: Writer | None = Writer(
            self.sink,  # type: ignore[arg-type]  # what mcap uses of a stream
            chunk_size=chunk_size_bytes,
            compression=_MCAP_COMPRESSION[compression],
        )
        self.mcap.start(profile="ros2", library=LIBRARY)
        self.schema_ids: dict[str, int] = {}
        self.channel_ids: dict[str, int] = {}
        self.schemas: list[Schema] = []  # as registered: a salvaged file's summary lists them
        self.channels: list[Channel] = []
        self.count = 0
        self.start_ns = 0
        self.end_ns = 0
        self.good = 0
        self.held: salvage.Salvaged | None = None  # after a salvage: what the file holds

    def add_topic(self, topic: str, info: _Topic) -> None:
        mcap = self._writer()
        if info.type_name not in self.schema_ids:
            definition = schemas.message_definition(info.type_name).encode()
            schema_id = mcap.register_schema(info.type_name, "ros2msg", definition)
            self.schema_ids[info.type_name] = schema_id
            self.schemas.append(
                Schema(id=schema_id, data=definition, encoding="ros2msg", name=info.type_name)
            )
        metadata = {"offered_qos_profiles": info.qos_yaml, "topic_type_hash": info.type_hash}
        schema_id = self.schema_ids[info.type_name]
        channel_id = mcap.register_channel(topic, "cdr", schema_id, metadata)
        self.channel_ids[topic] = channel_id
        self.channels.append(
            Channel(
                id=channel_id,
                topic=topic,
                message_encoding="cdr",
                metadata=metadata,
                schema_id=schema_id,
            )
        )

    def add_metadata(self, name: str, record: Mapping[str, str]) -> None:
        if self.mcap is None:
            salvage.append_metadata(self.stream, name, record)
        else:
            self.mcap.add_metadata(name, record)
        self._hand_over()

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        mcap = self.mcap
        if mcap is None:
            raise BagError(f"{self.path} takes no more messages: a write to it failed")
        count = self.count + 1
        if count == 1 or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        if log_time_ns > self.end_ns:  # noqa: PLR1730 (a max() call costs more, per message)
            self.end_ns = log_time_ns
        self.count = count
        mcap.add_message(self.channel_ids[topic], log_time_ns, data, publish_time_ns, count)
        if self.sink.offset != self.good:  # a chunk was finished: to the OS now (SIGKILL)
            self._hand_over()

    def flush(self) -> None:
        """Finish the chunk in progress and hand it to the OS."""
        if self.mcap is not None:
            self.mcap.flush()
            self._hand_over()

    def info(self) -> _FileInfo:
        """Return the entry of this file in the bag metadata, as of now."""
        return _FileInfo(
            path=self.path.name,
            start_ns=self.start_ns,
            duration_ns=self.end_ns - self.start_ns,
            count=self.count,
        )

    def salvage(self) -> None:
        """After a failed write: cut the file to its complete part, which it then holds.

        ``held``, the count and the times become those of that part; from now on the file
        takes metadata records only. Raises OSError if the file cannot be reopened.
        """
        with suppress(OSError):  # closing retries the buffered write that failed
            self.stream.close()
        self.mcap = None
        self.stream = self.path.open("r+b")
        os.ftruncate(self.stream.fileno(), self.good)
        self.held = salvage.contents(self.stream, self.good, self.channels)
        self.stream.seek(self.good)
        self.count = sum(self.held.counts.values())
        self.start_ns, self.end_ns = self.held.start_ns, self.held.end_ns

    def finish(self) -> None:
        """Write the summary and close the file.

        If that fails (a full disk), the file is salvaged and finished from a scan of
        itself, and the OSError is raised after; if even that fails, the file is left cut
        at its complete part (a scan reads it).
        """
        failed: OSError | None = None
        try:
            if self.mcap is not None:
                try:
                    self.mcap.finish()
                    self._hand_over()
                    return
                except OSError as error:
                    failed = error
                    self.salvage()
            salvage.finish(self.stream, self.good, self.schemas, self.channels)
        finally:
            with suppress(OSError):
                self.stream.close()
        if failed is not None:
            raise failed

    def _writer(self) -> Writer:
        if self.mcap is None:
            raise BagError(f"{self.path} takes no more messages: a write to it failed")
        return self.mcap

    def _hand_over(self) -> None:
        self.stream.flush()
        self.good = self.stream.tell()


class BagWriter:
    """Write a run as a rosbag2 bag directory of MCAP files; use as a context manager.

    Parameters
    ----------
    bag_dir
        The bag directory to create; it must not exist or be empty. Files are named
        ``<bag_dir.name>_<index>.mcap``.
    compression
        Chunk compression (``none``, ``zstd`` or ``lz4``).
    split_size_bytes, split_duration_ns
        Start a new file when the current one reaches this size (bytes, checked at chunk
        boundaries) or spans this log-time duration (ns); 0 disables.
    chunk_size_bytes
        Uncompressed size at which a chunk is finished.
    custom_data
        rosbag2's ``custom_data`` (``ros2 bag record --custom-data``): string pairs kept
        in metadata.yaml and in every file's ``rosbag2`` record.

    """

    def __init__(
        self,
        bag_dir: str | Path,
        *,
        compression: Compression | str = Compression.NONE,
        split_size_bytes: int = 0,
        split_duration_ns: int = 0,
        chunk_size_bytes: int = 1 << 20,
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        self.bag_dir = Path(bag_dir)
        name = compression.value if isinstance(compression, Compression) else compression
        self._compression = Compression(
            require_choice("compression", name, [c.value for c in Compression], "BagWriter")
        )
        require_non_negative("split_size_bytes", split_size_bytes)
        require_non_negative("split_duration_ns", split_duration_ns)
        if self.bag_dir.exists() and (not self.bag_dir.is_dir() or any(self.bag_dir.iterdir())):
            raise BagError(f"bag directory {self.bag_dir} already exists and is not empty")
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self._split_size = split_size_bytes
        self._split_duration = split_duration_ns
        self._splitting = bool(split_size_bytes or split_duration_ns)
        # Splits happen at chunk boundaries: keep chunks well below the split size.
        self._chunk_size = (
            min(chunk_size_bytes, max(split_size_bytes // 4, 4096))
            if split_size_bytes
            else chunk_size_bytes
        )
        self._custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._topics: dict[str, _Topic] = {}
        self._metadata: dict[str, dict[str, str]] = {}
        self._counts: dict[str, int] = {}
        self._closed_files: list[_FileInfo] = []
        self._closed_counts: dict[str, int] = {}  # messages per topic in the closed files
        self.failure: str | None = None  # why writing stopped (a failed write), if it did
        #: Messages given to ``write`` that the bag does not hold: after a failed write, those
        #: of the chunks that never reached the disk, the failed one and every later one.
        #: ``sum(counts.values()) + not_written`` is every message ever given.
        self.not_written = 0
        self._lock = threading.RLock()
        self._busy = False
        self._close_requested = False
        self._closed = False
        self._file: _File | None = self._open_file()
        startup.opened(self)  # a Ctrl-C inside an import now unwinds and finishes the bag

    @property
    def paths(self) -> list[Path]:
        """The MCAP files written so far, in order."""
        done = [self.bag_dir / f.path for f in self._closed_files]
        return done + ([self._file.path] if self._file else [])

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return dict(self._counts)

    @property
    def failed(self) -> bool:
        """True once a write has failed: the bag then keeps what it held and takes no more."""
        return self.failure is not None

    @property
    def closed(self) -> bool:
        """True once the bag is finished."""
        return self._closed

    def add_topic(
        self,
        topic: str,
        type_name: str,
        *,
        offered_qos: Sequence[OfferedQos] = (),
        type_hash: str = "",
    ) -> None:
        """Register ``topic`` of ``type_name`` (pkg/msg/Type); the hash defaults to the type's."""
        with self._operation():
            current = self._require_open()
            if topic in self._topics:
                raise BagError(f"topic {topic} is already registered in {self.bag_dir}")
            normalized = schemas.normalize_type(type_name)
            info = _Topic(
                normalized, qos_to_yaml(offered_qos), type_hash or schemas.type_hash(normalized)
            )
            schemas.message_definition(normalized)  # fail here, not at the first message
            self._topics[topic] = info
            self._counts[topic] = 0
            current.add_topic(topic, info)  # buffered: an OSError comes at the next hand-over

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Store an MCAP metadata record (string map) in this file and every later split."""
        with self._operation():
            if name == ROSBAG2_RECORD:
                raise BagError(
                    f"metadata name {name!r} is rosbag2's own record in {self.bag_dir}: "
                    "pass custom_data to BagWriter instead"
                )
            record = {str(k): str(v) for k, v in data.items()}
            self._metadata[name] = record
            current = self._require_open()
            try:
                current.add_metadata(name, record)
            except OSError as error:
                self._fail(error)

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Write one CDR message (receive time ``log_time_ns``, stamp ``publish_time_ns``).

        Raises BagWriteError if the file system refuses the write (a full disk, a file size
        limit), and on every later call: the bag keeps what it held until then (``failure``
        says why) and is finished by ``close`` as usual.

        This is the recorder's hot path, once per message: the lock and the busy mark are
        taken inline (no context manager), and everything but the mcap call is a few
        attribute reads in the usual case.
        """
        with self._lock:
            if self._busy:
                raise BagError(f"bag {self.bag_dir} is busy: a write re-entered the writer")
            self._busy = True
            try:
                current = self._file
                if self.failure is not None:
                    self.not_written += 1
                    raise BagWriteError(self.failure)
                if current is None:
                    raise BagError(f"bag {self.bag_dir} is already closed")
                if topic not in self._counts:
                    raise BagError(f"topic {topic} is not registered: call add_topic first")
                stamp_ns = log_time_ns if publish_time_ns is None else publish_time_ns
                try:
                    if self._splitting and self._should_split(current, log_time_ns):
                        current = self._rotate()
                        if self.failure is not None:  # the finished file could not be finished
                            self.not_written += 1
                            raise BagWriteError(self.failure)
                    current.write(topic, data, log_time_ns, stamp_ns)
                except OSError as error:
                    self._fail(error, taken=1)
                self._counts[topic] += 1
            finally:
                self._busy = False
            if self._close_requested:
                self.close()

    def flush(self) -> None:
        """Finish the chunk in progress and hand it to the OS (bounds the loss on a kill)."""
        with self._operation():
            if self._file is not None and self.failure is None:
                try:
                    self._file.flush()
                except OSError as error:
                    self._fail(error)

    def close(self) -> None:
        """Finish every file and write metadata.yaml; idempotent and safe in a signal handler.

        Called from a handler that interrupted a write in the same thread, it defers the
        close to the end of that write. It does not raise for a full disk: what could not
        be finished is said in ``failure``.
        """
        with self._lock:
            if self._busy:
                self._close_requested = True
                return
            self._busy = True
            try:
                if not self._closed:
                    self._closed = True
                    try:
                        self._finish_file()
                        self._write_metadata_yaml()
                    except OSError as error:
                        self.failure = self.failure or self._reason(error)
                    startup.closed(self)
            finally:
                self._busy = False

    def __enter__(self) -> BagWriter:
        """Return self; the bag is finished on exit, also after an exception."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        """Close the bag."""
        self.close()

    @contextmanager
    def _operation(self) -> Iterator[None]:
        """Hold the lock and mark the writer busy, so a signal handler's close waits for us."""
        with self._lock:
            if self._busy:
                raise BagError(f"bag {self.bag_dir} is busy: a write re-entered the writer")
            self._busy = True
            try:
                yield
            finally:
                self._busy = False
            if self._close_requested:
                self.close()

    def _require_open(self) -> _File:
        if self._file is None:
            raise BagError(f"bag {self.bag_dir} is already closed")
        return self._file

    def _open_file(self) -> _File:
        index = len(self._closed_files)
        path = self.bag_dir / f"{self.bag_dir.name}_{index}.mcap"
        opened = _File(path, self._compression, self._chunk_size)
        try:
            for topic, info in self._topics.items():
                opened.add_topic(topic, info)
            for name, record in self._metadata.items():
                opened.add_metadata(name, record)
            self._add_bag_record(opened, [*self._closed_files, opened.info()])
        except OSError:
            with suppress(OSError):  # a file without its schemas is of no use: none at all
                opened.stream.close()
            path.unlink(missing_ok=True)
            raise
        return opened

    def _should_split(self, current: _File, log_time_ns: int) -> bool:
        if current.count == 0:
            return False
        by_time = self._split_duration and log_time_ns - current.start_ns >= self._split_duration
        by_size = self._split_size and current.sink.offset >= self._split_size
        return bool(by_time or by_size)

    def _rotate(self) -> _File:
        self._finish_file()
        self._file = self._open_file()
        return self._file

    def _fail(self, error: OSError, taken: int = 0) -> NoReturn:
        """Stop writing after ``error``: keep the complete part of the file, then raise.

        ``taken``: messages given to this call and not yet counted (1 for a ``write``).
        """
        self.not_written += taken
        self.failure = self.failure or self._reason(error)
        current = self._file
        if current is not None:
            try:
                current.salvage()
            except OSError:  # cannot even cut it: a scan still reads it to its last chunk
                self._file = None
                self._closed_files.append(current.info())
            else:
                self._count_held(current)
        raise BagWriteError(self.failure) from None

    def _count_held(self, current: _File) -> None:
        """Count per topic what the closed files and the salvaged ``current`` hold.

        What was counted written but is not held (a chunk that never reached the disk)
        moves to ``not_written``.
        """
        held = current.held.counts if current.held is not None else {}
        before = sum(self._counts.values())
        self._counts = {
            topic: self._closed_counts.get(topic, 0) + held.get(topic, 0) for topic in self._topics
        }
        self.not_written += before - sum(self._counts.values())

    def _reason(self, error: OSError, file: _File | None = None) -> str:
        file = file or self._file
        where = error.filename or (file.path if file is not None else self.bag_dir)
        return f"cannot write {where}: {error.strerror or error}"

    def _finish_file(self) -> None:
        current = self._file
        if current is None:
            return
        self._file = None
        try:
            if current.mcap is not None:
                with suppress(OSError):  # then the finish fails too, and salvages the file
                    self._add_bag_record(current, [*self._closed_files, current.info()])
            current.finish()
        except OSError as error:
            self.failure = self.failure or self._reason(error, current)
        if current.held is not None:
            self._count_held(current)
        self._closed_files = [*self._closed_files, current.info()]
        self._closed_counts = dict(self._counts)

    def _add_bag_record(self, file: _File, files: list[_FileInfo]) -> None:
        """Write rosbag2's ``rosbag2`` record: the bag's metadata as of ``files``."""
        text = yaml.safe_dump(self._bag_metadata(files), sort_keys=False)
        file.add_metadata(ROSBAG2_RECORD, {SERIALIZED_METADATA: text})

    def _bag_metadata(self, files: list[_FileInfo]) -> dict[str, object]:
        """Return the bag's rosbag2 metadata (metadata.yaml's content) over ``files``."""
        return bag_metadata(self._topics, self._counts, files, self._custom_data)

    def _write_metadata_yaml(self) -> None:
        write_metadata_yaml(self.bag_dir, self._bag_metadata(self._closed_files))


def bag_metadata(
    topics: Mapping[str, _Topic],
    counts: Mapping[str, int],
    files: Sequence[_FileInfo],
    custom_data: Mapping[str, str],
) -> dict[str, object]:
    """The rosbag2 bag metadata (version 9) of ``files`` holding ``counts`` per topic."""
    counted = [f for f in files if f.count]
    start = min((f.start_ns for f in counted), default=0)
    end = max((f.start_ns + f.duration_ns for f in counted), default=0)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(counts.values()),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": topic,
                    "type": info.type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": yaml.safe_load(info.qos_yaml),
                    "type_description_hash": info.type_hash,
                },
                "message_count": counts.get(topic, 0),
            }
            for topic, info in topics.items()
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [f.to_dict() for f in files],
        "custom_data": dict(custom_data),
        "ros_distro": ROS_DISTRO,
    }


def write_metadata_yaml(bag_dir: Path, info: Mapping[str, object]) -> None:
    """Write ``bag_dir/metadata.yaml`` from bag metadata, atomically (a temporary renamed)."""
    text = yaml.safe_dump({"rosbag2_bagfile_information": dict(info)}, sort_keys=False)
    temporary = bag_dir / "metadata.yaml.tmp"
    temporary.write_text(text, encoding="utf-8")
    temporary.replace(bag_dir / "metadata.yaml")
