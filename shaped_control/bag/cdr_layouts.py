"""Exact CDR bytes of the graph's per-step messages, as templates with fields at fixed offsets.

The lockstep loop sends six small messages a step. Building an rclpy message and letting
rclpy convert it to C and serialise it, then converting every received one back to a
Python object, costs more than the rest of a step; the nodes instead publish and take
the serialised bytes (``publish(bytes)``, ``raw=True`` subscriptions). A ``Layout`` is
the exact XCDR1 little-endian encoding of one message shape (say, a JointState with the
name ``m1``, one position and one velocity): packing writes the stamp and the float64
values into it in one ``struct`` call; unpacking checks that every other byte (lengths,
names, padding) is the template's, so a message of that shape is read in one call, and
any other message (another frame_id, more joints, big endian) is left to the general
decoder of ``bag.cdr``. The bytes are what rosbag2 and every CDR reader expect (no
trailing padding, unlike ``rclpy.serialization.serialize_message``).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from operator import itemgetter

from shaped_control.wire import NS_PER_S

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options


class _Builder:
    """Appends aligned little-endian CDR primitives and remembers where the floats went."""

    def __init__(self) -> None:
        self.data = bytearray(_ENCAPSULATION)
        self.values_at: list[int] = []
        self.padding: list[tuple[int, int]] = []  # (offset, length): bytes of no meaning

    def _align(self, size: int) -> None:
        pad = (-(len(self.data) - len(_ENCAPSULATION))) % size
        if pad:
            self.padding.append((len(self.data), pad))
            self.data += bytes(pad)

    def uint32(self, value: int) -> None:
        self._align(4)
        self.data += struct.pack("<I", value)

    def stamp(self) -> None:
        """A builtin_interfaces/Time (at offset 4: every message here starts with one)."""
        self.uint32(0)
        self.uint32(0)

    def string(self, text: str) -> None:
        raw = text.encode() + b"\x00"
        self.uint32(len(raw))
        self.data += raw

    def strings(self, texts: Sequence[str]) -> None:
        self.uint32(len(texts))
        for text in texts:
            self.string(text)

    def float64s(self, count: int) -> None:
        """A float64 sequence of ``count`` values (zeros in the template)."""
        self.uint32(count)
        if count:  # an empty sequence is not aligned: nothing follows its length
            self._align(8)
            for _ in range(count):
                self.values_at.append(len(self.data))
                self.data += bytes(8)

    def layout(self) -> Layout:
        return Layout(bytes(self.data), tuple(self.values_at), tuple(self.padding))


class Layout:
    """One message shape: its template bytes and the offsets of its float64 values.

    ``pack(time_ns, values)`` gives the message's bytes (padding zeroed); ``unpack(data)``
    gives ``(stamp_ns, values)`` if ``data`` has exactly this shape, else None. Padding
    is not compared: CDR leaves its content open (rclpy's serialiser leaves it unset).
    """

    STAMP_AT = 4

    def __init__(
        self, template: bytes, values_at: tuple[int, ...], padding: tuple[tuple[int, int], ...]
    ) -> None:
        self.size = len(template)
        fields = sorted(
            [(self.STAMP_AT, "iI", 8), *((at, "d", 8) for at in values_at)]
            + [(at, f"{length}x", length) for at, length in padding]
        )
        form, args, consts, values, cursor = ["<"], [], [], [], 0
        for at, code, width in fields:
            if at > cursor:  # the constant bytes before this field
                consts.append(len(args))
                form.append(f"{at - cursor}s")
                args.append(template[cursor:at])
            form.append(code)
            if code == "d":
                values.append(len(args))
                args.append(0.0)
            elif code == "iI":
                args += [0, 0]
            cursor = at + width
        if cursor < self.size:
            consts.append(len(args))
            form.append(f"{self.size - cursor}s")
            args.append(template[cursor:])
        self._struct = struct.Struct("".join(form))
        self._stamp_slot = consts[0] + 1  # the encapsulation header first, the stamp next
        #: the template with its padding zeroed: what ``pack`` overwrites the fields of
        self._template = self._struct.pack(*args)
        self._count = len(values_at)
        self._runs = _runs(values_at)
        self._constant = itemgetter(*consts)
        self._constants = self._constant(args)
        #: the values of unpacked fields, a tuple (``itemgetter`` of one item gives the
        #: item, so none or one value is a slice of the fields)
        few = slice(values[0], values[0] + 1) if values else slice(0, 0)
        self._values: Callable[[tuple], tuple[float, ...]] = (
            itemgetter(*values) if len(values) > 1 else itemgetter(few)
        )

    def pack(self, time_ns: int, values: Sequence[float] = ()) -> bytes:
        """The message stamped ``time_ns`` (integer ns) with ``values`` in wire order."""
        return self.packer()(time_ns, values)

    def packer(self) -> Callable[[int, Sequence[float]], bytes]:
        """``pack`` over a buffer of its own, for one writer to call once a step.

        The template is copied once; each call writes the stamp and the values into it
        in place (one ``pack_into`` per run of consecutive values) and returns a copy, so
        no argument list is built and no constant byte is packed again. Not for two
        threads at once: each writer takes its own.
        """
        buffer = bytearray(self._template)
        stamp_into = _STAMP.pack_into
        count, runs = self._count, self._runs

        def pack(time_ns: int, values: Sequence[float] = ()) -> bytes:
            if len(values) != count:
                raise ValueError(f"expected {count} values, got {len(values)}")
            stamp_into(buffer, self.STAMP_AT, *divmod(time_ns, NS_PER_S))
            for values_into, at, run in runs:
                values_into(buffer, at, *values[run])
            return bytes(buffer)

        return pack

    def unpack(self, data: bytes) -> tuple[int, tuple[float, ...]] | None:
        """``(stamp_ns, values)`` of a message of exactly this shape; None for any other."""
        if len(data) != self.size:
            return None
        fields = self._struct.unpack(data)
        if self._constant(fields) != self._constants:
            return None
        stamp = fields[self._stamp_slot] * NS_PER_S + fields[self._stamp_slot + 1]
        return stamp, self._values(fields)


#: A Time or a Duration: int32 seconds, uint32 nanoseconds.
_STAMP = struct.Struct("<iI")


def _runs(values_at: tuple[int, ...]) -> tuple[tuple[Callable[..., None], int, slice], ...]:
    """The float64 values at ``values_at`` as runs of consecutive ones: (pack_into, at, slice)."""
    runs: list[tuple[Callable[..., None], int, slice]] = []
    start = 0
    for index, at in enumerate(values_at):
        last = index + 1 == len(values_at)
        if last or values_at[index + 1] != at + 8:
            first = values_at[start]
            count = index + 1 - start
            runs.append((struct.Struct(f"<{count}d").pack_into, first, slice(start, index + 1)))
            start = index + 1
    return tuple(runs)


def clock_layout() -> Layout:
    """rosgraph_msgs/msg/Clock."""
    builder = _Builder()
    builder.stamp()
    return builder.layout()


def joint_state_layout(
    names: Sequence[str], position: int, velocity: int, effort: int, frame_id: str = ""
) -> Layout:
    """sensor_msgs/msg/JointState with ``names`` and that many positions, velocities, efforts.

    Its values are the positions, then the velocities, then the efforts.
    """
    builder = _Builder()
    builder.stamp()
    builder.string(frame_id)
    builder.strings(names)
    for count in (position, velocity, effort):
        builder.float64s(count)
    return builder.layout()


def trajectory_point_layout(names: Sequence[str], frame_id: str = "") -> Layout:
    """trajectory_msgs/msg/JointTrajectory with one point of one value per joint.

    The point has positions, velocities and accelerations (no effort) and a zero
    ``time_from_start``; its values are the positions, velocities, accelerations.
    """
    builder = _Builder()
    builder.stamp()
    builder.string(frame_id)
    builder.strings(names)
    builder.uint32(1)  # one point
    for _ in range(3):
        builder.float64s(len(names))
    builder.float64s(0)  # effort
    builder.stamp()  # time_from_start: a builtin_interfaces/Duration, laid out like a Time
    return builder.layout()
