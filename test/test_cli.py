import subprocess
import sys

import pytest

from shaped_control.cli import main


def run_cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["shaper", "zv", "--wn", "-1", "--zeta", "0.05"], "error: --wn=-1.0 is out of range"),
        (["shaper", "zz", "--wn", "10", "--zeta", "0.05"], "error: "),
        (["simulate", "-p", "controller.kp=fast"], "error: controller.kp='fast' is not a number"),
        (["simulate", "-p", "kp=3"], "error: -p 'kp=3' is not of the form node.name=value"),
        (["simulate", "--params-file", "no_such_scenario"], "error: scenario 'no_such_scenario'"),
    ],
)
def test_bad_input_is_one_line_error_not_a_traceback(capsys, argv, message):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert err.startswith(message)
    assert "Traceback" not in err


def test_python_dash_m_and_help():
    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    for command in ("run", "simulate", "shaper", "analyze", "replay", "params"):
        assert command in done.stdout


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--settle-s", "-1"], "error: settle_s=-1.0 is out of range"),
        (["simulate", "-p", "plant.mode=realtime"], "error: mode differs between nodes"),
        (
            ["shaper", "zv", "--wn", "10", "--zeta", "0.05", "--band-tolerance", "2"],
            "error: --band-tolerance=2.0 is out of range",
        ),
    ],
)
def test_more_bad_input(capsys, argv, message):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert err.startswith(message)
