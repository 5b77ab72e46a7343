"""The README and docs/ say what the code does: the parameter table and commands are real."""

from pathlib import Path

from shaped_control.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
PARAMETERS = (ROOT / "docs" / "parameters.md").read_text(encoding="utf-8")
COMMANDS = (ROOT / "docs" / "commands.md").read_text(encoding="utf-8")


def test_parameter_table_is_the_generated_one(capsys):
    assert main(["params", "--markdown"]) == 0
    table = capsys.readouterr().out.strip()
    assert table in PARAMETERS, (
        "docs/parameters.md's table is stale: run `python scripts/update_readme_params.py`"
    )


def test_every_subcommand_is_documented():
    commands = build_parser()._subparsers._group_actions[0].choices
    for name in commands:
        assert f"shaped-control {name}" in COMMANDS, name


def test_the_two_commands_and_ci_agree():
    assert "./run.sh" in README and "./test.sh" in README
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "exec ./test.sh" in ci
