"""The options several commands take, each declared once; each command gives its own help."""

from __future__ import annotations

import argparse
from collections.abc import Mapping

from shaped_control.core.identify import DEFAULT_MAX_WN_RAD_S
from shaped_control.core.metrics import DEFAULT_SETTLE_S
from shaped_control.core.parameters import parameter
from shaped_control.core.shapers import SHAPERS

#: The default help of ``--settle-s``.
SETTLE_HELP = (
    "open the residual window S s after the longest shaper among the runs has finished "
    f"(default {DEFAULT_SETTLE_S:g})"
)


def shaper_names(*, none: bool = True) -> tuple[str, ...]:
    """The shaper types of the registry, for help texts and choices (``none`` optional)."""
    return tuple(name for name in SHAPERS if none or name != "none")


def add_json_option(parser: argparse.ArgumentParser, help: str) -> None:
    """``--json``: print the result as JSON instead of text."""
    parser.add_argument("--json", action="store_true", help=help)


def add_out_option(
    parser: argparse.ArgumentParser, help: str = "parent folder of the run folder (default: runs)"
) -> None:
    """``--out``: the parent of the run folder (checked by ``run_folder.check_out``)."""
    parser.add_argument("--out", default="runs", help=help)


def add_params_file_option(
    parser: argparse.ArgumentParser, help: str, default: str | None = None
) -> None:
    """``--params-file SCENARIO``: a scenario name or a ROS 2 params file."""
    parser.add_argument("--params-file", default=default, metavar="SCENARIO", help=help)


def add_param_option(
    parser: argparse.ArgumentParser, help: str, metavar: str = "NODE.NAME=VALUE"
) -> None:
    """``-p``/``--param NODE.NAME=VALUE``: an override on top of the params file (repeatable)."""
    parser.add_argument("-p", "--param", action="append", default=[], metavar=metavar, help=help)


def add_settle_option(parser: argparse.ArgumentParser, help: str = SETTLE_HELP) -> None:
    """``--settle-s S``: where the residual window opens after the shapers end."""
    parser.add_argument("--settle-s", type=float, default=DEFAULT_SETTLE_S, metavar="S", help=help)


def add_plots_options(parser: argparse.ArgumentParser, help: str) -> None:
    """``--plots DIR`` and ``--no-plots``: where a command that reads bags puts its figures."""
    parser.add_argument("--plots", metavar="DIR", help=help)
    parser.add_argument("--no-plots", action="store_true", help="write no figures")


def add_max_wn_option(parser: argparse.ArgumentParser) -> None:
    """``--max-wn``: the top of the band identification searches (identify, commission)."""
    parser.add_argument(
        "--max-wn", type=float, default=DEFAULT_MAX_WN_RAD_S, metavar="RAD_S",
        help=f"top of the band searched [rad/s] (default {DEFAULT_MAX_WN_RAD_S:g})",
    )  # fmt: skip


def add_workers_options(parser: argparse.ArgumentParser) -> None:
    """``-j N`` worker processes, or ``--scheduler ADDRESS``: a dask.distributed cluster."""
    parser.add_argument(
        "-j", "--jobs", type=int, default=None, metavar="N",
        help="worker processes (default: the CPUs this process may use)",
    )  # fmt: skip
    parser.add_argument(
        "--scheduler", default=None, metavar="ADDRESS",
        help="run the batches on a dask.distributed cluster: a scheduler's address "
        "(tcp://host:8786) or local:N (N worker processes started for the run); needs dask "
        "and distributed installed (instead of -j)",
    )  # fmt: skip


def add_study_outputs(parser: argparse.ArgumentParser, document: str) -> None:
    """A batch study's outputs: --out, --no-plots, --json (``document``), --settle-s."""
    add_out_option(parser)
    parser.add_argument("--no-plots", action="store_true", help="write no figures")
    add_json_option(parser, f"print the {document} document")
    add_settle_option(
        parser, f"open each residual window S s after the shaper ends (default {DEFAULT_SETTLE_S})"
    )


def check_table_options(args: argparse.Namespace, rows: Mapping[str, tuple[str, str]]) -> None:
    """Check each given option that names a table parameter by that parameter's row.

    ``rows``: option (``--wn``) -> (node, parameter) of the table. A value the row refuses
    (out of its range, not finite) raises ConfigError naming the option, before the command
    computes anything with it; an option of two values (``--wn-range LOW HIGH``) is
    checked value by value. An option not given (None) is left to the command's default.
    """
    for option, (node, name) in rows.items():
        value = getattr(args, option.lstrip("-").replace("-", "_"))
        if value is None:
            continue
        row = parameter(node, name)
        if isinstance(value, list | tuple):
            for edge, item in zip(("LOW", "HIGH"), value, strict=True):
                row.coerce(item, f"{option} {edge}")
        else:
            row.coerce(value, option)
