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
]

#: foxglove_bridge's port: what Foxglove's "Open connection" proposes.
DEFAULT_PORT = 8765
#: The interface the server listens on: this machine only, unless told otherwise.
DEFAULT_ADDRESS = "127.0.0.1"
#: Clients served at once (each may hold a backlog of nodes.live.CLIENT_BACKLOG_BYTES).
DEFAULT_MAX_CLIENTS = 4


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
