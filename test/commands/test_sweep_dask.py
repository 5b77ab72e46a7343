"""`sweep --scheduler`: a real dask LocalCluster of worker processes gives the rows of -j 1."""

import importlib.util
import json

import pytest

from shaped_control.cli import main
from shaped_control.commands.sweep import compute

from .test_sweep import QUICK, _sweep

pytest.importorskip("distributed")


@pytest.mark.slow  # a cluster of two worker processes starts: seconds on a loaded machine
def test_a_local_cluster_gives_the_rows_of_one_job_bit_for_bit(tmp_path, capsys):
    argv = ["-p", "plant.k1_n_m=1:10:2", "-p", "shaper.type=zv,mzv", *QUICK, "--no-plots"]
    serial = _sweep(tmp_path / "serial", capsys, *argv, "-j", "1")
    argv += ["--batch-rows", "1", "--scheduler", "local:2"]  # four batches over two workers
    code = main(["sweep", *argv, "--out", str(tmp_path / "dask"), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "4 rows in 4 batches on --scheduler local:2" in out.err
    assert "sweep: 4/4 rows (100 %)" in out.err
    clustered = json.loads(out.out)
    assert clustered["arms"] == serial["arms"]  # every float of every row, exactly


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--scheduler", "local:0"], "local:N takes a whole number of workers, 1 to 256"),
        (["--scheduler", "local:two"], "local:N takes a whole number"),
        (["--scheduler", "tcp://a b"], "expected a scheduler's address (tcp://host:8786)"),
        (["--scheduler", "local:2", "-j", "2"], "-j and --scheduler both choose the workers"),
    ],
)
def test_a_bad_scheduler_is_refused_in_one_line(argv, words, tmp_path, capsys):
    code = main(["sweep", "-p", "plant.m1_kg=2:8:3", *argv, "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert words in err
    assert not list(tmp_path.iterdir())


def test_without_distributed_the_scheduler_says_what_to_install(tmp_path, capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name == "distributed" else real(name, *a),
    )
    code = main(
        ["sweep", "-p", "plant.m1_kg=2:8:3", "--scheduler", "local:2", "--out", str(tmp_path)]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "dask's distributed is not installed (pip install dask distributed" in err


def test_a_scheduler_that_does_not_answer_is_refused_before_a_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(compute, "CONNECT_TIMEOUT_S", 1)
    argv = ["sweep", "-p", "plant.m1_kg=2:8:2", *QUICK, "--scheduler", "tcp://127.0.0.1:9"]
    code = main([*argv, "--out", str(tmp_path), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "error: --scheduler tcp://127.0.0.1:9: no scheduler answered" in err
    assert not list(tmp_path.iterdir())
