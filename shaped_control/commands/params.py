"""`shaped-control params`: every node parameter with its unit, default, range and meaning."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from shaped_control.commands._shared.tables import markdown_table
from shaped_control.core.parameters import NODES, node_parameters

DESCRIPTION = "List the parameters of the graph's nodes: unit, default, range, meaning."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``params``."""
    parser.add_argument("node", nargs="?", help="only this node")
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table (README)")


def run(args: argparse.Namespace) -> int:
    """Print the parameters of every node (or of one), as text or a Markdown table."""
    nodes = [args.node] if args.node else list(NODES)
    print("\n".join(_markdown(nodes) if args.markdown else _text(nodes)))
    return 0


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
