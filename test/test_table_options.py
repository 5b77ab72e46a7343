"""Every command line option that names a table parameter is checked by its row (issue 21).

Before: ``shaper --wn 1e308`` was a numpy warning and an internal error, ``recommend
--wn-range 1 1e308`` an OverflowError traceback, ``identify --max-wn nan`` reached the
bag first. Each command declares its table options (``TABLE_OPTIONS``); this walks every
numeric option of every subcommand, so that a new one must be declared a table option or
named below as checked by its command's own rule, then feeds each table option hostile
values: each one its row refuses is one line naming the option, and status 2.
"""

import argparse
import importlib

import pytest

from shaped_control.cli import build_parser, main
from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import parameter

#: The command modules that declare table options, and a command line to add one to.
COMMANDS = {
    "shaper": ("shaped_control.commands.shaper.command", ["zv", "--wn", "10", "--zeta", "0.05"]),
    "recommend": (
        "shaped_control.commands.recommend.command",
        ["--wn", "10", "--wn-band", "0.1", "--zeta", "0.05"],
    ),
    "analyze": ("shaped_control.commands.analyze", ["nobag", "--no-plots"]),
    "identify": ("shaped_control.commands.identify.command", ["nobag", "--no-plots"]),
    "commission": ("shaped_control.commands.commission.command", []),
}
#: Numeric options that name no table parameter: each checked by its command's own rule
#: (tested in its command's tests and in test_hostile_cli).
OWN_RULE = {
    "run": {"--live", "--settle-s"},
    "paper": {"--settle-s"},
    "simulate": {"--settle-s"},
    "shaper": {"--band-tolerance"},
    "recommend": {"--wn-band", "--tolerance"},
    "analyze": {"--settle-s"},
    "replay": {"-r", "--read-ahead-queue-size", "--start-offset", "--clock", "--wait-for-subscribers"},
    "identify": {"--min-segment-s", "--excitation-end"},
    "commission": {
        "--tolerance", "--wn-fraction", "--span", "--max-velocity", "--max-acceleration",
        "--excitation-distance", "--move-distance", "--quiet-s", "--sample-period",
        "--window-s", "--settle-s", "--timeout-s",
    },
    "montecarlo": {"--rows", "--seed", "--settle-s", "--share", "-j"},
    "tune-pid": {"--starts", "--samples", "--max-iterations", "--seed", "--settle-s"},
    "modes": {"--settle-s"},
    "sweep": {"--points", "--random", "--seed", "-j", "--batch-rows", "--settle-s"},
}  # fmt: skip
HOSTILE = ["1e308", "1e-300", "nan", "-1", "inf"]


def _table_options(command: str) -> dict[str, tuple[str, str]]:
    return importlib.import_module(COMMANDS[command][0]).TABLE_OPTIONS


def _numeric_options() -> dict[str, dict[str, argparse.Action]]:
    commands = build_parser()._subparsers._group_actions[0].choices
    return {
        name: {
            action.option_strings[0]: action
            for action in sub._actions
            if action.option_strings and action.type in (int, float)
        }
        for name, sub in commands.items()
    }


def test_every_numeric_option_is_a_table_option_or_has_its_own_rule():
    for command, options in _numeric_options().items():
        table = set(_table_options(command)) if command in COMMANDS else set()
        assert set(options) == table | OWN_RULE.get(command, set()), command


CASES = [
    (command, option, value)
    for command in COMMANDS
    for option in _table_options(command)
    for value in HOSTILE
]


def _in_range(row, value: str) -> bool:
    """Whether the row takes ``value`` (an integer row takes integer literals only)."""
    if row.kind is int and not value.lstrip("-").isdigit():
        return False  # argparse refuses it: one line naming the option too
    try:
        row.coerce(int(value) if row.kind is int else float(value))
    except ConfigError:
        return False
    return True


@pytest.mark.parametrize(("command", "option", "value"), CASES, ids=str)
def test_a_value_the_row_refuses_is_one_line_naming_the_option(capsys, command, option, value):
    node, name = _table_options(command)[option]
    if _in_range(parameter(node, name), value):
        pytest.skip(f"{option} {value} is in the row's range")
    action = _numeric_options()[command][option]
    values = [value] * (action.nargs if isinstance(action.nargs, int) else 1)
    code = main([command, *COMMANDS[command][1], option, *values])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(lines) == 1 and lines[0].startswith("error: ") and option in lines[0], lines
