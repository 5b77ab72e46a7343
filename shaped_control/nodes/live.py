"""The live view: the graph's topics served over the Foxglove WebSocket protocol, as they run.

``live`` (and ``graph --live``, ``shaped-control run --live``) starts the WebSocket server of
the ``foxglove-sdk`` package and advertises one channel per topic of the graph, with the
``ros2msg`` schema text the bags carry and the ``cdr`` encoding. The CDR bytes are
forwarded as they came from DDS, never re-serialised, as the recorder writes them; the log
time of a message is its own stamp (sim time in lockstep), as foxglove_bridge does on sim
time. A topic is subscribed only while a client subscribes to its channel, so a server
that nobody watches costs the graph nothing. At most ``--max-clients`` clients are served
(one more is answered 503 and closed), each with a backlog of at most CLIENT_BACKLOG_BYTES
from which the oldest message is dropped, and counted, when a client reads too slowly;
a client that leaves takes its backlog with it (``nodes.live_gate``). Open it in Foxglove:
Open connection, Foxglove WebSocket, ``ws://localhost:8765``; layouts are in
``share/shaped_control/layouts``.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.subscription import Subscription

from shaped_control import wire
from shaped_control.bag import schemas
from shaped_control.bag.cdr import leading_stamp_ns
from shaped_control.config import RosArguments
from shaped_control.core.errors import BagError, ConfigError, require_range
from shaped_control.nodes.live_gate import ClientGate
from shaped_control.nodes.live_options import (
    DEFAULT_ADDRESS,
    DEFAULT_MAX_CLIENTS,
    DEFAULT_PORT,
    add_address_arguments,
)
from shaped_control.nodes.params import refuse_undeclared
from shaped_control.nodes.qos import TOPIC_QOS
from shaped_control.nodes.spin import RosProcess, run_executable
from shaped_control.nodes.usage import Usage, graph_parameter_names, make_parser, topic

__all__ = ["LiveBridge", "LiveServer", "await_client", "main"]

#: How often (wall-clock s) the bridge follows the clients' subscriptions.
SYNC_PERIOD_S = 0.05
#: Bytes of messages waiting for one client before the oldest is dropped (counted): about
#: 5 s of every topic of the lockstep graph, and the most a client that never reads costs.
CLIENT_BACKLOG_BYTES = 8_000_000
#: Messages the SDK's own server holds per client in front of the gate, which reads them
#: at once (its drops would go uncounted, so the gate's backlog is the one that fills).
MESSAGE_BACKLOG = 8_192
#: The WebSocket subprotocol of the SDK's server: the Foxglove WebSocket protocol v1,
#: renamed from ``foxglove.websocket.v1`` by foxglove-sdk (same messages).
SUBPROTOCOL = "foxglove.sdk.v1"


def _sdk() -> ModuleType:
    """The foxglove-sdk package; ConfigError if it is not installed (a colcon install)."""
    try:
        import foxglove  # noqa: PLC0415 (optional: a clear error if missing)
    except ImportError as error:
        raise ConfigError(
            f"the live view needs the foxglove-sdk package ({error}): pip install foxglove-sdk"
        ) from None
    return foxglove


def _log_time_ns(data: bytes) -> int:
    """A message's own stamp (ns); the wall clock for one without a sane stamp."""
    try:
        stamp = leading_stamp_ns(data)
    except BagError:
        return time.time_ns()
    return stamp if stamp >= 0 else time.time_ns()


class LiveServer:
    """The Foxglove WebSocket server with one ``cdr`` channel per topic, ros2msg schemas.

    ``port`` 0 takes any free port (``port`` then says which). Counts which channels
    clients subscribe to (``wanted``), from the server's thread. Clients reach the server
    through a ``ClientGate``: at most ``max_clients``, each with a bounded backlog. Raises
    ConfigError if the port or the limit is out of range, or the port cannot be bound.
    Close it (or use it in ``with``) to stop it.
    """

    def __init__(
        self,
        port: int = DEFAULT_PORT,
        address: str = DEFAULT_ADDRESS,
        topics: Mapping[str, str] = wire.TOPIC_TYPES,
        max_clients: int = DEFAULT_MAX_CLIENTS,
    ) -> None:
        for name, value in (("port", port), ("max_clients", max_clients)):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"live {name}={value!r} is not an integer")
        require_range("port", port, 0, 65535, context="live")
        require_range("max_clients", max_clients, 1, 1000, context="live")
        foxglove = _sdk()
        self._lock = threading.Lock()
        self._clients: dict[str, int] = {}  # topic -> subscribed clients
        self._context = foxglove.Context()
        self.channels = {
            name: foxglove.Channel(
                name,
                schema=foxglove.Schema(
                    name=type_name,
                    encoding="ros2msg",
                    data=schemas.message_definition(type_name).encode(),
                ),
                message_encoding="cdr",
                context=self._context,
            )
            for name, type_name in topics.items()
        }
        self.types = dict(topics)
        try:
            self._server = foxglove.start_server(
                name="shaped_control",
                host="127.0.0.1",  # the gate's side only
                port=0,
                context=self._context,
                server_listener=self,
                message_backlog_size=MESSAGE_BACKLOG,
            )
        except RuntimeError as error:
            reason = str(error).removeprefix("FoxgloveError: ")
            raise ConfigError(f"live: cannot start the server: {reason}") from None
        try:
            self.gate = ClientGate(
                address, port, self._server.port, max_clients, CLIENT_BACKLOG_BYTES
            )
        except OSError as error:
            self._server.stop()
            reason = error.strerror or str(error)
            raise ConfigError(f"live: cannot serve on {address}:{port}: {reason}") from None
        self.address = address
        self.port = self.gate.port

    @property
    def url(self) -> str:
        """Where a client connects: ``ws://address:port``."""
        host = "localhost" if self.address in ("127.0.0.1", "0.0.0.0") else self.address
        return f"ws://{host}:{self.port}"

    def on_subscribe(self, _client: object, channel: Any) -> None:
        """A client subscribed to ``channel`` (the server's thread)."""
        with self._lock:
            self._clients[channel.topic] = self._clients.get(channel.topic, 0) + 1

    def on_unsubscribe(self, _client: object, channel: Any) -> None:
        """A client unsubscribed from ``channel`` or went away (the server's thread)."""
        with self._lock:
            left = self._clients.get(channel.topic, 0) - 1
            if left > 0:
                self._clients[channel.topic] = left
            else:
                self._clients.pop(channel.topic, None)

    def wanted(self) -> frozenset[str]:
        """The topics some client subscribes to now."""
        with self._lock:
            return frozenset(self._clients)

    def new_session(self) -> None:
        """Tell the clients that a new run starts: they clear what they show."""
        self._server.clear_session()

    def close(self) -> None:
        """Stop the gate and the server (the clients are disconnected); idempotent."""
        self.gate.close()
        self._server.stop()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LiveBridge(Node):
    """Forward the raw CDR bytes of each topic a client of ``server`` subscribes to.

    A timer on the steady clock follows the clients: it subscribes to a topic (raw, with
    the QoS the graph publishes it with) when the first client subscribes to its channel
    and drops the subscription when the last one leaves. ``forwarded`` counts per topic.
    The server belongs to the caller: the bridge never closes it.
    """

    def __init__(self, server: LiveServer, node_name: str = "live", **node_options: Any) -> None:
        super().__init__(node_name, **node_options)
        self.server = server
        self.forwarded: dict[str, int] = {}
        self._served: dict[str, Subscription] = {}
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(SYNC_PERIOD_S, self.sync, clock=steady)

    @property
    def serving(self) -> frozenset[str]:
        """The topics subscribed to now (and forwarded)."""
        return frozenset(self._served)

    def sync(self) -> None:
        """Subscribe to the topics clients want now; unsubscribe from the others."""
        for peer, dropped, _ in self.server.gate.departures():
            lost = f": {dropped} messages dropped, it read too slowly" if dropped else ""
            self.get_logger().info(f"a client left ({peer}){lost}")
        wanted = self.server.wanted()
        for name in sorted(wanted - self._served.keys()):
            self._served[name] = self._subscribe(name)
            self.get_logger().info(f"a client subscribed: serving {name}")
        for name in sorted(self._served.keys() - wanted):
            self.destroy_subscription(self._served.pop(name))

    def wait_for_client(
        self,
        spin_once: Callable[[], None],
        timeout_s: float,
        stop: Callable[[], bool] = lambda: False,
    ) -> bool:
        """Spin until a client subscribes to a topic and it is served; False after ``timeout_s``.

        ``spin_once`` spins the executor this bridge is on (its timer follows the clients);
        ``stop``: give up at once (a signal). Wall-clock bound: it waits for a person.
        """
        deadline = time.monotonic() + timeout_s
        while not stop():
            wanted = self.server.wanted()
            if wanted and wanted <= self.serving:
                return True
            if time.monotonic() > deadline:
                return False
            spin_once()
        return False

    def _subscribe(self, name: str) -> Subscription:
        log = self.server.channels[name].log
        type_name = self.server.types[name]
        self.forwarded.setdefault(name, 0)
        forwarded = self.forwarded

        def forward(data: bytes) -> None:
            log(data, log_time=_log_time_ns(data))
            forwarded[name] += 1

        return self.create_subscription(
            schemas.message_class(type_name), name, forward, TOPIC_QOS[name], raw=True
        )


def await_client(
    bridge: LiveBridge,
    spin_once: Callable[[], None],
    timeout_s: float,
    stop: Callable[[], bool] = lambda: False,
) -> bool:
    """``--wait-for-client``: say where to connect, wait for a client, say how it ended."""
    url = bridge.server.url
    print(
        f"live view: waiting up to {timeout_s:g} s for a client to subscribe at {url} "
        "(Foxglove: Open connection, Foxglove WebSocket)",
        file=sys.stderr,
        flush=True,
    )
    if bridge.wait_for_client(spin_once, timeout_s, stop):
        served = ", ".join(sorted(bridge.serving))
        print(f"live view: a client subscribed ({served}): starting", file=sys.stderr)
        return True
    if not stop():
        print(f"live view: no client in {timeout_s:g} s: starting without one", file=sys.stderr)
    return False


def _usage() -> Usage:
    served = tuple(topic(name, "(while a client subscribes)") for name in wire.TOPIC_TYPES)
    return Usage("live", __doc__ or "", subscribes=served)


def main(argv: list[str] | None = None) -> int:
    """The ``live`` executable: serve the graph's topics until SIGINT or SIGTERM."""
    usage = _usage()
    parser = make_parser(usage)
    add_address_arguments(parser)

    def live(process: RosProcess, options: argparse.Namespace, arguments: RosArguments) -> int:
        with LiveServer(options.port, options.address, max_clients=options.max_clients) as server:
            bridge = process.add(LiveBridge(server, context=process.context))
            try:  # it has no parameters: a -p or a 'live:' section for it is a mistake
                refuse_undeclared(bridge, (), arguments.wildcard_names() & graph_parameter_names())
            except ConfigError as error:
                stray = str(error).partition(":")[0]
                options_text = "it has none; its options are --port and --address"
                raise ConfigError(f"{stray}: {options_text}") from None
            print(f"live view: {server.url} (Foxglove: Open connection)", file=sys.stderr)
            process.spin()
        return 0

    return run_executable(None if argv is None else ["live", *argv], usage, live, parser)


if __name__ == "__main__":
    sys.exit(main())
