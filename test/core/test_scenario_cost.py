"""What a run may cost is bounded, and checked before anything is allocated (issue 8)."""

import re
import resource
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

from shaped_control.config import resolve_run
from shaped_control.core.errors import ConfigError
from shaped_control.core.parameters import resolve
from shaped_control.core.scenario import (
    MAX_SHAPER_SAMPLES,
    Scenario,
    build_discrete_shaper,
    build_plant,
    build_trajectory,
)

ROOT = Path(__file__).resolve().parents[2]


def _values(node, control_period_s=0.001, **given):
    shared = {"/**": {"ros__parameters": {"control_period_s": control_period_s}}}
    return resolve({**shared, node: {"ros__parameters": given}})[node]


@pytest.mark.parametrize(
    ("given", "message"),
    [
        ({"wn_rad_s": 1e-6}, r"the zv shaper for wn_rad_s=1e-06 lasts 3\.146e\+06 s, 3145527024 samples"),
        ({"type": "zvdn", "order": 20, "wn_rad_s": 0.5}, r"zvdn shaper .* at most 100000"),
        ({"type": "ei3", "zeta": 0.1, "wn_rad_s": 1e-3}, r"ei3 shaper"),
        ({"control_period_s": 1e-6, "wn_rad_s": 10.0, "type": "zvdd"}, r"samples of control_period_s=1e-06"),
    ],
)  # fmt: skip
def test_a_shaper_too_long_is_refused_before_its_history_is_allocated(given, message):
    values = _values("shaper", **given)
    tracemalloc.start()  # counted in bytes, not timed: numpy reports its arrays here
    try:
        with pytest.raises(ConfigError, match=message) as refused:
            build_discrete_shaper(values)
        _, peak_bytes = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    samples = int(re.search(r"(\d+) samples", str(refused.value)).group(1))
    assert peak_bytes < 8 * samples  # less than one channel of the history it refused


def test_the_longest_shaper_allowed_is_built():
    # ZV at wn = 0.04 rad/s lasts 78.9 s: 78,933 samples at 1 ms, under the bound
    shaper = build_discrete_shaper(_values("shaper", wn_rad_s=0.04))
    assert 70_000 < shaper.length <= MAX_SHAPER_SAMPLES


@pytest.mark.parametrize(
    ("node", "given", "build", "message"),
    [
        ("trajectory", {"wait_s": 3600.0}, build_trajectory, r"the trajectory lasts 3605\.5 s .* 3605500 steps"),
        ("trajectory", {"control_period_s": 1e-6}, build_trajectory, r"8500000 steps of control_period_s=1e-06"),
        ("plant", {"duration_s": 1e6}, build_plant, r"the run may last 1000000000 steps \(plant\.duration_s"),
        ("plant", {"duration_s": 200.0, "substeps": 1000}, build_plant, r"200000000 integration sub-steps"),
    ],
)  # fmt: skip
def test_a_node_refuses_what_would_cost_too_much(node, given, build, message):
    with pytest.raises(ConfigError, match=message):
        build(_values(node, **given))


def test_the_settle_tail_and_the_sub_steps_of_the_whole_run_count():
    tiny = {"/**": {"ros__parameters": {"control_period_s": 2e-5}}}
    scenario = Scenario.from_params(tiny)
    assert scenario.max_steps == scenario.n_steps + 1_500_000  # the settle tail counts
    scenario.check_cost()  # 1.95 million steps: within the bound
    hour = Scenario.from_params({"plant": {"ros__parameters": {"duration_s": 3600.0}}})
    hour.check_cost()  # the long run: an hour at 1 kHz
    with pytest.raises(ConfigError, match=r"the run may last 6000000 steps \(plant\.duration_s"):
        Scenario.from_params({"plant": {"ros__parameters": {"duration_s": 6000.0}}}).check_cost()
    heavy = Scenario.from_params({"plant": {"ros__parameters": {"substeps": 1000}}})
    heavy.check_cost()  # the paper's run with 1000 sub-steps: 39.5 million
    longer = {
        "trajectory": {"ros__parameters": {"hold_s": 100.0}},
        "plant": {"ros__parameters": {"substeps": 1000}},
    }
    with pytest.raises(ConfigError, match=r"integration sub-steps .* plant\.substeps=1000"):
        Scenario.from_params(longer).check_cost()


def test_simulate_refuses_a_tiny_wn_in_one_line_within_a_memory_limit():
    # before: simulate reached 6 GB; now it refuses under a 1 GiB address-space limit
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30))

    done = subprocess.run(
        [sys.executable, "-m", "shaped_control", "simulate", "-p", "shaper.wn_rad_s=1e-6"],
        capture_output=True, text=True, timeout=60, check=False, cwd=ROOT, preexec_fn=limit,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.startswith("error: the zv shaper for wn_rad_s=1e-06")
    assert done.stderr.count("\n") == 1


def test_a_shaper_longer_than_the_wait_is_warned_about(capsys):
    run = resolve_run([], [], {"shaper": {"type": "zvd"}, "trajectory": {"wait_s": 0.6125}})
    assert run.warnings == [
        "the zvd shaper lasts 0.629 s, longer than the wait at the target "
        "(trajectory.wait_s=0.6125 s): the shaped move does not reach the target before the "
        "return starts"
    ]
    assert capsys.readouterr().err == f"warning: {run.warnings[0]}\n"
    resolve_run([], [], {"shaper": {"type": "zvd"}, "trajectory": {"wait_s": 0.6125}})
    assert capsys.readouterr().err == ""  # said once per process
    assert resolve_run().warnings == []
