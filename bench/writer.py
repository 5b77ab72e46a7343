"""The recorder's writer: ``BagWriter.write`` against the ``mcap`` Writer on the same bytes.

The messages are real CDR: one step of the graph's six loop topics, as the nodes' own
message writers make them (the exact bytes they publish), then stamped per step by
patching the stamp's bytes (the layout is fixed). Both sides write the same messages with the same
log and publish times, uncompressed, in chunks of the same size (BagWriter's default).
"""

from __future__ import annotations

import shutil
import struct
import tempfile
import time
from pathlib import Path

from bench.harness import Comparison
from shaped_control import wire
from shaped_control.bag import schemas
from shaped_control.bag.writer import BagWriter

CHUNK_SIZE = 1 << 20  # BagWriter's default chunk size


def step_messages() -> list[tuple[str, bytes]]:
    """One step of the loop topics as the graph publishes them: (topic, CDR bytes)."""
    from shaped_control.nodes import messages

    sample = (0.25, 0.5, 0.0)
    state = (0.2, 0.4, 0.21, 0.41)
    return [
        (wire.CLOCK, messages.ClockWriter().fill(1)),
        (wire.REFERENCE_RAW, messages.ReferenceWriter().fill(1, sample)),
        (wire.REFERENCE_SHAPED, messages.ReferenceWriter().fill(1, sample)),
        (wire.MEASURED, messages.MeasuredWriter().fill(1, state[:2])),
        (wire.TRUTH, messages.TruthWriter().fill(1, state, 3.0)),
        (wire.EFFORT, messages.EffortWriter().fill(1, 3.0)),
    ]


def stamped(data: bytes, time_ns: int) -> bytes:
    """``data`` with its leading stamp (a Header's or a Clock's) set to ``time_ns``."""
    seconds, nanoseconds = divmod(time_ns, wire.NS_PER_S)
    return data[:4] + struct.pack("<iI", seconds, nanoseconds) + data[12:]


def workload(steps: int) -> list[tuple[str, bytes, int, int]]:
    """``steps`` steps of the six topics: (topic, bytes, log time, stamp), 1 ms apart."""
    template = step_messages()
    out = []
    for k in range(steps):
        stamp = k * 1_000_000
        log_time = 1_700_000_000_000_000_000 + stamp
        out += [(topic, stamped(data, stamp), log_time, stamp) for topic, data in template]
    return out


def ours(messages: list[tuple[str, bytes, int, int]], folder: Path) -> float:
    """BagWriter, as the recorder writes; messages per second."""
    bag = folder / "ours"
    with BagWriter(bag, chunk_size_bytes=CHUNK_SIZE) as writer:
        for topic in dict.fromkeys(topic for topic, *_ in messages):
            writer.add_topic(topic, wire.TOPIC_TYPES[topic])
        write = writer.write
        started = time.perf_counter()
        for topic, data, log_time, stamp in messages:
            write(topic, data, log_time, stamp)
        writer.flush()
        elapsed = time.perf_counter() - started
    shutil.rmtree(bag)
    return len(messages) / elapsed


def mcap_writer(messages: list[tuple[str, bytes, int, int]], folder: Path) -> float:
    """The ``mcap`` library's Writer on the same bytes; messages per second."""
    from mcap.writer import CompressionType, Writer

    path = folder / "reference.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.NONE)
        writer.start(profile="ros2", library="bench")
        channels: dict[str, int] = {}
        for topic in dict.fromkeys(topic for topic, *_ in messages):
            type_name = wire.TOPIC_TYPES[topic]
            schema = writer.register_schema(
                type_name, "ros2msg", schemas.message_definition(type_name).encode()
            )
            channels[topic] = writer.register_channel(topic, "cdr", schema)
        add = writer.add_message
        started = time.perf_counter()
        for sequence, (topic, data, log_time, stamp) in enumerate(messages):
            add(channels[topic], log_time, data, stamp, sequence=sequence)
        writer.finish()
        elapsed = time.perf_counter() - started
    path.unlink()
    return len(messages) / elapsed


def comparisons(steps: int) -> list[Comparison]:
    """The writer comparison over ``steps`` steps of the six loop topics."""
    messages = workload(steps)
    folder = Path(tempfile.mkdtemp(prefix="bench-writer-"))
    return [
        Comparison(
            name="recorder's BagWriter on real CDR",
            unit="msgs/s",
            ours=lambda: ours(messages, folder),
            references={"mcap Writer": lambda: mcap_writer(messages, folder)},
            target=">= 0.8 x mcap Writer",
            target_ratio=0.8,
            notes=f"{len(messages)} messages ({steps} steps x 6 topics), chunks of 1 MiB, "
            "uncompressed",
        )
    ]
