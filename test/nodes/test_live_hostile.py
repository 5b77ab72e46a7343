"""Clients of the live view that never read, and too many clients, on loopback.

A client that subscribes to every topic and then never reads costs the server at most
its backlog (the oldest messages are dropped, and counted); a client beyond
``max_clients`` is answered 503; a client that leaves takes everything with it (the count
of clients and the subscriptions go back to none). Counted in messages and clients.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time

import pytest
from node_helpers import SHORT_TRAJECTORY
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from shaped_control import wire
from shaped_control.nodes import live
from shaped_control.nodes.graph import Graph
from shaped_control.nodes.live import SUBPROTOCOL, LiveServer

pytestmark = pytest.mark.ros

BACKLOG = 200_000  # bytes: a fraction of the run's messages
VALUES = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 2.5}}


class Hostile:
    """A raw WebSocket client with a tiny receive buffer: subscribes to everything, then
    never reads again (the kernel's buffers cannot hide the backlog)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket()
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        self.sock.settimeout(10.0)
        self.sock.connect(("127.0.0.1", port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
            f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n".encode()
        )
        self.buffer = b""
        while b"\r\n\r\n" not in self.buffer:
            self.buffer += self.sock.recv(4096)
        assert self.buffer.startswith(b"HTTP/1.1 101"), self.buffer
        self.buffer = self.buffer.partition(b"\r\n\r\n")[2]
        channels: dict[str, int] = {}
        while len(channels) < len(wire.TOPIC_TYPES):
            message = json.loads(self._text())
            channels.update({c["topic"]: c["id"] for c in message.get("channels", [])})
        wanted = [{"id": i, "channelId": cid} for i, cid in enumerate(channels.values())]
        self._send(json.dumps({"op": "subscribe", "subscriptions": wanted}).encode())

    def _read(self, n: int) -> bytes:
        while len(self.buffer) < n:
            self.buffer += self.sock.recv(65536)
        data, self.buffer = self.buffer[:n], self.buffer[n:]
        return data

    def _text(self) -> bytes:
        """The next text frame's payload (binary frames before it are skipped)."""
        while True:
            head = self._read(2)
            length = head[1] & 0x7F
            if length == 126:
                (length,) = struct.unpack(">H", self._read(2))
            elif length == 127:
                (length,) = struct.unpack(">Q", self._read(8))
            payload = self._read(length)
            if head[0] & 0x0F == 1:
                return payload

    def _send(self, payload: bytes) -> None:
        mask = os.urandom(4)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        length = len(payload)
        size = bytes([0x80 | length]) if length < 126 else b"\xfe" + struct.pack(">H", length)
        self.sock.sendall(b"\x81" + size + mask + masked)

    def close(self) -> None:
        self.sock.close()


def wait_for(done, timeout_s: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        time.sleep(0.01)
    return done()


def test_a_client_that_never_reads_costs_its_backlog_and_too_many_are_refused(monkeypatch):
    monkeypatch.setattr(live, "CLIENT_BACKLOG_BYTES", BACKLOG)
    with LiveServer(port=0, max_clients=2) as server, Graph(values=VALUES, live=server) as graph:
        hostile = [Hostile(server.port) for _ in range(2)]
        with pytest.raises(InvalidStatus, match="503"):  # the third one
            connect(f"ws://127.0.0.1:{server.port}", subprotocols=[SUBPROTOCOL])
        deadline = time.monotonic() + 30.0
        while graph.live.serving != set(wire.TOPIC_TYPES) and time.monotonic() < deadline:
            graph.spin_once(0.01)
        result = graph.run(wall_timeout_s=120.0)
        forwarded = sum(graph.live.forwarded.values())
        for ws in hostile:
            ws.close()
        assert wait_for(lambda: server.gate.clients == 0), server.gate.clients
        assert wait_for(lambda: not server.wanted()), server.wanted()
        departed = server.gate.departures()
    assert result.finished and server.gate.refused == 1
    assert len(departed) == 2
    for client in departed:
        print(
            f"\n{client.peer}: {client.dropped} of {forwarded} dropped, peak {client.peak_bytes} B"
        )
        assert client.dropped > 0
        assert client.peak_bytes <= BACKLOG  # never more than its backlog
