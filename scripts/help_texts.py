"""Write shaped_control/nodes/help_texts.py: each executable's ``--help``, from its module.

Run after a change to an executable's help (its docstring, topics, parameters or
options); test/nodes/test_help_texts.py fails until then. Usage (from the repository's
root, in the environment of scripts/env.sh): ``python scripts/help_texts.py``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "shaped_control" / "nodes" / "help_texts.py"
#: The longest piece of a line of help in one string literal (the file stays within 100).
PIECE = 80

HEADER = '''"""The ``--help`` of each executable, printed by ``nodes.entry`` without importing ROS.

Written by scripts/help_texts.py from each module's own help (do not edit by hand);
test/nodes/test_help_texts.py checks that it is up to date.
"""

HELP = {
'''


def _literal(line: str) -> str:
    """``line`` and its newline as string literals, broken after a space past PIECE."""
    pieces, rest = [], line + "\n"
    while len(rest) > PIECE:
        cut = rest.rfind(" ", PIECE // 2, PIECE) + 1 or PIECE
        pieces.append(rest[:cut])
        rest = rest[cut:]
    pieces.append(rest)
    return "\n".join(f"        {piece!r}" for piece in pieces)


def module_text(helps: dict[str, str]) -> str:
    """The source of help_texts.py for ``helps`` (executable -> its help)."""
    body = []
    for name, text in helps.items():
        lines = "\n".join(_literal(line) for line in text.removesuffix("\n").split("\n"))
        body.append(f"    {name!r}: (\n{lines}\n    ),\n")
    return HEADER + "".join(body) + "}\n"


def main() -> int:
    """Render every help, write the module and format it."""
    from shaped_control.nodes.entry import MODULES, render_help

    TARGET.write_text(module_text({name: render_help(name) for name in MODULES}), "utf-8")
    ruff = Path(sys.executable).with_name("ruff")
    subprocess.run([str(ruff), "format", "--quiet", str(TARGET)], check=True)
    print(f"wrote {TARGET.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
