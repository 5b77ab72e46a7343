"""The realtime knobs of the loop nodes and the graph: scheduling, CPU affinity, the GC.

``--sched fifo:N`` (or ``rr:N``) asks the kernel for a real-time scheduling policy at
priority N, ``--cpu-affinity 0,1`` pins the process to those CPUs (both for every thread
of the process, the DDS and executor threads ROS started included), and ``--gc-off-loop``
freezes what start-up allocated (``gc.freeze``) and turns the automatic collector off
while the loop runs, collecting the young generations at most once per
GC_YOUNG_PERIOD_S, and everything once per GC_FULL_PERIOD_S, at a point the caller
chooses off the critical path (between callbacks). The platform may refuse a knob (an
unprivileged user asking for SCHED_FIFO gets EPERM): the refusal is one line on stderr
saying how to allow it, and the run goes on without it, unless ``--realtime-strict``
asked for every knob, when it is a ConfigError (exit 2). No ROS here: plain ``os`` and
``gc``.
"""

from __future__ import annotations

import argparse
import errno
import gc
import os
import sys
import time
from collections.abc import Callable
from contextlib import suppress
from dataclasses import dataclass

from shaped_control.core.errors import ConfigError

#: The policies ``--sched`` names, and what ``os`` calls them.
POLICIES = {"fifo": "SCHED_FIFO", "rr": "SCHED_RR", "other": "SCHED_OTHER"}
#: Wall time (s) between two collections of the young generations while the loop runs.
GC_YOUNG_PERIOD_S = 1.0
#: Wall time (s) between two full collections while the loop runs.
GC_FULL_PERIOD_S = 60.0
#: How an unprivileged user gets a real-time priority, for the refusal's message.
RTPRIO_HINT = (
    "allow it with `ulimit -r N` (raised by root), an 'rtprio' line in "
    "/etc/security/limits.conf, or CAP_SYS_NICE (setcap cap_sys_nice+ep on the python binary)"
)


@dataclass(frozen=True)
class Knobs:
    """What the command line asked for; the defaults change nothing."""

    policy: str | None = None  # a key of POLICIES
    priority: int = 0
    cpus: frozenset[int] | None = None
    gc_off_loop: bool = False
    strict: bool = False


def parse_sched(text: str) -> tuple[str, int]:
    """``fifo:N``, ``rr:N`` or ``other`` into (policy, priority); ConfigError otherwise."""
    name, _, level = text.partition(":")
    if name not in POLICIES or not hasattr(os, POLICIES[name]):
        raise ConfigError(f"--sched={text!r} is not a policy here: expected fifo:N, rr:N or other")
    if name == "other":
        if level:
            raise ConfigError(f"--sched={text!r} takes no priority: SCHED_OTHER has none")
        return name, 0
    policy = getattr(os, POLICIES[name])
    low, high = os.sched_get_priority_min(policy), os.sched_get_priority_max(policy)
    try:
        priority = int(level)
    except ValueError:
        priority = None
    if priority is None or not low <= priority <= high:
        raise ConfigError(
            f"--sched={text!r} needs a priority: expected {name}:N with N from {low} to {high}"
        )
    return name, priority


def parse_cpus(text: str) -> frozenset[int]:
    """``0,1`` or ``0-3,6`` into a set of CPU numbers this machine has; ConfigError otherwise."""
    cpus: set[int] = set()
    try:
        for part in text.split(","):
            first, _, last = part.partition("-")
            cpus.update(range(int(first), int(last or first) + 1))
    except ValueError:
        raise ConfigError(
            f"--cpu-affinity={text!r} is not a CPU list: expected numbers such as 0,1 or 0-3"
        ) from None
    count = os.cpu_count() or 1
    if not cpus or min(cpus) < 0 or max(cpus) >= count:
        raise ConfigError(
            f"--cpu-affinity={text!r} is out of range: this machine has CPUs 0 to {count - 1}"
        )
    return frozenset(cpus)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The knobs' options, for an executable's parser."""
    group = parser.add_argument_group("realtime knobs (see the performance page)")
    group.add_argument(
        "--sched", metavar="POLICY", help="scheduling policy: fifo:N or rr:N (real-time, "
        "priority N, needs the right to it) or other; refused: a warning, the run goes on"
    )  # fmt: skip
    group.add_argument(
        "--cpu-affinity", metavar="CPUS", help="run on these CPUs only, e.g. 0 or 0,1 or 0-3"
    )
    group.add_argument(
        "--gc-off-loop", action="store_true", help="freeze the start-up heap and keep "
        "Python's garbage collector out of the callbacks (collections between them instead)"
    )  # fmt: skip
    group.add_argument(
        "--realtime-strict", action="store_true",
        help="a knob the platform refuses is an error (exit 2) instead of a warning",
    )  # fmt: skip


def from_options(options: argparse.Namespace) -> Knobs:
    """The knobs of parsed options (``add_arguments``); ConfigError for a bad value."""
    policy, priority = (None, 0) if options.sched is None else parse_sched(options.sched)
    cpus = None if options.cpu_affinity is None else parse_cpus(options.cpu_affinity)
    return Knobs(policy, priority, cpus, options.gc_off_loop, options.realtime_strict)


def _refused(knobs: Knobs, text: str) -> None:
    if knobs.strict:
        raise ConfigError(f"{text} (--realtime-strict)")
    print(f"warning: {text}; going on without it", file=sys.stderr, flush=True)


def _on_every_thread(set_one: Callable[[int], None]) -> None:
    """``set_one(tid)`` for each thread of the process (Linux; elsewhere the calling one).

    A thread that ended meanwhile is skipped; any other OSError is raised.
    """
    try:
        threads = sorted(int(tid) for tid in os.listdir("/proc/self/task"))
    except OSError:
        threads = [0]
    for tid in threads:
        with suppress(ProcessLookupError):
            set_one(tid)


def apply(knobs: Knobs) -> None:
    """Set the policy and affinity of every thread of the process; a refusal is reported.

    Linux keeps both per thread, and the threads that ROS started before this call (the
    DDS receivers, the executor's timers) would keep the defaults: those threads wake
    the loop, so each thread there now is set, and threads started later inherit it.
    """
    if knobs.cpus is not None:
        cpus = knobs.cpus
        try:
            _on_every_thread(lambda tid: os.sched_setaffinity(tid, cpus))
        except OSError as error:
            listed = ",".join(map(str, sorted(cpus)))
            _refused(knobs, f"--cpu-affinity={listed} refused: {error.strerror}")
    if knobs.policy is None:
        return
    policy, param = getattr(os, POLICIES[knobs.policy]), os.sched_param(knobs.priority)
    try:
        _on_every_thread(lambda tid: os.sched_setscheduler(tid, policy, param))
    except OSError as error:
        asked = f"--sched={knobs.policy}:{knobs.priority}"
        hint = f": {RTPRIO_HINT}" if error.errno == errno.EPERM else ""
        _refused(knobs, f"{asked} refused ({error.strerror}){hint}")


class LoopGc:
    """The garbage collector kept off the loop.

    ``start`` after start-up, ``tick`` between callbacks, ``stop`` at the end; disabled,
    every call does nothing.
    """

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self._young = self._full = 0.0
        self._was_enabled = gc.isenabled()

    def start(self) -> None:
        """Collect and freeze what start-up made, then stop automatic collections."""
        if not self.enabled:
            return
        gc.collect()
        gc.freeze()
        gc.disable()
        self._young = self._full = time.monotonic()

    def tick(self) -> None:
        """Between callbacks: collect the young generations, or all of them, when due."""
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._full >= GC_FULL_PERIOD_S:
            gc.collect()
            self._full = self._young = now
        elif now - self._young >= GC_YOUNG_PERIOD_S:
            gc.collect(1)
            self._young = now

    def stop(self) -> None:
        """Give the collector back as it was."""
        if self.enabled:
            gc.unfreeze()
            if self._was_enabled:
                gc.enable()
