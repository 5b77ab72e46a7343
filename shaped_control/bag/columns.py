"""Columns of joint values from blocks of CDR messages, decoded with numpy, a block at once.

The graph publishes every message of a topic with the same layout (the same joint names,
the same array lengths), so in a block of such messages the stamp and each value sit at
the same offsets: one gather reads a field of every message. The layout is taken from
the block's first message (``cdr``'s decoder says its names and lengths, ``layout``
where the fields sit) and checked against every other message byte for byte, all but the
stamp and the values; a block that does not match is decoded message by message with
``cdr``'s decoders instead, which also name what is wrong with a bad message.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from shaped_control.bag import schemas
from shaped_control.bag.cdr import (
    StampedJoints,
    decode_joint_state,
    decode_joint_trajectory_point,
)
from shaped_control.bag.reader import MessageBlock, TopicInfo
from shaped_control.core.errors import BagError, clip
from shaped_control.wire import NS_PER_S

#: The two message kinds the analysis reads, by type name.
JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
_DECODERS: dict[str, Callable[[bytes], StampedJoints]] = {
    JOINT_STATE: decode_joint_state,
    JOINT_TRAJECTORY: decode_joint_trajectory_point,
}
_HEADER = 4  # the CDR encapsulation header
_STAMP = slice(4, 12)  # int32 seconds, uint32 nanoseconds, first in every stamped message


class Wanted(NamedTuple):
    """One column: the value of ``field`` (position, velocity, acceleration, effort) of a joint."""

    field: str
    joint: str


class Columns(NamedTuple):
    """A topic's stamps and wanted values, in log-time order.

    A value is NaN, and ``missing``, where a message lacks the joint or the field.
    """

    stamp_ns: np.ndarray  # (n,) int64
    values: np.ndarray  # (n, wanted) float64
    missing: np.ndarray  # (n, wanted) bool


def require_types(
    path: object, topics: Mapping[str, TopicInfo], expected: Mapping[str, str]
) -> None:
    """Raise BagError unless each expected topic present in ``topics`` has its expected type.

    The decoders read the bytes as the expected type, so a topic of another type (a bag of
    another project), a type name that is not one, or a definition other than the installed
    one (its recorded type hash differs) would be decoded as garbage or fail deep inside.
    """
    for topic, wanted in expected.items():
        info = topics.get(topic)
        if info is None:
            continue
        try:
            found = schemas.normalize_type(info.type_name)
        except BagError:
            found = ""
        if found != wanted:
            shown = clip(info.type_name) if found else f"{clip(info.type_name)!r} (not a type name)"
            raise BagError(
                f"bag {path}: topic {topic} has type {shown}, expected {wanted}: "
                "it is not a recording of the shaped_control graph"
            )
        installed = _installed_hash(wanted)
        if info.type_hash and installed and info.type_hash != installed:
            raise BagError(
                f"bag {path}: topic {topic} has type {wanted} with another definition (type "
                f"hash {clip(info.type_hash)}, expected {installed}): its messages cannot "
                "be read as the installed type"
            )


def _installed_hash(type_name: str) -> str:
    """The installed type's hash; '' if its description cannot be read (then not checked)."""
    try:
        return schemas.type_hash(type_name)
    except BagError:
        return ""


def _strings_end(data: bytes, at: int, order: str, count: int) -> int:
    """The offset after ``count`` CDR strings starting at ``at`` (aligned to 4 first)."""
    for _ in range(count):
        at += -(at - _HEADER) % 4
        (length,) = np.frombuffer(data, dtype=order + "u4", count=1, offset=at)
        at += 4 + int(length)
    return at


def layout(data: bytes, sample: StampedJoints, type_name: str) -> dict[str, tuple[int, int]]:
    """Where each double array of a message sits: ``{field: (offset, count)}``.

    ``sample`` is the message decoded by ``cdr`` (its names and array lengths).
    """
    order = ">" if data[1] == 0x00 else "<"
    at = _strings_end(data, 12, order, 1)  # frame_id
    at += -(at - _HEADER) % 4
    at = _strings_end(data, at + 4, order, len(sample.names))
    fields = ["position", "velocity", "effort"]
    if type_name == JOINT_TRAJECTORY:
        at += -(at - _HEADER) % 4 + 4  # the count of points
        fields = ["position", "velocity", "acceleration", "effort"]
    found: dict[str, tuple[int, int]] = {}
    for name in fields:
        count = len(getattr(sample, name))
        at += -(at - _HEADER) % 4 + 4
        if count:
            at += -(at - _HEADER) % 8
        found[name] = (at, count)
        at += 8 * count
    return found


def _matrix(block: MessageBlock, length: int) -> np.ndarray:
    """The block's messages as rows of one (n, length) uint8 matrix."""
    return block.buffer[block.start[:, None] + np.arange(length)]


def _skeleton(length: int, fields: dict[str, tuple[int, int]], type_name: str) -> np.ndarray:
    """The bytes that must be equal in every message of one layout: all but the values."""
    mask = np.ones(length, dtype=bool)
    mask[_STAMP] = False
    for offset, count in fields.values():
        mask[offset : offset + 8 * count] = False
    if type_name == JOINT_TRAJECTORY:  # the point's time_from_start, after its arrays
        mask[max(offset + 8 * count for offset, count in fields.values()) :] = False
    return mask


def decode_block(block: MessageBlock, wanted: Sequence[Wanted]) -> Columns:
    """The wanted columns of every message in ``block`` (see the module docstring)."""
    decode = _DECODERS.get(block.type_name)
    if decode is None:  # a type the caller did not check with require_types
        raise BagError(
            f"{block.topic} has type {clip(block.type_name)}, expected one of "
            + ", ".join(_DECODERS)
        )
    n = len(block.start)
    if n == 0:
        return Columns(
            np.empty(0, np.int64), np.empty((0, len(wanted))), np.empty((0, len(wanted)), bool)
        )
    first_data = block.data(0)
    first = _decoded(decode, first_data, block, 0)
    length = len(first_data)
    if (block.length == length).all():
        fields = layout(first_data, first, block.type_name)
        rows = _matrix(block, length)
        mask = _skeleton(length, fields, block.type_name)
        if (rows[:, mask] == rows[0, mask]).all():
            return _gathered(rows, first, fields, wanted)
    return _one_by_one(block, decode, wanted)


def _gathered(
    rows: np.ndarray,
    first: StampedJoints,
    fields: dict[str, tuple[int, int]],
    wanted: Sequence[Wanted],
) -> Columns:
    """Columns read straight from the rows of messages of one layout."""
    order = ">" if rows[0, 1] == 0x00 else "<"
    seconds = rows[:, 4:8].copy().view(order + "i4")[:, 0].astype(np.int64)
    nanoseconds = rows[:, 8:12].copy().view(order + "u4")[:, 0].astype(np.int64)
    values = np.full((len(rows), len(wanted)), np.nan)
    missing = np.ones((len(rows), len(wanted)), dtype=bool)
    for j, (field, joint) in enumerate(wanted):
        offset, count = fields[field]
        if joint not in first.names or first.names.index(joint) >= count:
            continue
        at = offset + 8 * first.names.index(joint)
        values[:, j] = rows[:, at : at + 8].copy().view(order + "f8")[:, 0]
        missing[:, j] = False
    return Columns(seconds * NS_PER_S + nanoseconds, values, missing)


def _one_by_one(
    block: MessageBlock, decode: Callable[[bytes], StampedJoints], wanted: Sequence[Wanted]
) -> Columns:
    """Columns of a block of mixed layouts, decoded message by message."""
    n = len(block.start)
    stamps = np.empty(n, dtype=np.int64)
    values = np.full((n, len(wanted)), np.nan)
    missing = np.ones((n, len(wanted)), dtype=bool)
    for i in range(n):
        sample = _decoded(decode, block.data(i), block, i)
        stamps[i] = sample.stamp_ns
        for j, (field, joint) in enumerate(wanted):
            array = getattr(sample, field)
            if joint in sample.names and sample.names.index(joint) < len(array):
                values[i, j] = array[sample.names.index(joint)]
                missing[i, j] = False
    return Columns(stamps, values, missing)


def _decoded(
    decode: Callable[[bytes], StampedJoints], data: bytes, block: MessageBlock, i: int
) -> StampedJoints:
    try:
        return decode(data)
    except BagError as error:
        raise BagError(f"{block.topic} at log time {block.log_time_ns[i]} ns: {error}") from None


def joined(parts: list[Columns], width: int) -> Columns:
    """One topic's columns from its blocks' (in the order read)."""
    if not parts:
        return Columns(np.empty(0, np.int64), np.empty((0, width)), np.empty((0, width), bool))
    return Columns(
        np.concatenate([p.stamp_ns for p in parts]),
        np.concatenate([p.values for p in parts]),
        np.concatenate([p.missing for p in parts]),
    )
