"""The live server's front door: a bounded number of clients, each with a bounded backlog.

The foxglove-sdk server can neither limit its clients nor say what it dropped, and holds a
backlog per client that a client which never reads fills for good. ``ClientGate`` listens
on the live view's address and port and relays each client to the SDK's server (on a
loopback port of its own), byte for byte, with two rules: a client beyond
``max_clients`` gets ``503 Service Unavailable`` and is closed; and the frames for a client
wait in a backlog of at most ``backlog_bytes``, from which the oldest messageData frame
is dropped (and counted) when a new one does not fit. Frames of the protocol's control
plane (text, ping, close) are never dropped. When either side closes, both are, and the
client's backlog goes with it. No ROS and no foxglove import: asyncio in a thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import struct
import threading
from collections import deque
from concurrent.futures import Future
from typing import NamedTuple

__all__ = ["ClientGate", "Departure"]

#: The answer to a client beyond the limit (before any WebSocket handshake).
BUSY = b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
#: Opcodes of a WebSocket frame (RFC 6455) and the Foxglove protocol's messageData.
_BINARY, _MESSAGE_DATA = 0x2, 0x01
_FIN = 0x80
#: The kernel's send buffer of a client's socket (bytes; Linux doubles it): what a client
#: that never reads holds besides its backlog (autotuned, it could grow to megabytes).
SEND_BUFFER_BYTES = 65_536
#: How long a refused client may take to send its request before it is closed (s).
REFUSAL_READ_S = 5.0


class Departure(NamedTuple):
    """A client that left: who, how many messages its backlog dropped, its largest size."""

    peer: str
    dropped: int
    peak_bytes: int


class _Backlog:
    """The frames waiting for one client; the oldest messageData frame goes first."""

    def __init__(self, limit_bytes: int) -> None:
        self.limit = limit_bytes
        self.frames: deque[tuple[bytes, bool]] = deque()  # (frame, droppable)
        self.size = 0
        self.peak = 0  # the largest size it had, once a put was done
        self.dropped = 0
        self.ready = asyncio.Event()

    def put(self, frame: bytes, droppable: bool) -> None:
        """Queue ``frame``; drop the oldest droppable ones while the backlog is too big."""
        self.frames.append((frame, droppable))
        self.size += len(frame)
        while self.size > self.limit:
            index = next((i for i, (_, d) in enumerate(self.frames) if d), None)
            if index is None:
                break  # only control frames: they all go (a few, small)
            old, _ = self.frames[index]
            del self.frames[index]
            self.size -= len(old)
            self.dropped += 1
        self.peak = max(self.peak, self.size)
        self.ready.set()

    def take(self) -> bytes | None:
        """The oldest frame, or None if there is none."""
        if not self.frames:
            self.ready.clear()
            return None
        frame, _ = self.frames.popleft()
        self.size -= len(frame)
        return frame


async def _frame(reader: asyncio.StreamReader) -> tuple[bytes, bool]:
    """One server-to-client WebSocket frame, and whether it is a droppable messageData."""
    head = await reader.readexactly(2)
    length = head[1] & 0x7F
    extra = b""
    if length == 126:
        extra = await reader.readexactly(2)
        (length,) = struct.unpack(">H", extra)
    elif length == 127:
        extra = await reader.readexactly(8)
        (length,) = struct.unpack(">Q", extra)
    payload = await reader.readexactly(length)
    whole = head[0] & _FIN and head[0] & 0x0F == _BINARY
    return head + extra + payload, bool(whole and payload[:1] == bytes([_MESSAGE_DATA]))


class ClientGate:
    """Relay clients on ``address:port`` to the server on loopback ``upstream_port``.

    ``port`` 0 takes a free port (``port`` then says which). Raises OSError if the port
    cannot be bound. ``clients`` (now), ``refused`` and ``departures()`` say what happened.
    """

    def __init__(
        self, address: str, port: int, upstream_port: int, max_clients: int, backlog_bytes: int
    ) -> None:
        self.max_clients = max_clients
        self.backlog_bytes = backlog_bytes
        self.upstream_port = upstream_port
        self.clients = 0
        self.refused = 0
        self._departed: list[Departure] = []
        self._lock = threading.Lock()
        self._loop = asyncio.new_event_loop()
        started: Future[asyncio.Server] = Future()
        self._thread = threading.Thread(
            target=self._run, args=(address, port, started), name="live-gate", daemon=True
        )
        self._thread.start()
        self._server = started.result()  # raises the OSError of a port that cannot be bound
        self.port: int = self._server.sockets[0].getsockname()[1]

    def departures(self) -> list[Departure]:
        """The clients that left since the last call."""
        with self._lock:
            left, self._departed = self._departed, []
        return left

    def close(self) -> None:
        """Stop listening and close every client; idempotent."""
        if self._loop.is_closed():
            return
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5.0)

    def _run(self, address: str, port: int, started: Future[asyncio.Server]) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            server = self._loop.run_until_complete(asyncio.start_server(self._serve, address, port))
        except OSError as error:
            started.set_exception(error)
            self._loop.close()
            return
        started.set_result(server)
        try:
            self._loop.run_forever()
        finally:
            server.close()
            for task in asyncio.all_tasks(self._loop):
                task.cancel()
            with contextlib.suppress(Exception):
                self._loop.run_until_complete(asyncio.sleep(0))
            self._loop.close()

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """One client: refused if there are too many, else relayed until either side closes."""
        peer = "{}:{}".format(*writer.get_extra_info("peername")[:2])
        if self.clients >= self.max_clients:
            self.refused += 1
            with contextlib.suppress(
                OSError, asyncio.IncompleteReadError, asyncio.LimitOverrunError
            ):
                # read the request first (an unread one makes the close a reset), not for long
                await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), REFUSAL_READ_S)
                writer.write(BUSY)
                await writer.drain()
            writer.close()
            with contextlib.suppress(OSError):
                await writer.wait_closed()
            return
        self.clients += 1
        client = writer.get_extra_info("socket")
        if client is not None:
            client.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
        backlog = _Backlog(self.backlog_bytes)
        try:
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.upstream_port)
        except OSError:
            self.clients -= 1
            writer.close()
            return
        relays = [
            asyncio.ensure_future(self._to_server(reader, up_writer)),
            asyncio.ensure_future(self._from_server(up_reader, backlog)),
            asyncio.ensure_future(self._to_client(backlog, writer)),
        ]
        try:
            await asyncio.wait(relays, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for relay in relays:
                relay.cancel()
            for stream in (writer, up_writer):
                stream.close()
            self.clients -= 1
            with self._lock:
                self._departed.append(Departure(peer, backlog.dropped, backlog.peak))
            backlog.frames.clear()

    @staticmethod
    async def _to_server(reader: asyncio.StreamReader, up_writer: asyncio.StreamWriter) -> None:
        """The client's bytes to the server, as they come (its subscriptions, its close)."""
        with contextlib.suppress(OSError, asyncio.IncompleteReadError):
            while data := await reader.read(65536):
                up_writer.write(data)
                await up_writer.drain()

    @staticmethod
    async def _from_server(up_reader: asyncio.StreamReader, backlog: _Backlog) -> None:
        """The server's handshake answer, then its frames, into the client's backlog."""
        with contextlib.suppress(OSError, asyncio.IncompleteReadError, asyncio.LimitOverrunError):
            backlog.put(await up_reader.readuntil(b"\r\n\r\n"), droppable=False)
            while True:
                backlog.put(*await _frame(up_reader))

    @staticmethod
    async def _to_client(backlog: _Backlog, writer: asyncio.StreamWriter) -> None:
        """The backlog to the client, as fast as it reads (a client that never reads: never)."""
        with contextlib.suppress(OSError):
            while True:
                await backlog.ready.wait()
                while (frame := backlog.take()) is not None:
                    writer.write(frame)
                    await writer.drain()
