"""`shaped-control recommend` and `shaper --plot`: run folders, params files, one-line errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from shaped_control.cli import main
from shaped_control.config import load_params_file, resolve_run, scenario_path
from shaped_control.core.discrete import discretize
from shaped_control.core.recommend import Band, worst_vibration
from shaped_control.core.shapers import custom_shaper

pytestmark = pytest.mark.slow  # seconds each: designs simulated

PNG = b"\x89PNG\r\n\x1a\n"
#: A quick band: +-10 % at 5 % (about a second to search).
BAND = ["--wn", "10", "--zeta", "0.05", "--wn-band", "0.1"]


def cli(*argv):
    return subprocess.run(
        [sys.executable, "-m", "shaped_control", *argv],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip


@pytest.fixture(scope="module")
def shaper_only(tmp_path_factory):
    """One recommend run writing the shaper section alone, --json."""
    folder = tmp_path_factory.mktemp("recommend")
    written = folder / "shaper.yaml"
    done = cli("recommend", *BAND, "--out", str(folder / "runs"), "--write", str(written), "--json")
    return done, folder, written


def test_recommend_prints_json_and_writes_a_run_folder(shaper_only):
    done, folder, _ = shaper_only
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert data["worst_vibration"] <= data["tolerance"] == 0.05
    assert data["judged"] == "discrete at dt_s=0.001"
    assert [c["type"] for c in data["candidates"]][:3] == ["none", "zv", "zvd"]
    run = folder / "runs"
    (run_folder,) = run.iterdir()
    assert str(run_folder) == data["run_folder"]
    assert (run_folder / "sensitivity.png").read_bytes()[:8] == PNG
    assert json.loads((run_folder / "recommendation.json").read_text()) == {
        k: v for k, v in data.items() if k not in ("run_folder", "written")
    }
    report = (run_folder / "report.md").read_text()
    assert f"recommended: {data['type']}" in report and "sensitivity.png" in report
    assert "[10/10] si" in done.stderr  # progress, type by type


def test_the_written_shaper_section_is_the_recommended_shaper(shaper_only):
    done, _, written = shaper_only
    data = json.loads(done.stdout)
    assert set(load_params_file(written)) == {"shaper"}
    config = resolve_run([written])
    shaper = config.scenario.shaper
    assert list(shaper.amplitudes) == data["amplitudes"]
    assert list(shaper.times_s) == data["times_s"]
    # as the node runs it (1 ms), it keeps V under 5 % over 9..11 rad/s
    band = Band(9.0, 11.0, 0.05, 0.05)
    assert worst_vibration(shaper, band, 1e-3) <= 0.05
    grid = discretize(shaper, 1e-3)
    assert np.all(grid.amplitudes > 0)


@pytest.mark.ros
def test_rcl_reads_the_written_file(shaper_only):
    from shaped_control.nodes.spin import check_ros_arguments

    _, _, written = shaper_only
    check_ros_arguments(["shaper", "--ros-args", "--params-file", str(written)])


@pytest.mark.ros
def test_with_a_scenario_it_writes_the_whole_scenario(tmp_path):
    written = tmp_path / "smc_robust.yaml"
    done = cli(
        "recommend", *BAND, "--zeta-range", "0.03", "0.07", "--params-file", "smc_zvd",
        "--write", str(written), "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "recommended: " in done.stdout and "params file: " in done.stdout
    assert "zeta 0.03..0.07" in done.stdout
    base = resolve_run([scenario_path("smc_zvd")])
    mine = resolve_run([written])
    for node in ("trajectory", "controller", "plant"):
        assert mine.values[node] == base.values[node], node
    assert mine.values["shaper"] != base.values["shaper"]
    assert "# the scenario" in written.read_text()
    from shaped_control.nodes.spin import check_ros_arguments

    check_ros_arguments(["graph", "--ros-args", "--params-file", str(written)])


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--wn", "10", "--zeta", "0.05"], "error: the band needs --wn and --wn-band"),
        (["--wn-range", "12", "8", "--zeta", "0.05"], "error: --wn-range 12 8: HIGH is below"),
        ([*BAND, "--tolerance", "0"], "error: --tolerance=0.0 is out of range"),
        ([*BAND, "--tolerance", "1.5"], "error: --tolerance=1.5 is out of range"),
        ([*BAND, "--dt", "0"], "error: --dt=0.0 is out of range"),
        ([*BAND, "--zeta-range", "0.1", "0.01"], "error: --zeta-range 0.1 0.01: HIGH is below"),
        (["--wn", "10", "--wn-band", "1.2", "--zeta", "0.05"], "error: --wn-band=1.2 is out"),
        ([*BAND, "--wn-range", "8", "12"], "error: --wn-range replaces --wn and --wn-band"),
        ([*BAND, "--params-file", "no_such"], "error: scenario 'no_such'"),
        (["--wn", "10", "--wn-band", "0.9", "--zeta", "0.05", "--tolerance", "0.001"],
         "error: no covered shaper keeps V <= 0.001"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_with_status_2(capsys, tmp_path, argv, message):
    code = main(["recommend", *argv, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.splitlines()[-1].startswith(message), err
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir())  # no run folder for a refused input


def test_recommend_help_explains():
    done = cli("recommend", "--help")
    assert done.returncode == 0
    for words in ("--wn-band", "--zeta-range", "--tolerance", "--write", "--params-file",
                  "Specified-Insensitivity", "--continuous"):  # fmt: skip
        assert words in done.stdout, words


def test_shaper_plot_overlays_the_types(tmp_path):
    figure = tmp_path / "overlay.png"
    done = cli(
        "shaper", "zvd", "--wn", "10", "--zeta", "0.05", "--plot", str(figure),
        "--types", "zv,ei,si", "--si-width", "0.5",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert figure.read_bytes()[:8] == PNG
    assert f"plot: {figure}" in done.stdout
    assert "ZVD shaper" in done.stdout


def test_shaper_plot_without_a_type_and_its_errors(capsys, tmp_path):
    figure = tmp_path / "types"
    done = cli("shaper", "--wn", "10", "--zeta", "0.05", "--plot", str(figure), "--types", "zv,mzv")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "types.png").read_bytes()[:8] == PNG
    for argv, message in [
        (["--types", "zv,zz", "--plot", str(figure)], "error: --types 'zv,zz': zz is not"),
        (["--types", "zv"], "error: give a shaper type, or --plot FILE with --types"),
        (["--plot", str(figure)], "error: give a shaper type, or --plot FILE with --types"),
    ]:
        code = main(["shaper", "--wn", "10", "--zeta", "0.05", *argv])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith(message), err
    code = main(["shaper", "zv", "--wn", "10", "--zeta", "0.05", "--types", "zvd"])
    assert code == 2 and capsys.readouterr().err.startswith("error: --types needs --plot")


def test_shaper_designs_si_from_the_command_line(capsys):
    done = cli("shaper", "si", "--wn", "10", "--zeta", "0.05", "--si-width", "0.6", "--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    band = Band(7.0, 13.0, 0.05, 0.05)
    shaper = custom_shaper(data["amplitudes"], data["times"])
    assert worst_vibration(shaper, band) <= 0.05
    assert main(["shaper", "si", "--wn", "10", "--zeta", "0.05", "--si-width", "3"]) == 2
    assert "--si-width=3.0 is out of range" in capsys.readouterr().err
