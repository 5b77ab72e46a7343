"""`shaped-control params`: every node of the graph, the recorder included (issue 22, sec. 3)."""

from shaped_control.cli import main
from shaped_control.core.parameters import RECORDER_PARAMETERS


def test_params_recorder_lists_the_recorders_parameters(capsys):
    # before: "node='recorder' is not a node of the graph", while the README documents them
    assert main(["params", "recorder"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("## recorder\n")
    for name in RECORDER_PARAMETERS:
        assert f"\n  {name} = " in out, name
    assert "read-only" in out


def test_params_recorder_markdown_is_a_table_of_its_rows(capsys):
    assert main(["params", "recorder", "--markdown"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| recorder")]
    assert [row.split("`")[1] for row in rows] == list(RECORDER_PARAMETERS)


def test_params_without_a_node_lists_the_recorder_too(capsys):
    assert main(["params"]) == 0
    out = capsys.readouterr().out
    assert "## controller" in out and "## recorder" in out


def test_an_unknown_node_names_the_recorder_among_the_expected(capsys):
    assert main(["params", "nonode"]) == 2
    err = capsys.readouterr().err
    assert "node='nonode' is not a node of the graph" in err and "recorder" in err
    assert err.count("\n") == 1
