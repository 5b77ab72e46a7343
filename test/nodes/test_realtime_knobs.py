"""The realtime knobs: parsing, the refusal message, and the knob applied where permitted."""

from __future__ import annotations

import errno
import gc
import os
import subprocess
import sys
import time

import pytest

from shaped_control.core.errors import ConfigError
from shaped_control.nodes import realtime_knobs
from shaped_control.nodes.realtime_knobs import Knobs, LoopGc, apply, parse_cpus, parse_sched


def test_sched_is_a_policy_and_a_priority_in_range():
    assert parse_sched("fifo:10") == ("fifo", 10)
    assert parse_sched("rr:1") == ("rr", 1)
    assert parse_sched("other") == ("other", 0)
    high = os.sched_get_priority_max(os.SCHED_FIFO)
    for text, says in [
        ("fifo", "needs a priority: expected fifo:N with N from 1 to"),
        ("fifo:x", "needs a priority"),
        (f"fifo:{high + 1}", f"N from 1 to {high}"),
        ("deadline:3", "is not a policy here: expected fifo:N, rr:N or other"),
        ("other:2", "takes no priority"),
    ]:
        with pytest.raises(ConfigError, match=says):
            parse_sched(text)


def test_cpu_affinity_is_a_list_of_this_machines_cpus():
    assert parse_cpus("0") == {0}
    assert parse_cpus("0-0,0") == {0}
    with pytest.raises(ConfigError, match="is not a CPU list: expected numbers such as 0,1"):
        parse_cpus("zero")
    with pytest.raises(
        ConfigError, match=f"out of range: this machine has CPUs 0 to {os.cpu_count() - 1}"
    ):
        parse_cpus(str(os.cpu_count()))


def test_cpu_affinity_is_applied_where_permitted():
    before = os.sched_getaffinity(0)
    try:
        apply(Knobs(cpus=frozenset({0})))
        assert os.sched_getaffinity(0) == {0}
    finally:
        apply(Knobs(cpus=frozenset(before)))  # every thread, as apply set them


def _refuse(*_: object) -> None:
    raise PermissionError(errno.EPERM, "Operation not permitted")


def test_a_refused_policy_says_how_to_allow_it_and_goes_on(monkeypatch, capsys):
    monkeypatch.setattr(os, "sched_setscheduler", _refuse)
    apply(Knobs(policy="fifo", priority=10))
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert err.startswith("warning: --sched=fifo:10 refused (Operation not permitted): allow it")
    assert "ulimit -r" in err and "rtprio" in err and "CAP_SYS_NICE" in err
    assert err.endswith("going on without it")


def test_strict_makes_a_refusal_an_error(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", _refuse)
    with pytest.raises(ConfigError, match=r"--sched=fifo:10 refused .*\(--realtime-strict\)"):
        apply(Knobs(policy="fifo", priority=10, strict=True))


def test_fifo_is_set_where_the_platform_allows_it_on_every_thread():
    # in a process of its own: a real-time policy must not leak into the test process;
    # a thread started before the knob (as ROS starts its DDS threads) gets it too
    code = (
        "import os, threading\n"
        "from shaped_control.nodes.realtime_knobs import Knobs, apply\n"
        "stop = threading.Event()\n"
        "thread = threading.Thread(target=stop.wait)\n"
        "thread.start()\n"
        "apply(Knobs(policy='fifo', priority=1))\n"
        "tids = (0, thread.native_id)\n"
        "print(all(os.sched_getscheduler(t) == os.SCHED_FIFO for t in tids))\n"
        "stop.set()\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    if done.stdout.strip() == "True":
        assert done.stderr == ""
    else:  # refused here: the one-line warning, and the run went on
        assert done.stdout.strip() == "False"
        assert done.stderr.startswith("warning: --sched=fifo:1 refused"), done.stderr


def test_the_gc_is_kept_off_the_loop_and_given_back(monkeypatch):
    assert gc.isenabled()
    loop = LoopGc(enabled=True)
    loop.start()
    try:
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        monkeypatch.setattr(realtime_knobs, "GC_YOUNG_PERIOD_S", 0.0)
        before = gc.get_stats()[1]["collections"]
        loop.tick()
        assert gc.get_stats()[1]["collections"] == before + 1  # the young generations
    finally:
        loop.stop()
    assert gc.isenabled() and gc.get_freeze_count() == 0
    idle = LoopGc(enabled=False)
    idle.start()
    assert gc.isenabled() and gc.get_freeze_count() == 0


@pytest.mark.ros
@pytest.mark.parametrize("name", ["graph", "controller"])
def test_the_executables_refuse_a_bad_knob_in_one_line(capfd, name):
    if name == "graph":
        from shaped_control.nodes.graph import main
    else:
        from shaped_control.nodes.controller import main
    assert main([name, "--cpu-affinity", "x", "--ros-args"]) == 2
    lines = capfd.readouterr().err.strip().splitlines()
    assert lines == [
        "error: --cpu-affinity='x' is not a CPU list: expected numbers such as 0,1 or 0-3"
    ]


@pytest.mark.ros
def test_the_controller_runs_on_the_cpu_it_was_given():
    from pathlib import Path

    bin_dir = Path(sys.executable).parent
    process = subprocess.Popen(
        [str(bin_dir / "controller"), "--cpu-affinity", "0", "--gc-off-loop", "--ros-args"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        for _ in range(600):  # until the knob is applied (start-up takes a few seconds)
            if os.sched_getaffinity(process.pid) == {0} or process.poll() is not None:
                break
            time.sleep(0.05)
        threads = [int(t) for t in os.listdir(f"/proc/{process.pid}/task")]
        assert len(threads) > 1  # the DDS threads, started before the knob: pinned too
        assert all(os.sched_getaffinity(t) == {0} for t in threads)
    finally:
        process.terminate()
        _, err = process.communicate(timeout=30)
    assert "error" not in err and "warning" not in err, err
