"""Markdown tables, built once: a header row, the rule and one row per item."""

from __future__ import annotations

from collections.abc import Iterable, Sequence


def table_row(cells: Iterable[object]) -> str:
    """One Markdown table row: ``| a | b |``."""
    return "| " + " | ".join(str(cell) for cell in cells) + " |"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> list[str]:
    """The lines of a Markdown table of ``header`` and ``rows`` (cells given as text)."""
    return [table_row(header), "|---" * len(header) + "|", *(table_row(row) for row in rows)]
