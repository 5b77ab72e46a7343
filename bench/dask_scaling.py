"""The Monte Carlo study on Dask: rows per second with 2 local workers against 1.

Both sides run the same rows, the study ``shaped-control montecarlo`` runs (pid_zv, plants
drawn within +-20 % of nominal with seed 0, each under none, zv and zvd, batches of
``BATCH_PLANTS`` plants), through the same entry points: ``run_plants`` on the executor of
``dask_executor("local:N")``, a LocalCluster of N worker processes of one thread each. A
side is timed from the first submit to the last row; the cluster's start (its processes)
and the workers' warm-up (one plant run on each: the package's import, numba's cached
loop) are measured apart and kept as extras, as is the first batch's time. From the measured rate
the extras derive what a 1e8-row study in one hour needs: ``workers_for_1e8_rows_hour``,
the one worker's rate scaled linearly, and the same from the 2 workers' rate per worker.
"""

from __future__ import annotations

import math
import time

from bench.harness import Comparison, Measured

#: The study the rows are drawn for, as ``montecarlo``'s defaults draw them.
SCENARIO, SHAPERS, SHARE, SEED = "pid_zv", ("none", "zv", "zvd"), 0.2, 0
#: The scaled study: 1e8 rows in one hour.
STUDY_ROWS, STUDY_S = 1e8, 3600.0
#: What 2 workers should give on 2 idle cores, against 1.
TARGET_SCALING = 1.6


def _calls(rows: int) -> list[tuple[list[str], list[str], list[list[float]], float]]:
    """The study's batches as ``run_plants`` arguments: ``rows`` rows or a few more."""
    from shaped_control.commands.montecarlo.compute import PARAMETERS, draw_plants, jobs
    from shaped_control.config import cli_override, resolve_run, scenario_path
    from shaped_control.core.metrics import DEFAULT_SETTLE_S

    base = [str(scenario_path(SCENARIO))]
    values = resolve_run(base, [cli_override("shaper.type=zv")]).values["plant"]
    nominal = [float(values[name]) for name in PARAMETERS]
    plants = draw_plants(nominal, math.ceil(rows / len(SHAPERS)), SHARE, SEED)
    return [
        (base, [f"shaper.type={job.shaper}"], plants[job.start : job.stop].tolist(),
         DEFAULT_SETTLE_S)
        for job in jobs(SHAPERS, len(plants))
    ]  # fmt: skip


def rows_per_s(workers: int, rows: int) -> Measured:
    """The study's rows on a LocalCluster of ``workers``: rows/s, and when what took.

    Before the timing each worker runs one plant (``Client.run``: on every worker), so
    that its first import of the package and numba's cached loop count with the
    cluster's start, as on a cluster whose workers run study after study.
    """
    import distributed

    from shaped_control.commands.montecarlo.compute import run_plants
    from shaped_control.commands.sweep.compute import completed_calls, dask_executor

    calls = _calls(rows)
    started = time.monotonic()
    with dask_executor(f"local:{workers}") as pool:
        up = time.monotonic()
        base, overrides, plants, settle_s = calls[0]
        distributed.default_client().run(run_plants, base, overrides, plants[:1], settle_s)
        submitted = time.monotonic()
        done, first_s = 0, math.nan
        for _, found in completed_calls(run_plants, calls, pool):
            done += len(found)
            if math.isnan(first_s):
                first_s = time.monotonic() - submitted
        rows_s = time.monotonic() - submitted
    rate = done / rows_s
    per_worker = rate / workers
    return rate, {
        "rows": done,
        "workers": workers,
        "rows_s": rows_s,
        "cluster_start_s": up - started,
        "warm_up_s": submitted - up,
        "first_batch_s": first_s,
        "rows_per_s_per_worker": per_worker,
        "workers_for_1e8_rows_hour": math.ceil(STUDY_ROWS / STUDY_S / per_worker),
    }


def comparisons(rows: int) -> list[Comparison]:
    """``local:2`` against ``local:1`` on the same ``rows`` rows."""
    return [
        Comparison(
            name="Monte Carlo on Dask, local:2 vs local:1",
            unit="rows/s",
            ours=lambda: rows_per_s(2, rows),
            references={"local:1": lambda: rows_per_s(1, rows)},
            target=f">= {TARGET_SCALING:g} x local:1 (2 idle cores)",
            target_ratio=TARGET_SCALING,
            notes=f"{rows} rows of montecarlo's study ({SCENARIO}, +-{100 * SHARE:g} %, "
            f"{', '.join(SHAPERS)}), run_plants on dask_executor('local:N'); timed from "
            "submit to the last row, the cluster's start apart (extras)",
        )
    ]
