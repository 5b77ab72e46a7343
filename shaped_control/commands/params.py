"""`shaped-control params`: every node parameter with its unit, default, range and meaning."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from shaped_control.commands._shared.tables import markdown_table
from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import NODES, RECORDER_PARAMETERS, node_parameters

DESCRIPTION = "List the parameters of the graph's nodes: unit, default, range, meaning."
#: The recorder is no node of the loop (the table's rows), but a node of the graph all the same.
RECORDER = "recorder"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``params``."""
    parser.add_argument("node", nargs="?", help=f"only this node ({', '.join((*NODES, RECORDER))})")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table (README)")


def run(args: argparse.Namespace) -> int:
    """Print the parameters of every node (or of one), as text or a Markdown table.

    Without a node, the Markdown table is the loop's (the README's parameter table); the
    recorder's, with its own columns, is ``params recorder --markdown``.
    """
    if args.node is not None and args.node not in (*NODES, RECORDER):
        raise ConfigError(
            f"node={args.node!r} is not a node of the graph: expected one of "
            + ", ".join((*NODES, RECORDER))
        )
    if args.node == RECORDER:
        lines = _recorder_markdown() if args.markdown else _recorder_text()
    elif args.markdown:  # the loop's table (the README's); the recorder's has other columns
        lines = _markdown([args.node] if args.node else list(NODES))
    else:
        lines = _text([args.node]) if args.node else _text(list(NODES)) + _recorder_text()
    print("\n".join(lines))
    return 0


def _recorder_markdown() -> list[str]:
    """The recorder's parameters, all read-only (it opens its bag at start-up)."""
    rows = [
        ("recorder", f"`{name}`", f"`{default}`", valid, "read-only", description)
        for name, (default, description, valid) in RECORDER_PARAMETERS.items()
    ]
    return markdown_table(("node", "parameter", "default", "valid", "runtime", "meaning"), rows)


def _recorder_text() -> list[str]:
    """One line per recorder parameter, as ``_text`` gives a loop node's."""
    lines = [f"## {RECORDER}"]
    for name, (default, description, valid) in RECORDER_PARAMETERS.items():
        shown = "unset" if default is None else repr(default)
        lines.append(f"  {name} = {shown} ({valid}, read-only): {description}")
    return lines


def _markdown(nodes: Sequence[str]) -> list[str]:
    """The README's table: one row per parameter, a shared one once."""
    rows = []
    for node in nodes:
        for spec in node_parameters(node):
            if spec.shared and node != nodes[0]:
                continue
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            rows.append((
                "all" if spec.shared else node, f"`{spec.name}`", f"`{default}`", spec.unit,
                spec.range_text, "read-only" if spec.read_only else "yes", spec.description,
            ))  # fmt: skip
    header = ("node", "parameter", "default", "unit", "range", "runtime", "meaning")
    return markdown_table(header, rows)


def _text(nodes: Sequence[str]) -> list[str]:
    """One section per node, one line per parameter."""
    lines = []
    for node in nodes:
        lines.append(f"## {node}")
        for spec in node_parameters(node):
            unit = f" [{spec.unit}]" if spec.unit else ""
            facts = ", ".join(f for f in (spec.range_text, "read-only" * spec.read_only) if f)
            lines.append(f"  {spec.name}{unit} = {spec.default!r} ({facts}): {spec.description}")
    return lines
