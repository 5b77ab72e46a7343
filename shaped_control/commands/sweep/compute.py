"""Running a sweep: rows checked and grouped into batches, batches run in worker processes.

The worker is ``run_batch(base_files, rows, settle_s)``: a plain, picklable module-level
function of plain data (paths and ``-p`` texts in, a list of dicts of numbers and strings
out) that imports its dependencies when called, so that any engine can drive it:

    records = run_batch(files, rows)                              # in this process
    with worker_pool(4) as pool:                                  # what `sweep -j 4` does
        records = pool.submit(run_batch, files, rows).result()
    records = dask.delayed(run_batch)(files, rows).compute()      # Dask
    records = ray.get(ray.remote(run_batch).remote(files, rows))  # Ray

``run_batches`` takes any ``concurrent.futures.Executor`` and collects the records with
progress; ``batch_executor`` gives the one the options ask for: here, ``-j`` worker
processes, or a ``dask.distributed`` cluster (``--scheduler ADDRESS``, or ``local:N`` for
N worker processes started for the run). The worker needs the params files at the same
paths and this package installed wherever it runs.

A batch must be simulable in one vectorised loop (one control period, one number of
plant sub-steps, one kind of controller); ``plan`` groups a sweep's rows that way.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import math
import os
import re
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

from shaped_control.core.errors import ConfigError, require_range

#: ``--scheduler local:N``: a LocalCluster of N worker processes started for the run.
LOCAL_CLUSTER = "local:"
#: Most workers of a local cluster.
MAX_LOCAL_WORKERS = 256
#: A scheduler's address: ``[tcp://]host:port`` (or another Dask protocol).
_ADDRESS = re.compile(r"(?:[a-z]+://)?[^\s:/]+(?::[0-9]+)?")
#: Seconds to wait for a scheduler before giving up.
CONNECT_TIMEOUT_S = 30

#: Most rows per batch: one batch steps its rows together (a wider batch amortises the
#: per-step overhead, a narrower one balances the workers and shows progress sooner; the
#: metrics are reduced as it runs, so a batch holds a chunk of steps, not its runs' traces).
MAX_BATCH_ROWS = 16


def run_batch(
    base_files: Sequence[str], rows: Sequence[Sequence[str]], settle_s: float = 0.0
) -> list[dict[str, Any]]:
    """Simulate ``rows`` (each a list of ``-p`` texts on top of ``base_files``) in one batch.

    Each row's twin (the same with ``shaper.type=none``) runs in the same batch, measured
    in the residual window it shares with the row (once for rows that share both). The
    batch reduces its metrics as it runs (``simulate_metrics``): no trace is kept, so a
    row's memory does not grow with its steps. Returns one record per row, in order: the
    value of each swept parameter as the table resolved it, then ``core.sweep.row_record``.
    Every row must resolve (``plan`` checks them) and share one period, sub-steps and
    controller kind.
    """
    from shaped_control.config import cli_override, resolve_run  # noqa: PLC0415 (the worker imports numpy here)
    from shaped_control.core.sweep import pair_metrics, row_record, twin_row  # noqa: PLC0415 (the worker imports numpy here)

    configs: dict[tuple[str, ...], Any] = {}  # row -> its RunConfig, twins included
    for row in rows:
        for needed in (tuple(row), twin_row(tuple(row))):
            if needed not in configs:
                configs[needed] = resolve_run(base_files, [cli_override(t) for t in needed])
    at = {row: index for index, row in enumerate(configs)}
    pairs = [(at[tuple(row)], at[twin_row(tuple(row))]) for row in rows]
    measured = pair_metrics([config.scenario for config in configs.values()], pairs, settle_s)
    records = []
    for row, (own, unshaped) in zip(rows, measured, strict=True):
        config = configs[tuple(row)]
        swept = {text.partition("=")[0]: resolved_value(config.values, text) for text in row}
        records.append({**swept, **row_record(config.scenario, own, unshaped)})
    return records


def resolved_value(values: dict[str, dict[str, Any]], text: str) -> Any:
    """The value that ``-p`` text ``node.name=value`` resolved to (a shared name: the plant's)."""
    key = text.partition("=")[0]
    node, _, name = key.rpartition(".")
    value = values[node if node in values else "plant"][name]
    return list(value) if isinstance(value, tuple) else value


@dataclass(frozen=True)
class Batch:
    """Rows of one arm of a sweep that run together; ``index`` says where each row goes."""

    arm: str
    base_files: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    index: tuple[int, ...]  # each row's position in its arm


def plan(
    arm: str,
    base_files: Sequence[str],
    rows: Sequence[tuple[str, ...]],
    batch_rows: int,
    progress: Callable[[int, int], None] | None = None,
) -> list[Batch]:
    """Check every row (and its twin) with the table as ``simulate -p`` would, then batch.

    A row that does not resolve raises ConfigError naming the row; rows are grouped by
    what a batch needs equal, in order, then cut into batches of ``batch_rows``.
    """
    from shaped_control.config import cli_override, resolve_run  # noqa: PLC0415 (the worker imports numpy here)
    from shaped_control.core.sweep import batch_key, twin_row  # noqa: PLC0415 (the worker imports numpy here)

    groups: dict[tuple[int, int, str], list[int]] = {}
    for i, row in enumerate(rows):
        try:
            scenario = resolve_run(base_files, [cli_override(t) for t in row]).scenario
            resolve_run(base_files, [cli_override(t) for t in twin_row(row)])
        except ConfigError as error:
            raise ConfigError(
                f"{arm} row {i + 1} of {len(rows)} ({', '.join(row) or 'no override'}): {error}"
            ) from None
        groups.setdefault(batch_key(scenario), []).append(i)
        if progress is not None:
            progress(i + 1, len(rows))
    batches = []
    for members in groups.values():
        for start in range(0, len(members), batch_rows):
            chosen = members[start : start + batch_rows]
            batches.append(
                Batch(arm, tuple(base_files), tuple(rows[i] for i in chosen), tuple(chosen))
            )
    return batches


def batch_size(total_rows: int, jobs: int) -> int:
    """Rows per batch: as many as MAX_BATCH_ROWS, fewer only to give every worker one.

    Wide batches cost least: a run of the paper's PID scenario costs 260 ms of CPU alone,
    110 ms in a batch of 4 and 48 ms in a batch of 32 (measured here), since the loop's
    per-step overhead is shared.
    """
    return max(1, min(MAX_BATCH_ROWS, math.ceil(total_rows / jobs)))


class Progress:
    """Progress on stderr: ``label: done/total rows (pct), rate rows/s, ETA``, at most 1/s."""

    def __init__(self, label: str, total: int, stream: Any = None) -> None:
        self.label, self.total = label, total
        self.stream = stream if stream is not None else sys.stderr
        self.start = self.last = time.monotonic()
        self.shown = -1  # the count last reported

    def update(self, done: int, total: int | None = None, *, final: bool = False) -> None:
        """Report ``done`` rows (every second at most, and always when ``final``)."""
        now = time.monotonic()
        total = self.total if total is None else total
        if done == self.shown or (not final and now - self.last < 1.0 and done < total):
            return
        self.last, self.shown = now, done
        elapsed = now - self.start
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = f", ETA {(total - done) / rate:.0f} s" if rate > 0 and done < total else ""
        print(
            f"{self.label}: {done}/{total} rows ({100 * done / max(total, 1):.0f} %), "
            f"{rate:.1f} rows/s{eta}, {elapsed:.0f} s",
            file=self.stream,
            flush=True,
        )


def completed_calls(
    function: Callable[..., Any], calls: Sequence[tuple[Any, ...]], executor: Executor | None
) -> Iterator[tuple[int, Any]]:
    """``function(*call)`` for each of ``calls``: its index and result, as each completes.

    In this process one after another without ``executor``; on an error or Ctrl-C the
    calls not started yet are cancelled.
    """
    if executor is None:
        for index, call in enumerate(calls):
            yield index, function(*call)
        return
    pending: dict[Future[Any], int] = {
        executor.submit(function, *call): index for index, call in enumerate(calls)
    }
    try:
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield pending.pop(future), future.result()
    finally:
        for future in pending:
            future.cancel()


def _leave_interrupts() -> None:
    """In a worker: ignore Ctrl-C, which the parent handles (no worker traceback)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_pool(jobs: int) -> ProcessPoolExecutor:
    """``jobs`` worker processes that leave Ctrl-C to this one."""
    return ProcessPoolExecutor(jobs, initializer=_leave_interrupts)


def run_batches(
    batches: Sequence[Batch],
    settle_s: float,
    executor: Executor | None = None,
    progress: Progress | None = None,
) -> dict[str, list[dict[str, Any]]]:
    """Run every batch; the records of each arm, in row order.

    ``executor`` is any ``concurrent.futures.Executor`` (``worker_pool``, or e.g. Dask's
    ``client.get_executor()``); None runs the batches here, one after another.
    """
    by_arm: dict[str, dict[int, dict[str, Any]]] = {batch.arm: {} for batch in batches}
    done = 0
    calls = [(batch.base_files, batch.rows, settle_s) for batch in batches]
    for finished, records in completed_calls(run_batch, calls, executor):
        batch = batches[finished]
        slot = by_arm[batch.arm]
        for index, record in zip(batch.index, records, strict=True):
            slot[index] = record
        done += len(records)
        if progress is not None:
            progress.update(done)
    if progress is not None:
        progress.update(done, final=True)
    return {arm: [slot[i] for i in sorted(slot)] for arm, slot in by_arm.items()}


def default_jobs() -> int:
    """Worker processes by default: one per CPU this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def check_jobs(jobs: int | None, scheduler: str | None) -> int:
    """The workers: ``-j`` (default: the usable CPUs) or ``--scheduler local:N``'s N.

    ConfigError for a bad number, or both options. A remote scheduler's workers are not
    known before it answers: 256, so that every batch holds MAX_BATCH_ROWS rows at most.
    """
    if scheduler is not None:
        if jobs is not None:
            raise ConfigError("-j and --scheduler both choose the workers: give one")
        return local_workers(scheduler) or MAX_LOCAL_WORKERS
    chosen = default_jobs() if jobs is None else jobs
    require_range("--jobs", chosen, 1, MAX_LOCAL_WORKERS)
    return int(chosen)


def local_workers(scheduler: str) -> int | None:
    """The N of ``local:N``, None for a scheduler's address.

    ConfigError for neither, or when dask's distributed is not installed (it is optional).
    """
    where = f"--scheduler {scheduler!r}"
    if importlib.util.find_spec("distributed") is None:
        raise ConfigError(
            f"{where}: dask's distributed is not installed (pip install dask distributed; "
            "versions in requirements.lock)"
        )
    if scheduler.startswith(LOCAL_CLUSTER):
        count = scheduler.removeprefix(LOCAL_CLUSTER)
        if not count.isdigit() or not 1 <= int(count) <= MAX_LOCAL_WORKERS:
            raise ConfigError(
                f"{where}: local:N takes a whole number of workers, 1 to {MAX_LOCAL_WORKERS}"
            )
        return int(count)
    if not _ADDRESS.fullmatch(scheduler):
        raise ConfigError(f"{where}: expected a scheduler's address (tcp://host:8786) or local:N")
    return None


@contextlib.contextmanager
def dask_executor(scheduler: str) -> Iterator[Executor]:
    """An Executor over a ``dask.distributed`` cluster: at ``scheduler``, or ``local:N``.

    A local cluster has N worker processes of one thread each (numba's loops on one
    thread too: a worker is a core), started for the run and stopped after it.
    """
    workers = local_workers(scheduler)
    import distributed  # noqa: PLC0415 (optional, seconds to import: only --scheduler needs it)

    with contextlib.ExitStack() as stack:
        target: Any = scheduler
        if workers is not None:
            stack.enter_context(one_numba_thread())
            # the workers start with Ctrl-C ignored (kept across their exec): this process
            # handles it, as with -j, and no worker prints a traceback
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                target = stack.enter_context(
                    distributed.LocalCluster(
                        n_workers=workers, threads_per_worker=1, processes=True,
                        dashboard_address=None, worker_dashboard_address=None,
                        # no dashboard; its HTTP routes on a free local port, not 8787
                        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                        silence_logs=logging.ERROR,  # not the nanny's notes on a loaded machine
                    )
                )  # fmt: skip
            finally:
                signal.signal(signal.SIGINT, previous)
        try:
            client = stack.enter_context(distributed.Client(target, timeout=CONNECT_TIMEOUT_S))
        except OSError as error:
            raise ConfigError(f"--scheduler {scheduler}: no scheduler answered ({error})") from None
        yield client.get_executor(pure=False)


def one_numba_thread() -> contextlib.AbstractContextManager[Any]:
    """Dask's setting for a local cluster's workers: numba on one thread in each."""
    import dask  # noqa: PLC0415 (optional: only --scheduler needs it)

    return dask.config.set({"distributed.nanny.pre-spawn-environ.NUMBA_NUM_THREADS": 1})


@contextlib.contextmanager
def batch_executor(jobs: int, scheduler: str | None, batches: int) -> Iterator[Executor | None]:
    """Where the batches run: a Dask cluster, ``jobs`` worker processes, or here (None)."""
    if scheduler is not None:
        with dask_executor(scheduler) as executor:
            yield executor
    elif jobs == 1 or batches == 1:
        yield None
    else:
        with worker_pool(min(jobs, batches)) as executor:
            yield executor
