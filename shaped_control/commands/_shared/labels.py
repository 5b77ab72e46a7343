"""Short, unambiguous labels of bags: the names of their columns and figures."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

#: Reserved: the name of the comparison figure of ``analyze``.
COMPARISON = "comparison"


def _short_name(parts: Sequence[str]) -> str:
    """The last path parts joined by ``/``, less a ``.mcap`` or ``_bag`` ending."""
    *parents, last = parts
    last = last.removesuffix(".mcap")
    return "/".join([*parents, last.removesuffix("_bag") or last])


def bag_labels(bags: Sequence[str]) -> list[str]:
    """A short, unambiguous name for each bag.

    Its name, with as many parent folders as it takes to tell bags of the same name
    apart; the same bag given again gets ``#2``.
    """
    resolved = [Path(bag).resolve().parts for bag in bags]
    depth = [1] * len(bags)
    while True:
        names = [_short_name(parts[-d:]) for parts, d in zip(resolved, depth, strict=True)]
        grow = [
            i for i, name in enumerate(names)
            if depth[i] < len(resolved[i]) - 1  # parts[0] is the root
            and (name == COMPARISON or any(
                other == name and resolved[j] != resolved[i] for j, other in enumerate(names)
            ))
        ]  # fmt: skip
        if not grow:
            break
        for i in grow:
            depth[i] += 1
    return numbered(names)


def numbered(names: Sequence[str]) -> list[str]:
    """``names``, each repeat suffixed ``#2``, ``#3``, ... (keeps the first as it is)."""
    seen: dict[str, int] = {}
    out = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name} #{seen[name]}")
    return out
