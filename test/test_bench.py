"""bench/run at its tiny size: every comparison runs, and the output says what it measured.

Not a timed test: it checks that the harness, each comparison and its references still
run and report (medians, ratios, load, the figure), so that the benchmarks cannot rot.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench.cli import ISSUE_TARGETS, issue_targets, targets_text
from bench.harness import Comparison, Outcome
from bench.realtime import COMPOSED_KNOBS

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench" / "run"


@pytest.mark.ros
@pytest.mark.slow
def test_the_bench_runs_every_comparison_at_a_tiny_size(tmp_path):
    done = subprocess.run(
        [sys.executable, str(BENCH), "--size", "tiny", "--rounds", "2", "--json", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout)
    assert result == json.loads((tmp_path / "bench.json").read_text())
    assert (tmp_path / "ratios.png").stat().st_size > 10_000
    names = [c["name"] for c in result["comparisons"]]
    for expected in ("offline simulate_batch, batch 1", "offline simulate_batch, batch 10",
                     "recorder's BagWriter on real CDR", "lockstep graph, composed",
                     "lockstep graph, composed, recorded"):  # fmt: skip
        assert expected in names
    assert any(name.startswith("analyze a ") for name in names)
    for comparison in result["comparisons"]:
        assert len(comparison["rounds"]) == 2 and len(comparison["load_1min"]) == 2
        for who, value in comparison["median"].items():
            assert value > 0, (comparison["name"], who)
        for reference, ratio in comparison["ratio"].items():
            ours, theirs = comparison["median"]["ours"], comparison["median"][reference]
            expected = ours / theirs if comparison["higher_is_better"] else theirs / ours
            assert ratio == pytest.approx(expected)
    recorded = next(
        c for c in result["comparisons"] if c["name"] == "lockstep graph, composed, recorded"
    )
    for who in ("ours", "floor + mcap", "ring + raw mcap subscriber"):  # every step, every topic
        assert recorded["median_extras"][who]["recorded_min_per_topic"] == 200
    composed = next(c for c in result["comparisons"] if c["name"] == "lockstep graph, composed")
    assert next(iter(composed["ratio"])) == "floor" and composed["target"] == ">= 0.7 x floor"
    assert next(iter(recorded["ratio"])) == "floor + mcap" and recorded["target_value"] == 5000.0
    analysis = next(c for c in result["comparisons"] if c["name"].startswith("analyze a "))
    assert (
        analysis["median_extras"]["ours"]["samples"]
        == analysis["median_extras"]["rosbags read + decode"]["samples"]
    )
    served = next(c for c in result["comparisons"] if c["name"].startswith("realtime, separate"))
    for value in served["median"].values():  # a share of the periods at 100 Hz
        assert 0.0 < value <= 1.0
    assert served["worst"]["ours"] <= served["median"]["ours"]
    assert served["limits"] == {"lateness_p99_us": 5000.0}  # half the period at 100 Hz
    for extras in served["median_extras"].values():  # ours and the bare ring, the same run
        assert (
            0 < extras["lateness_p50_us"] <= extras["lateness_p99_us"] <= extras["lateness_max_us"]
        )
    dask = next(c for c in result["comparisons"] if c["name"].startswith("Monte Carlo on Dask"))
    assert dask["checks"]["ratio"]["what"] == "ratio vs local:1" and dask["target_ratio"] == 1.6
    for who, workers in (("ours", 2), ("local:1", 1)):  # the same rows on each side
        extras = dask["median_extras"][who]
        assert extras["workers"] == workers and extras["rows"] == 3000
        assert extras["cluster_start_s"] > 0 and extras["warm_up_s"] > 0
        assert extras["workers_for_1e8_rows_hour"] >= 1e8 / 3600 / extras["rows_per_s_per_worker"]
    assert result["machine"]["cpus"] >= 1 and "cpu_model" in result["machine"]
    assert [t["target"] for t in result["issue_targets"]] == [t[0] for t in ISSUE_TARGETS]
    knobbed = {c["name"]: c for c in result["comparisons"] if "--sched fifo:50" in c["name"]}
    assert sorted(knobbed) == [  # the knobs against none, separate and composed
        f"realtime, composed, {' '.join(COMPOSED_KNOBS)}, 100 Hz",
        "realtime, separate processes, --sched fifo:50 --gc-off-loop, 100 Hz",
    ]
    assert sorted(list(c["median"]) for c in knobbed.values()) == [
        ["ours", "ours composed, no knobs"],
        ["ours", "ours, no knobs"],
    ]
    assert "offline simulate_batch, batch 1" in done.stderr  # progress on stderr


def test_bad_arguments_are_refused_in_one_line(tmp_path):
    done = subprocess.run(
        [sys.executable, str(BENCH), "--rounds", "0", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip() == "error: --rounds=0 is out of range: expected at least 1"
    helped = subprocess.run(
        [sys.executable, str(BENCH), "--help"], capture_output=True, text=True, check=True
    )
    assert "side by side" in helped.stdout and "--size" in helped.stdout


def test_a_worst_round_target_and_a_limit_on_an_extra_decide_met():
    comparison = Comparison(
        name="realtime", unit="share", ours=lambda: 1.0, references={"ring": lambda: 1.0},
        target_ratio=0.0, target_value=0.99, target_worst=True, limits={"late_us": 500.0},
    )  # fmt: skip
    outcome = Outcome(comparison)
    outcome.rounds = [{"ours": 1.0, "ring": 1.0}, {"ours": 0.995, "ring": 0.98}]
    outcome.extras = [{"ours": {"late_us": 100.0}}, {"ours": {"late_us": 400.0}}]
    assert outcome.worst("ours") == 0.995 and outcome.worst("ring") == 0.98 and outcome.met
    assert outcome.to_dict()["worst"] == {"ours": 0.995, "ring": 0.98}
    outcome.extras[1]["ours"]["late_us"] = 600.0  # one round's p99 beyond the limit
    assert not outcome.met
    outcome.extras[1]["ours"]["late_us"] = 100.0
    outcome.rounds.append({"ours": 0.98, "ring": 1.0})  # the median holds, the worst does not
    assert not outcome.met


def test_a_value_target_is_a_least_rate_or_a_most_cost_and_no_target_is_none():
    def outcome(higher: bool, **target) -> Outcome:
        comparison = Comparison(name="x", unit="MB" if not higher else "steps/s",
                                ours=lambda: 1.0, references={"ref": lambda: 1.0},
                                higher_is_better=higher, **target)  # fmt: skip
        found = Outcome(comparison)
        found.rounds = [{"ours": 200.0, "ref": 400.0}, {"ours": 250.0, "ref": 400.0}]
        found.extras = [{"ours": {"peak_mb": 280.0}}, {"ours": {"peak_mb": 310.0}}]
        return found

    assert outcome(False).met is None and outcome(False).to_dict()["checks"] == {}
    assert outcome(False, target_value=300.0).met  # a cost: at most
    assert not outcome(True, target_value=300.0).met  # a rate: at least
    assert outcome(True, target_value=200.0, target_worst=True).met
    limited = outcome(False, target_ratio=1.5, limits={"peak_mb": 300.0})
    checks = limited.to_dict()["checks"]
    assert checks["ratio"] == {"what": "ratio vs ref", "want": 1.5, "got": pytest.approx(400 / 225),
                               "at_least": True, "met": True}  # fmt: skip
    assert checks["peak_mb"]["got"] == 310.0 and not checks["peak_mb"]["met"]
    assert not limited.met  # one round's peak beyond the limit
    assert limited.to_dict()["round_extras"][1]["ours"]["peak_mb"] == 310.0


def _graph(first_reference: str, ratio: float) -> dict:
    """A ``lockstep graph, composed`` comparison as bench.json holds it."""
    check = {"what": f"ratio vs {first_reference}", "want": 0.7, "got": ratio, "at_least": True,
             "met": ratio >= 0.7}  # fmt: skip
    return {"name": "lockstep graph, composed", "checks": {"ratio": check}}


def test_issue_targets_are_decided_by_the_last_comparison_with_the_check():
    rows = issue_targets([_graph("floor", 0.4), _graph("bare rclpy ring", 1.9)])
    graph = next(row for row in rows if row["target"] == "graph >= 0.7 x floor")
    assert graph["met"] is False and graph["got"] == 0.4  # not the older reference's 1.9
    rows = issue_targets([_graph("floor", 0.4), _graph("floor", 0.8)])
    assert next(row for row in rows if row["comparison"] == "lockstep graph, composed")["met"]
    unmeasured = [row for row in rows if row["met"] is None]
    assert len(unmeasured) == len(ISSUE_TARGETS) - 1
    text = targets_text(rows)
    assert "graph >= 0.7 x floor: met: ratio vs floor 0.8 (>= 0.7)" in text
    assert "Dask: local:2 >= 1.6 x local:1 (2 idle cores): not measured in this run " \
           "(bench/run --only dask)" in text  # fmt: skip


def test_bad_dask_rows_are_refused_in_one_line(tmp_path):
    done = subprocess.run(
        [sys.executable, str(BENCH), "--only", "dask", "--dask-rows", "10", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip() == "error: --dask-rows=10 is out of range: expected 300 to 10000000"


def test_a_bad_rate_is_refused_in_one_line(tmp_path):
    done = subprocess.run(
        [sys.executable, str(BENCH), "--only", "realtime", "--rates", "1000", "0", "--out",
         str(tmp_path)],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip() == "error: --rates=0 is out of range: expected 10 to 5000 Hz"


def test_the_realtime_profile_puts_each_lost_period_down_to_its_cause(tmp_path):
    from bench.realtime_profile import analyse

    period = 1_000_000
    slots = [0, 1, 2, 5, 6, 9, 10, 13, 14, 15]  # gaps: a collection, the run queue, neither
    waits = {9: 700_000, 10: 700_000, 13: 700_000, 14: 700_000, 15: 700_000}  # since 9
    ticks = [
        (s * period, s * period + 50_000, s * period, s - last, waits.get(s, 0))
        for last, s in zip([-1, *slots], slots, strict=False)
    ]  # each tick integrates the periods since the last
    efforts = [(s * period + 100_000, s * period) for s in slots if s != 14]  # 14: unanswered
    arrivals = [(s * period + 200_000, s * period) for s in slots if s not in (14, 15)]
    plant = {"ticks": ticks, "calls": [], "efforts": [], "gcs": [(3 * period, 4 * period)]}
    controller = {"ticks": [], "calls": [], "efforts": efforts, "gcs": []}
    counter = {"window": [0, 16 * period], "arrivals": arrivals}
    for name, trace in (("plant", plant), ("controller", controller), ("counter", counter)):
        (tmp_path / f"{name}.json").write_text(json.dumps(trace))
    profile = analyse(tmp_path, composed=False, rate_hz=1000.0)
    assert profile["expected"] == 16 and profile["served"] == 8 / 16
    assert profile["lost_by_cause"] == {
        "gc in the plant process": 2,
        "run queue (the CPU went to another process)": 2,
        "timer late, none of these (its thread or DDS's waited)": 2,
        "plant: none of the above (the window's edges)": 0,
        "controller: a state with no effort": 1,
        "on the way to the counter": 1,
    }
