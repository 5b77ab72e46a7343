"""The `shaped-control` command: its subcommands, read from one table, and ``main``.

Each subcommand lives in ``shaped_control.commands`` and gives a ``DESCRIPTION``,
``add_arguments(parser)`` and ``run(args) -> int``. Only the module of the subcommand
asked for is imported, so ``--help`` starts without numpy's friends. Domain errors are
caught once, in ``main``, and printed as ``error: ...`` with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NamedTuple, NoReturn

from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.startup import EXIT_INTERRUPTED, is_ros_import_error, ros_import_message

_PROG = "shaped-control"
_DESCRIPTION = (
    "Shaped-command control: an input shaper cancels a lightly damped mode that no "
    "sensor sees, while PID or sliding-mode feedback tracks the shaped reference."
)


class Command(NamedTuple):
    """One subcommand: its name, the module that implements it and its one-line help."""

    name: str
    module: str
    help: str


_HERE = "shaped_control.commands"
#: Every subcommand, in the order of ``--help``.
COMMANDS = (
    Command("run", f"{_HERE}.run.command",
            "run the paper's scenarios over the ROS 2 graph: recorded, summarised, plotted"),
    Command("paper", f"{_HERE}.paper.command",
            "the paper, claim by claim: its scenario matrix run, each claim checked"),
    Command("simulate", f"{_HERE}.simulate",
            "run one scenario offline (no ROS) and print its metrics"),
    Command("shaper", f"{_HERE}.shaper.command", "design a shaper and print its impulses"),
    Command("recommend", f"{_HERE}.recommend.command",
            "the shortest shaper that keeps V under a tolerance over an uncertainty band"),
    Command("analyze", f"{_HERE}.analyze",
            "compute the metrics of recorded bags, side by side, with plots"),
    Command("replay", f"{_HERE}.replay",
            "publish a bag's topics again with their original timing and bytes"),
    Command("reindex", f"{_HERE}.reindex",
            "finish a killed recording's files and write its metadata.yaml (ros2 bag reindex)"),
    Command("identify", f"{_HERE}.identify.command",
            "identify the lightly damped modes of recorded runs (commissioning)"),
    Command("commission", f"{_HERE}.commission.command",
            "excite, identify the hidden mode, recommend a shaper, verify it (run folder)"),
    Command("tune-pid", f"{_HERE}.tune_pid.command",
            "optimal PID gains (the paper's eq. 7) within the force limit, compared honestly"),
    Command("modes", f"{_HERE}.modes.command",
            "the closed loop's modes, a multi-mode shaper for them and what it buys"),
    Command("sweep", f"{_HERE}.sweep.command",
            "batched offline sweeps over the parameter table (grid, random, ready studies)"),
    Command("montecarlo", f"{_HERE}.montecarlo.command",
            "a Monte Carlo robustness study: residual vibration over random plants, per shaper"),
    Command("params", f"{_HERE}.params",
            "list every node parameter with unit, default and meaning"),
)  # fmt: skip


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are ConfigErrors: one line, ``error: ...``, status 2."""

    def error(self, message: str) -> NoReturn:
        raise ConfigError(f"{message} (see {self.prog} --help)")


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option), if any."""
    return next((word for word in argv if not word.startswith("-")), None)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser of ``shaped-control``: every subcommand named, the chosen one complete.

    Without ``argv`` every subcommand is complete (each module imported); with it, only
    the subcommand that ``argv`` names is, so that ``--help`` and one command start fast.
    """
    parser = _Parser(prog=_PROG, description=_DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    chosen = None if argv is None else _chosen(argv)
    for command in COMMANDS:
        if argv is not None and command.name != chosen:
            sub.add_parser(command.name, help=command.help)
            continue
        module = importlib.import_module(command.module)
        child = sub.add_parser(command.name, help=command.help, description=module.DESCRIPTION)
        module.add_arguments(child)
        child.set_defaults(handler=module.run)
    return parser


def _report(error: object) -> int:
    """Print ``error: ...`` on one line; the usage exit status (``nodes.usage.report``)."""
    from shaped_control.nodes.usage import report  # noqa: PLC0415 (scipy: on an error only)

    return report(error)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `shaped-control` and `python -m shaped_control`."""
    words = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser(words).parse_args(words)
        return int(args.handler(args))
    except ShapedControlError as error:
        return _report(error)
    except BrokenPipeError:  # output piped into `head` and the like: stop quietly
        sys.stderr.close()
        return 0
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        return _report(f"{where}{error.strerror or error}")
    except ImportError as error:  # rclpy or a message package: the ROS 2 environment
        if not is_ros_import_error(error):
            raise
        return _report(ros_import_message(error))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
