"""`shaped-control shaper`: the impulses, the table, the realisation and the notes."""

import json

import pytest

from shaped_control.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_shaper_json_gives_the_papers_zv(capsys):
    code, out, _ = run_cli(capsys, "shaper", "ZV", "--wn", "10", "--zeta", "0.05", "--json")
    assert code == 0
    data = json.loads(out)
    assert [round(a, 4) for a in data["amplitudes"]] == [0.5392, 0.4608]
    assert [round(t, 4) for t in data["times"]] == [0.0, 0.3146]


def test_shaper_table_and_discrete(capsys):
    code, out, _ = run_cli(capsys, "shaper", "zvd", "--wn", "10", "--zeta", "0.05", "--dt", "0.001")
    assert code == 0
    assert "0.6291" in out
    assert "insensitivity" in out
    assert "at dt = 0.001 s" in out


def test_shaper_options_that_do_not_apply_are_noted_and_ei_band_uses_its_tolerance(capsys):
    code, out, err = run_cli(capsys, "shaper", "zv", "--wn", "10", "--zeta", "0.05", "--order", "3")
    assert code == 0
    assert "note: --order applies to zvdn only" in err
    code, out, _ = run_cli(
        capsys, "shaper", "ei", "--wn", "10", "--zeta", "0.05", "--tolerance", "0.1"
    )
    assert "insensitivity at V <= 10%" in out
    assert "width 0.000" not in out
    code, out, _ = run_cli(capsys, "shaper", "zvdn", "--wn", "10", "--zeta", "0.05", "--json")
    assert (
        len(json.loads(out)["amplitudes"]) == 4
    )  # order 2 by default (ZVDD), as the node parameter


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["ZV", "--wn", "1e308", "--zeta", "0.05"],
            "--wn=1e+308 is out of range: expected wn_rad_s <= 100000",
        ),
        (["zv", "--wn", "nan", "--zeta", "0.05"], "--wn=nan is not finite"),
        (
            ["zv", "--wn", "10", "--zeta", "1.5"],
            "--zeta=1.5 is out of range: expected zeta <= 0.999",
        ),
        (["zv", "--wn", "1e-300", "--zeta", "0.05", "--dt", "0.001"], "at most 100000"),
    ],
)
def test_table_options_are_checked_by_their_rows_in_one_line(capsys, argv, message):
    code, out, err = run_cli(capsys, "shaper", *argv)
    assert code == 2 and out == "" and message in err and len(err.strip().splitlines()) == 1
