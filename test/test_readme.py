"""The README says what the code does: its parameter table and commands are the real ones."""

from pathlib import Path

from shaped_control.cli import build_parser, main

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def test_parameter_table_is_the_generated_one(capsys):
    assert main(["params", "--markdown"]) == 0
    table = capsys.readouterr().out.strip()
    assert table in README, (
        "README parameter table is stale: paste `shaped-control params --markdown`"
    )


def test_every_subcommand_is_documented():
    commands = build_parser()._subparsers._group_actions[0].choices
    for name in commands:
        assert f"shaped-control {name}" in README, name


def test_the_two_commands_and_ci_agree():
    assert "./run.sh" in README and "./test.sh" in README
    ci = (Path(__file__).resolve().parents[1] / ".ci" / "run").read_text(encoding="utf-8")
    assert "exec ./test.sh" in ci
