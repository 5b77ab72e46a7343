"""The live view's command-line options, with no ROS import (the CLI builds them without rclpy).

``graph --live [PORT]``, ``shaped-control run --live [PORT]`` and the ``live`` executable
share them; the server itself is ``nodes.live``.
"""

from __future__ import annotations

import argparse

__all__ = [
    "DEFAULT_ADDRESS",
    "DEFAULT_MAX_CLIENTS",
    "DEFAULT_PORT",
    "add_address_arguments",
    "add_live_argument",
    "add_wait_argument",
]

#: foxglove_bridge's port: what Foxglove's "Open connection" proposes.
DEFAULT_PORT = 8765
#: The interface the server listens on: this machine only, unless told otherwise.
DEFAULT_ADDRESS = "127.0.0.1"
#: Clients served at once (each may hold a backlog of nodes.live.CLIENT_BACKLOG_BYTES).
DEFAULT_MAX_CLIENTS = 4
#: ``--wait-for-client`` without a value: how long (s) to wait for a client to subscribe.
DEFAULT_CLIENT_WAIT_S = 120.0
#: The longest wait ``--wait-for-client`` takes (s): a day.
MAX_CLIENT_WAIT_S = 86_400.0


def add_live_argument(parser: argparse.ArgumentParser) -> None:
    """``--live [PORT]``: serve the graph's topics to Foxglove while it runs."""
    parser.add_argument(
        "--live", type=int, nargs="?", const=DEFAULT_PORT, metavar="PORT",
        help=f"serve the topics over the Foxglove WebSocket protocol on PORT (default "
        f"{DEFAULT_PORT}; 0: any free port) while the graph runs; see `live --help`",
    )  # fmt: skip


def add_address_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``live`` executable's ``--port``, ``--address`` and ``--max-clients``."""
    parser.add_argument(
        "--port", type=int, default=DEFAULT_PORT,
        help=f"WebSocket port, 0 to 65535 (0: any free port; default {DEFAULT_PORT})",
    )  # fmt: skip
    parser.add_argument(
        "--address", default=DEFAULT_ADDRESS,
        help=f"interface to listen on (default {DEFAULT_ADDRESS}: this machine only; "
        "0.0.0.0: every interface)",
    )  # fmt: skip
    parser.add_argument(
        "--max-clients", type=int, default=DEFAULT_MAX_CLIENTS, metavar="N",
        help=f"clients served at once, 1 to 1000 (default {DEFAULT_MAX_CLIENTS}); one more "
        "is answered 503 Service Unavailable",
    )  # fmt: skip


def _wait_s(text: str) -> float:
    """The seconds of ``--wait-for-client``: a number above 0, at most MAX_CLIENT_WAIT_S."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not 0.0 < value <= MAX_CLIENT_WAIT_S:
        raise argparse.ArgumentTypeError(
            f"{text!r} is out of range: expected 0 < seconds <= {MAX_CLIENT_WAIT_S:g}"
        )
    return value


def add_wait_argument(parser: argparse.ArgumentParser) -> None:
    """``--wait-for-client [S]``: a lockstep run is over in seconds; let a client see it."""
    parser.add_argument(
        "--wait-for-client", type=_wait_s, nargs="?", const=DEFAULT_CLIENT_WAIT_S,
        metavar="S",
        help="with --live: before the first step, wait up to S s (default "
        f"{DEFAULT_CLIENT_WAIT_S:g}) for a client to subscribe to a topic, so that it sees "
        "the run from its start (a lockstep run can be over before Foxglove connects); "
        "after S s the run starts without one",
    )  # fmt: skip
