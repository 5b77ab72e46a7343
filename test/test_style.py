"""House rules the linter cannot state: no function in shaped_control/ is longer than 60 lines.

ruff's PLR0912/PLR0915 count branches and statements; this counts lines, decorators and
docstring included.
"""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "shaped_control"
MAX_LINES = 60


def _long_functions(path: Path, root: Path) -> list[str]:
    """``file:function (N lines)`` for every function of ``path`` over MAX_LINES."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
            lines = node.end_lineno - first + 1
            if lines > MAX_LINES:
                found.append(f"{path.relative_to(root).as_posix()}:{node.name} ({lines} lines)")
    return found


def test_no_function_is_longer_than_60_lines():
    found = [f for p in sorted(PACKAGE.rglob("*.py")) for f in _long_functions(p, PACKAGE)]
    assert found == []


def test_the_length_check_sees_a_long_function(tmp_path):
    fake = tmp_path / "m.py"
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_LINES))
    fake.write_text(f"def short():\n    return 1\n\n\n@staticmethod\ndef long():\n{body}")
    assert _long_functions(fake, tmp_path) == [f"m.py:long ({MAX_LINES + 2} lines)"]
