"""`shaped-control run`: the paper's scenarios over the ROS 2 graph, into a run folder."""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING

from shaped_control.commands._shared.options import (
    add_json_option,
    add_out_option,
    add_settle_option,
)
from shaped_control.commands._shared.run_folder import check_graph_files, check_out
from shaped_control.commands.run.compute import run_scenarios
from shaped_control.config import resolve_run, scenario_names, scenario_path
from shaped_control.core.errors import ConfigError
from shaped_control.nodes.live_options import add_live_argument

if TYPE_CHECKING:
    from shaped_control.nodes.live import LiveServer

DESCRIPTION = (
    "Run scenarios (default: the paper's four: PID, PID+ZV, SMC, SMC+ZVD) over the ROS 2 "
    "node graph in lockstep, record each to MCAP, and write metrics, plots and a "
    "summary into a new run folder. Scenarios: " + ", ".join(scenario_names()) + "."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``run``."""
    parser.add_argument(
        "scenarios", nargs="*", help="scenario names or params files (default: the paper's four)"
    )
    add_out_option(parser)
    parser.add_argument(
        "--offline", action="store_true", help="use the offline simulator instead of the graph"
    )
    add_json_option(parser, "print the metrics as JSON, keyed by scenario")
    add_live_argument(parser)
    add_settle_option(parser)


#: The paper's four cases: feedback alone, and feedback with its shaper.
PAPER_SCENARIOS = ("pid_unshaped", "pid_zv", "smc_unshaped", "smc_zvd")


def run(args: argparse.Namespace) -> int:
    """Run the scenarios of ``args`` into a new run folder; print their metrics."""
    names = list(args.scenarios) or list(PAPER_SCENARIOS)
    paths = [scenario_path(name) for name in names]
    scenarios = [resolve_run([path]).scenario for path in paths]  # refuse bad ones first
    if not args.offline:
        check_graph_files(paths)
    check_out(Path(args.out))
    with ExitStack() as stack:
        live = None if args.live is None else stack.enter_context(_live_server(args))
        return run_scenarios(args, names, paths, scenarios, live)


def _live_server(args: argparse.Namespace) -> LiveServer:
    """The live view of ``run --live``: one server for every scenario, said on stderr."""
    if args.offline:
        raise ConfigError("--live serves the ROS 2 graph's topics: leave out --offline")
    from shaped_control.nodes.live import LiveServer  # noqa: PLC0415 (rclpy: --live only)

    server = LiveServer(args.live)
    print(f"live view: {server.url} (Foxglove: Open connection)", file=sys.stderr)
    return server
