"""CDR bytes of the MuJoCo plant's per-step messages: the payload truth and the commands.

As ``bag/cdr_layouts`` does for the graph's messages: building an rclpy message and having
it serialised costs more than a physics step, so the plant publishes ``nav_msgs/Odometry``
from a template (the offsets of its 13 values found once, from a message rclpy
serialised with marker values) and reads ``std_msgs/Float64MultiArray`` commands straight
from their bytes when their layout is empty (as forward_command_controller's users send
them); any other command goes through rclpy's deserialiser.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray

from shaped_control.bag.cdr_layouts import Layout

#: Odometry's values in wire order: position, orientation (x, y, z, w), linear, angular.
_ODOMETRY_FIELDS = 13
_HEADER = b"\x00\x01\x00\x00"  # CDR little endian
#: An empty-layout Float64MultiArray: dim count 0, data_offset 0, the count, padding to 8.
_COMMANDS_HEAD = struct.Struct("<4sIII4x")


def _odometry_fields(message: Odometry) -> list[tuple[object, str]]:
    pose, twist = message.pose.pose, message.twist.twist
    return [
        *((pose.position, axis) for axis in "xyz"),
        *((pose.orientation, axis) for axis in "xyzw"),
        *((twist.linear, axis) for axis in "xyz"),
        *((twist.angular, axis) for axis in "xyz"),
    ]


def odometry_layout(frame_id: str, child_frame_id: str) -> Layout:
    """The Odometry layout with these frames; ``pack`` takes the 13 values in wire order."""
    message = Odometry()
    message.header.frame_id, message.child_frame_id = frame_id, child_frame_id
    markers = [1.0e300 / (i + 2) for i in range(_ODOMETRY_FIELDS)]
    for (owner, axis), marker in zip(_odometry_fields(message), markers, strict=True):
        setattr(owner, axis, marker)
    marked = serialize_message(message)
    offsets = tuple(marked.index(struct.pack("<d", marker)) for marker in markers)
    template = bytearray(marked)
    for at in offsets:
        template[at : at + 8] = bytes(8)
    end = max(offsets) + 8 + 36 * 8  # the twist covariance closes the message
    return Layout(bytes(template[:end]), offsets, ())


def pack_commands(values: Sequence[float]) -> bytes:
    """A Float64MultiArray with an empty layout and ``values``."""
    count = len(values)
    return _COMMANDS_HEAD.pack(_HEADER, 0, 0, count) + struct.pack(f"<{count}d", *values)


def read_commands(data: bytes) -> tuple[float, ...]:
    """The values of a Float64MultiArray's bytes (any layout); ValueError if malformed."""
    if len(data) >= _COMMANDS_HEAD.size and data[:4] == _HEADER:
        _, dims, _, count = _COMMANDS_HEAD.unpack_from(data)
        if dims == 0 and len(data) == _COMMANDS_HEAD.size + 8 * count:
            return struct.unpack_from(f"<{count}d", data, _COMMANDS_HEAD.size)
    try:
        return tuple(deserialize_message(data, Float64MultiArray).data)
    except Exception as error:  # rclpy raises bare exceptions for bad bytes
        raise ValueError(f"not a Float64MultiArray: {error}") from None
