"""`shaped-control montecarlo`: seeded draws, rows equal runs alone, summaries, refusals."""

import csv
import json

import numpy as np
import pytest

from shaped_control.cli import main
from shaped_control.commands.montecarlo.compute import (
    PARAMETERS,
    draw_plants,
    rank_correlation,
    type_summary,
)
from shaped_control.config import cli_override, resolve_run, scenario_path
from shaped_control.core.metrics import compute_metrics
from shaped_control.core.simulation import simulate

from .test_sweep import QUICK

NOMINAL = [5.0, 0.1, 5.5, 10.0, 0.9, 0.1]


def _study(tmp_path, capsys, *argv):
    code = main(["montecarlo", *QUICK, *argv, "--out", str(tmp_path), "-j", "1", "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out), out.err


def test_a_study_is_seeded_and_each_row_is_its_plant_run_alone(tmp_path, capsys):
    argv = ["--rows", "6", "--shapers", "zv,zvd", "--share", "0.3", "--seed", "5"]
    document, err = _study(tmp_path / "one", capsys, *argv)
    again, _ = _study(tmp_path / "two", capsys, *argv, "--no-plots")
    assert document["types"] == again["types"]  # reproducible: the same draw, the same rows
    assert "montecarlo: 6/6 rows (100 %)" in err
    assert document["study"]["plants"] == 3 and list(document["types"]) == ["zv", "zvd"]
    folder = tmp_path / "one" / next((tmp_path / "one").iterdir()).name
    assert (folder / "cdf.png").stat().st_size > 10_000
    with (folder / "rows.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 6
    base = [str(scenario_path("pid_zv"))]
    for row in rows[::5]:  # the first zv row and the last zvd row, against simulate alone
        plant = [f"plant.{name}={row[name]}" for name in PARAMETERS]
        texts = [QUICK[i + 1] for i in range(0, len(QUICK), 2)]
        texts += [*plant, f"shaper.type={row['shaper']}"]
        scenario = resolve_run(base, [cli_override(t) for t in texts]).scenario
        alone = compute_metrics(simulate(scenario).signals())
        assert float(row["residual_vibration"]) == alone.residual.residual_vibration  # exact
        assert float(row["peak_effort_n"]) == alone.effort.peak
        assert all(0.7 <= float(row[n]) / v < 1.3 for n, v in zip(PARAMETERS, NOMINAL, strict=True))
    quantiles = document["types"]["zvd"]["quantiles"]
    assert quantiles["0.5"] <= quantiles["0.9"] <= quantiles["1"]


def test_the_draw_is_seeded_and_within_the_share():
    plants = draw_plants(NOMINAL, 1000, 0.2, seed=3)
    assert np.array_equal(plants, draw_plants(NOMINAL, 1000, 0.2, seed=3))
    assert not np.array_equal(plants, draw_plants(NOMINAL, 1000, 0.2, seed=4))
    shares = plants / np.array(NOMINAL)
    assert shares.min() >= 0.8 and shares.max() < 1.2
    assert plants.shape == (1000, len(PARAMETERS))


def test_the_drivers_find_the_parameter_that_makes_the_residual():
    rng = np.random.default_rng(1)
    deviations = rng.uniform(-0.2, 0.2, (2000, len(PARAMETERS)))
    residual = np.exp(3.0 * deviations[:, 3]) + 0.01 * rng.normal(size=2000)  # k2 drives it
    found = type_summary(residual, deviations)
    rho = {name: d["rank_correlation"] for name, d in found["drivers"].items()}
    assert rho["k2_n_m"] > 0.95 and max(abs(rho[n]) for n in rho if n != "k2_n_m") < 0.1
    assert found["drivers"]["k2_n_m"]["worst_mean_deviation"] > 0.18  # the worst 1 %: k2 high
    assert found["worst_rows"] == 20
    assert rank_correlation(np.arange(5.0), -(np.arange(5.0) ** 3)) == pytest.approx(-1.0)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--share", "1.0"], "--share 1.0: expected 0 <= S < 1"),
        (["--share", "nan"], "--share nan"),
        (["--shapers", "zv,zvx"], "'zvx' is no shaper type"),
        (["-p", "plant.m1_kg=3"], "-p plant.m1_kg=3: the study draws this parameter"),
        (["--rows", "0"], "--rows"),
        (["-p", "controller.kp=fast"], "controller.kp"),
        (["--scheduler", "local:0"], "local:N takes a whole number"),
    ],
)
def test_a_bad_study_is_refused_in_one_line(argv, words, tmp_path, capsys):
    code = main(["montecarlo", *argv, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert words in err
    assert not list(tmp_path.iterdir())
