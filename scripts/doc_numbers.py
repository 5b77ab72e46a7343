"""The numbers of README.md and docs/: measured by runs, written to docs/numbers.json.

A number in the Markdown is written ``<!-- num:KEY -->12.5<!-- /num -->``: KEY names a
value of ``docs/numbers.json``, optionally scaled (``run.pid_zv.m2.residual_vibration*1000``:
metres shown in mm). A command's printed output is kept in ``docs/outputs/NAME.txt`` and
shown after a line ``<!-- output:NAME -->`` as a fenced block. ``test/test_docs.py``
checks both against the committed files (cheap: it reads JSON and text); this script
makes those files from runs, and ``--fill`` writes them into the Markdown:

    source scripts/env.sh
    python scripts/doc_numbers.py                  # the cheap jobs (a few minutes)
    python scripts/doc_numbers.py --only table2 mismatch_pid mismatch_smc commission tune_pid
    python scripts/doc_numbers.py --fill           # write the numbers into the Markdown
    python scripts/doc_numbers.py --only bench --fill   # after committing bench/results/*.json

Each job runs the command the documentation shows, in a scratch folder, and merges its
numbers into ``docs/numbers.json`` (a job not run keeps its numbers from before). The
``bench`` job runs nothing: it reads the committed ``bench/results/*.json`` (what
``bench/run`` wrote) into ``bench.*`` keys and the performance page's tables
(``docs/outputs/bench-*.txt``); see :func:`bench_numbers`.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
NUMBERS = DOCS / "numbers.json"
OUTPUTS = DOCS / "outputs"
FIGURES = DOCS / "figures"

#: ``<!-- num:KEY -->TEXT<!-- /num -->``, KEY optionally ``*SCALE``.
NUM = re.compile(r"<!-- num:([\w.\-]+)(?:\*([0-9.e+\-]+))? -->(.*?)<!-- /num -->")
#: ``<!-- output:NAME -->`` then a fenced block, or ``<!-- table:NAME -->`` then a
#: Markdown table a command printed.
OUTPUT = re.compile(
    r"(<!-- output:([\w\-]+) -->\n```\w*\n)(.*?)(^```)"
    r"|(<!-- table:([\w\-]+) -->\n)((?:\|[^\n]*\n)+)()",
    re.S | re.M,
)


def _groups(match: re.Match[str]) -> tuple[str, str, str, str]:
    """(head, name, shown, tail) of an output block or table."""
    if match.group(1) is not None:
        return match.group(1), match.group(2), match.group(3), match.group(4)
    return match.group(5), match.group(6), match.group(7), match.group(8)


def markdown_files() -> list[Path]:
    """README.md and every page of docs/."""
    return [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]


def shown_decimals(text: str) -> int:
    """Decimals of a number as written (``12.5`` -> 1, ``8,000`` -> 0)."""
    return len(text.split(".", 1)[1]) if "." in text else 0


def formatted(value: float, like: str) -> str:
    """``value`` written as ``like`` is: its decimals, its thousands separators."""
    decimals = shown_decimals(like)
    text = f"{value:,.{decimals}f}" if "," in like else f"{value:.{decimals}f}"
    return "0" + text[2:] if text.startswith("-0") and float(text) == 0 else text


def marked_value(numbers: Mapping[str, Any], key: str, scale: str | None) -> float:
    """The value a marker names, scaled; KeyError for an unknown key."""
    value = numbers[key]
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise KeyError(f"{key} is not a number: {value!r}")
    return value * (float(scale) if scale else 1.0)


def check_marker(numbers: Mapping[str, Any], match: re.Match[str]) -> str | None:
    """What is wrong with one marker, or None."""
    key, scale, shown = match.group(1), match.group(2), match.group(3)
    if isinstance(numbers.get(key), str) and scale is None:
        kept = numbers[key]
        return None if kept == shown else f"{key}: the text says {shown!r}, the run gave {kept!r}"
    try:
        want = formatted(marked_value(numbers, key, scale), shown)
    except KeyError as error:
        return f"{key}: not in docs/numbers.json ({error})"
    return None if want == shown else f"{key}: the text says {shown}, the run gave {want}"


def outputs_in(text: str) -> Iterator[tuple[str, str]]:
    """(name, shown block text) of every output block."""
    for match in OUTPUT.finditer(text):
        _, name, shown, _ = _groups(match)
        yield name, shown


def filled(text: str, numbers: Mapping[str, Any], missing: list[str] | None = None) -> str:
    """``text`` with every marker and output block written from the committed files.

    A marker whose key is not in ``numbers`` (an output whose file is missing) is left as
    it is, and its key (its file) appended to ``missing``.
    """

    def number(match: re.Match[str]) -> str:
        head = match.group(0)[: match.start(3) - match.start(0)]
        key, scale, shown = match.group(1), match.group(2), match.group(3)
        if isinstance(numbers.get(key), str) and scale is None:
            return f"{head}{numbers[key]}<!-- /num -->"
        try:
            return f"{head}{formatted(marked_value(numbers, key, scale), shown)}<!-- /num -->"
        except KeyError:
            if missing is not None:
                missing.append(key)
            return match.group(0)

    def block(match: re.Match[str]) -> str:
        head, name, _, tail = _groups(match)
        kept = OUTPUTS / f"{name}.txt"
        if not kept.exists():
            if missing is not None:
                missing.append(f"docs/outputs/{name}.txt")
            return match.group(0)
        return head + kept.read_text(encoding="utf-8") + tail

    return OUTPUT.sub(block, NUM.sub(number, text))


def slug(label: str) -> str:
    """A label as a key part: ``pid_zv reduction [%]`` -> ``pid_zv_reduction_pct``."""
    return re.sub(r"[^\w\-]+", "_", label.replace("%", "pct")).strip("_")


def flat(value: Any, prefix: str) -> dict[str, Any]:
    """Nested JSON as ``prefix.key.0.key`` -> number or string (keys made :func:`slug`)."""
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for key, item in value.items():
            out.update(flat(item, f"{prefix}.{slug(str(key))}"))
        return out
    if isinstance(value, list):
        out = {}
        for index, item in enumerate(value):
            out.update(flat(item, f"{prefix}.{index}"))
        return out
    return {prefix: value}


def command(where: Path, *argv: str, output: str | None = None, stderr: bool = True) -> str:
    """Run ``shaped-control ARGV`` (or ``graph``) in ``where``; return its stdout.

    ``output``: keep what it printed (stderr first, unless not ``stderr``) as that output.
    """
    full = [sys.executable, "-m", "shaped_control", *argv] if argv[0] != "graph" else list(argv)
    print(f"doc_numbers: {' '.join(argv)}", file=sys.stderr, flush=True)
    done = subprocess.run(
        full, cwd=where, capture_output=True, text=True, check=False,
        stdin=subprocess.DEVNULL,
    )  # fmt: skip
    if done.returncode != 0:
        sys.exit(f"error: {' '.join(argv)} failed ({done.returncode}): {done.stderr[-2000:]}")
    if output is not None:
        OUTPUTS.mkdir(parents=True, exist_ok=True)
        text = _shown((done.stderr if stderr else "") + done.stdout)
        (OUTPUTS / f"{output}.txt").write_text(text, encoding="utf-8")
    return done.stdout


#: A node's log line (rclpy's console format), which a loaded machine puts between the
#: lines a command prints: the docs show the command's own output.
LOG_LINE = re.compile(r"\[(?:DEBUG|INFO|WARN|ERROR|FATAL)\] \[\d+\.\d+\] \[[\w.]+\]: [^\n]*\n")


def _shown(text: str) -> str:
    """A command's output as the docs show it: no node log lines, carriage returns resolved."""
    lines = [line.rsplit("\r", 1)[-1] for line in LOG_LINE.sub("", text).splitlines()]
    return "\n".join(lines).strip("\n") + "\n"


def job_run(where: Path) -> dict[str, Any]:
    """``./run.sh``'s job over the graph: the headline, its output, its figure, its bags."""
    command(where, "run", "--out", "runs", output="run")
    folder = max((where / "runs").glob("*-paper"))
    summary = json.loads((folder / "summary.json").read_text())["scenarios"]
    FIGURES.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(folder / "comparison.png", FIGURES / "run_comparison.png")
    numbers = flat(summary, "run")
    numbers["run.window_s.0"], numbers["run.window_s.1"] = summary["pid_zv"]["m2"]["window_s"]
    relative = folder.relative_to(where)
    bags = [str(relative / name / f"{name}_bag") for name in ("pid_unshaped", "pid_zv")]
    command(where, "analyze", bags[1], "--json", output="analyze-json", stderr=False)
    analysed = json.loads(command(where, "analyze", *bags, "--json"))
    for path, metrics in analysed.items():
        numbers.update(flat(metrics, "analyze." + Path(path).name.removesuffix("_bag")))
    return numbers


def job_graph(where: Path) -> dict[str, Any]:
    """The composed graph of the front page; its last line is shown."""
    command(where, "graph", "--ros-args", "--params-file", str(ROOT / "config" / "pid_zv.yaml"),
            output="graph")  # fmt: skip
    return {}


def job_modes(where: Path) -> dict[str, Any]:
    """``modes`` for the PID and the SMC scenarios: poles and the four designs."""
    numbers: dict[str, Any] = {}
    variants = (
        ("pid", ["--params-file", "pid_zv"]),
        ("smc", ["--params-file", "smc_zvd", "--type", "zvd"]),
        ("pid_zvd", ["--params-file", "pid_zv", "--type", "zvd"]),
        (
            "smc_umax_1e5",
            [
                "--params-file",
                "smc_zvd",
                "--type",
                "zvd",
                "-p",
                "controller.umax_n=1e5",
                "-p",
                "plant.umax_n=1e5",
            ],
        ),
    )
    for name, argv in variants:
        study = json.loads(command(where, "modes", *argv, "--json", "--out", "runs"))
        for kind in ("closed_loop", "open_loop"):
            for mode in study[kind]:
                numbers.update(flat(mode, f"modes.{name}.{kind}.{mode['kind']}"))
        numbers.update(flat(study["comparison"], f"modes.{name}.comparison"))
    return numbers


def job_paper(where: Path) -> dict[str, Any]:
    """``paper --offline``: the claims' numbers and verdicts."""
    report = json.loads(command(where, "paper", "--offline", "--json", "--out", "runs"))
    report["claims"] = {claim["key"]: claim for claim in report["claims"]}
    return flat(report, "paper")


def job_paper_settle(where: Path) -> dict[str, Any]:
    """``paper --offline --settle-s 0.5``: the close calls with the window 0.5 s later."""
    report = json.loads(command(where, "paper", "--offline", "--settle-s", "0.5", "--json",
                                "--out", "runs"))  # fmt: skip
    report["claims"] = {claim["key"]: claim for claim in report["claims"]}
    return flat(report["claims"], "paper_settle")


def _study(where: Path, name: str, *argv: str) -> dict[str, Any]:
    """A sweep study: each arm's size, its worst cases and, by shaper type, the design point."""
    document = json.loads(command(where, "sweep", *argv, "--json", "--out", "runs"))
    numbers: dict[str, Any] = {}
    for arm, data in document["arms"].items():
        rows = data["rows"]
        numbers.update(flat(data["worst"], f"{name}.{arm}.worst"))
        numbers[f"{name}.{arm}.rows"] = len(rows)
        numbers.update(_by_type(rows, f"{name}.{arm}"))
    return numbers


def _by_type(rows: list[dict[str, Any]], prefix: str) -> dict[str, Any]:
    """The mismatch study's numbers by shaper type, for the rows of one arm.

    Each type's reduction at the design mode, and how the closed loop's remainder
    1 - reduction compares with the shaper's open-loop V.
    """
    types = sorted({row.get("shaper.type") for row in rows} - {None})
    if not types:
        return {}
    gaps = sorted(1 - row["reduction"] - row["shaper_v"] for row in rows)
    numbers: dict[str, Any] = {
        f"{prefix}.types": len(types),
        f"{prefix}.twins": len({(r["plant.k2_n_m"], r["plant.m2_kg"]) for r in rows}),
        f"{prefix}.median_gap": gaps[len(gaps) // 2],
        f"{prefix}.rows_above_v": sum(gap > 0 for gap in gaps),
        f"{prefix}.rows_above_v_by_0_2": sum(gap > 0.2 for gap in gaps),
        f"{prefix}.largest_shortfall": max(0.0, -gaps[0]),
    }
    ratios = [row["frequency_ratio"] for row in rows]
    numbers[f"{prefix}.ratio_min"], numbers[f"{prefix}.ratio_max"] = min(ratios), max(ratios)
    for row in rows:
        if row["plant.k2_n_m"] == 10.0 and row["plant.m2_kg"] == 0.1:
            design = f"{prefix}.design.{row['shaper.type']}"
            numbers[f"{design}.reduction"] = row["reduction"]
            numbers[f"{design}.window_s"] = row["m2.window_s.0"]
    return numbers


def job_table2(where: Path) -> dict[str, Any]:
    """``sweep --study table2``."""
    return _study(where, "table2", "--study", "table2")


def job_mismatch_pid(where: Path) -> dict[str, Any]:
    """``sweep --study mismatch`` on pid_zv."""
    return _study(where, "mismatch_pid", "--study", "mismatch")


def job_mismatch_smc(where: Path) -> dict[str, Any]:
    """``sweep --study mismatch --params-file smc_zvd``."""
    return _study(where, "mismatch_smc", "--study", "mismatch", "--params-file", "smc_zvd")


def job_recommend(where: Path) -> dict[str, Any]:
    """``recommend`` for the paper's mode, +-30 %: its table is shown."""
    command(where, "recommend", "--wn", "10", "--zeta", "0.05", "--wn-band", "0.3", "--out",
            "runs", output="recommend", stderr=False)  # fmt: skip
    return {}


#: The mistuned machines of the commissioning page: (name, commission's arguments).
MACHINES = (
    ("smc_k2_half", ("--params-file", "commissioning_smc", "-p", "plant.k2_n_m=5")),
    ("smc_m2_1_5", ("--params-file", "commissioning_smc", "-p", "plant.m2_kg=0.15")),
    ("pid_k2_half", ("-p", "plant.k2_n_m=5")),
    ("pid_m2_1_5", ("-p", "plant.m2_kg=0.15")),
)


def job_commission(where: Path) -> dict[str, Any]:
    """``commission --offline`` on each mistuned machine (a minute or so each)."""
    numbers: dict[str, Any] = {}
    for name, argv in MACHINES:
        result = json.loads(command(where, "commission", "--offline", *argv, "--json",
                                    "--out", "runs"))  # fmt: skip
        result.pop("excitation", None)
        numbers.update(flat(result, f"commission.{name}"))
    return numbers


#: The three problems of the tuning page: (name, tune-pid's arguments).
TUNINGS = (("reduced", ()), ("shaped_zv", ("--shaped", "zv")), ("full", ("--plant", "full")))


def job_tune_pid(where: Path) -> dict[str, Any]:
    """``tune-pid`` on each problem of the tuning page, side by side (minutes each)."""
    print("doc_numbers: tune-pid x3 (side by side)", file=sys.stderr, flush=True)
    runs = {}
    for name, argv in TUNINGS:
        runs[name] = subprocess.Popen(
            [sys.executable, "-m", "shaped_control", "tune-pid", *argv, "--json",
             "--out", f"runs-{name}"],
            cwd=where, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            stdin=subprocess.DEVNULL,
        )  # fmt: skip
    numbers: dict[str, Any] = {}
    for name, process in runs.items():
        out, _ = process.communicate()
        if process.returncode != 0:
            sys.exit(f"error: tune-pid {name} failed ({process.returncode})")
        result = json.loads(out)
        result.pop("starts", None)
        numbers.update(flat(result, f"tune_pid.{name}"))
    return numbers


def job_sensor_cost(where: Path) -> dict[str, Any]:
    """``scripts/sensor_cost.py``: what noise and resolution on m1 cost (its table)."""
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "sensor_cost.py"), "--json", "--out", "runs"],
        cwd=where, capture_output=True, text=True, check=True, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    markdown = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "sensor_cost.py"), "--markdown", "--out", "runs"],
        cwd=where, capture_output=True, text=True, check=True, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    (OUTPUTS / "sensor-cost.txt").write_text(_shown(markdown.stdout), encoding="utf-8")
    return flat(json.loads(done.stdout), "sensor_cost")


#: The committed benchmark results: each a ``bench.json`` that ``bench/run`` wrote.
RESULTS = ROOT / "bench" / "results"


def bench_documents() -> list[tuple[str, dict[str, Any]]]:
    """(file stem, document) of every committed bench result, oldest run first."""
    found = [(p.stem, json.loads(p.read_text(encoding="utf-8"))) for p in RESULTS.glob("*.json")]
    return sorted(found, key=lambda item: (item[1].get("started_utc", ""), item[0]))


def _yes(met: Any) -> str:
    """A verdict as the docs show it: yes, no, or empty for no target."""
    return "" if met is None else "yes" if met else "no"


def _comparison_numbers(comparison: Mapping[str, Any]) -> dict[str, Any]:
    """One comparison's keys below its prefix: medians, worst rounds, ratios, extras, checks.

    Verdicts are strings (``yes``, ``no``, empty), a run's loads its least and most.
    """
    worst = comparison.get("worst") or {
        who: (min if comparison["higher_is_better"] else max)(r[who] for r in comparison["rounds"])
        for who in comparison["median"]
    }
    numbers = flat({"median": comparison["median"], "worst": worst, "ratio": comparison["ratio"],
                    "median_extras": comparison.get("median_extras", {})}, "")  # fmt: skip
    numbers[".met"] = _yes(comparison.get("met"))
    numbers[".target"] = comparison.get("target") or ""
    for key, check in comparison.get("checks", {}).items():
        base = f".checks.{slug(key)}"
        numbers |= {f"{base}.got": check["got"], f"{base}.want": check["want"],
                    f"{base}.met": _yes(check["met"])}  # fmt: skip
    loads = comparison.get("load_1min") or [float("nan")]
    numbers[".load_min"], numbers[".load_max"] = min(loads), max(loads)
    return numbers


def run_facts(stem: str, document: Mapping[str, Any]) -> dict[str, str]:
    """A run as the docs name it: its date, machine, size and rounds, load range."""
    machine = document.get("machine", {})
    stamp = document.get("started_utc", "")
    date = (
        f"{stamp[:4]}-{stamp[4:6]}-{stamp[6:8]} {stamp[9:11]}:{stamp[11:13]} UTC" if stamp else ""
    )
    memory = f", {machine['memory_gb']:g} GB" if "memory_gb" in machine else ""
    cpu = machine.get("cpu_model") or machine.get("processor")
    loads = [x for c in document.get("comparisons", []) for x in c.get("load_1min", [])]
    return {
        "run": stem,
        "date": date,
        "machine": f"{machine.get('cpus')} CPUs ({cpu}){memory}, {machine.get('platform')}, "
        f"Python {machine.get('python')}",
        "size": f"{document.get('size')}, {document.get('rounds')} round"
        + ("s" if document.get("rounds") != 1 else ""),
        "load": f"{min(loads):.1f} to {max(loads):.1f}" if loads else "",
    }


def bench_numbers() -> tuple[dict[str, Any], dict[str, str]]:
    """The keys and tables of the committed bench results; reads files, runs nothing.

    ``bench.FILE.COMPARISON.FIELD`` per file and comparison (FIELD: ``median.WHO``,
    ``worst.WHO``, ``ratio.REFERENCE``, ``met``, ``checks.CHECK.got|want|met``,
    ``median_extras.WHO.EXTRA``, ``load_min``, ``load_max``), ``bench.FILE.date|machine|
    size|load``; ``bench.latest.COMPARISON.FIELD`` the same from the newest run that has
    the comparison (and ``.run``, its file), ``bench.newest.date|machine|load`` the newest
    run's. Names are :func:`slug`-ged. Tables: ``bench-runs``, ``bench-targets`` (issue
    23's, from bench/cli.py's ISSUE_TARGETS), ``bench-all``, ``bench-dask``, ``bench-realtime``.
    """
    documents = bench_documents()
    numbers: dict[str, Any] = {}
    latest: dict[str, dict[str, Any]] = {}
    for stem, document in documents:
        facts = run_facts(stem, document)
        numbers |= {f"bench.{stem}.{k}": v for k, v in facts.items() if k != "run"}
        numbers[f"bench.{stem}.started_utc"] = document.get("started_utc", "")
        for comparison in document.get("comparisons", []):
            name = slug(comparison["name"])
            own = _comparison_numbers(comparison)
            numbers |= {f"bench.{stem}.{name}{k}": v for k, v in own.items()}
            latest[name] = own | {".run": stem, ".date": facts["date"]}
    for name, own in latest.items():
        numbers |= {f"bench.latest.{name}{k}": v for k, v in own.items()}
    if documents:
        newest = run_facts(*documents[-1])
        numbers |= {f"bench.newest.{k}": newest[k] for k in ("date", "machine", "load")}
    return numbers, bench_tables(documents)


def shown_number(value: Any) -> str:
    """A measured number in a generated table: 4 significant digits, thousands separated."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return "–"
    if not math.isfinite(value):
        return f"{value}"
    if abs(value) >= 1e6:  # 17.5M rather than 17,500,000
        return f"{value / 1e6:.3g}M"
    return f"{value:,.0f}" if abs(value) >= 1000 else f"{value:.4g}"


def _markdown(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table; a cell's ``|`` escaped."""
    lines = [head, ["---"] * len(head), *rows]
    return "".join("| " + " | ".join(str(c).replace("|", "\\|") for c in line) + " |\n"
                   for line in lines)  # fmt: skip


def _issue_rows(documents: Sequence[tuple[str, Mapping[str, Any]]]) -> list[list[str]]:
    """Issue 23's targets against the committed runs, the newest run deciding each."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from bench.cli import issue_targets

    comparisons = [{**c, "run": stem} for stem, d in documents for c in d.get("comparisons", [])]
    rows = []
    for row in issue_targets(comparisons):
        if row["met"] is None:
            how = f"`bench/run {row['how']}`".replace(" `", "`") if row["how"] else "`bench/run`"
            rows.append([row["target"], row["comparison"], f"not measured yet ({how})", "", "", ""])
            continue
        bound = f"{'>=' if row['at_least'] else '<='} {shown_number(row['want'])}"
        rows.append([row["target"], row["comparison"], f"{row['what']}: {shown_number(row['got'])}",
                     bound, _yes(row["met"]), f"`{row['run']}`"])  # fmt: skip
    return rows


def _all_rows(documents: Sequence[tuple[str, Mapping[str, Any]]]) -> list[list[str]]:
    """Every comparison and reference of every committed run, the newest run first."""
    rows = []
    for stem, document in reversed(documents):
        for comparison in document.get("comparisons", []):
            median, unit = comparison["median"], comparison["unit"]
            for index, (reference, ratio) in enumerate(comparison["ratio"].items()):
                first = index == 0
                rows.append([
                    f"`{stem}`" if first else "", comparison["name"] if first else "",
                    f"{shown_number(median['ours'])} {unit}" if first else "", reference,
                    shown_number(median[reference]), f"{ratio:.2f}",
                    comparison.get("target") or "" if first else "",
                    _yes(comparison.get("met")) if first else "",
                ])  # fmt: skip
    return rows


def _latest(
    documents: Sequence[tuple[str, Mapping[str, Any]]], start: str
) -> list[tuple[str, Mapping[str, Any]]]:
    """(file stem, comparison) of the newest run with comparisons named ``start...``."""
    for stem, document in reversed(documents):
        found = [(stem, c) for c in document.get("comparisons", []) if c["name"].startswith(start)]
        if found:
            return found
    return []


#: The Dask table's extras: (extra, column).
DASK_EXTRAS = (
    ("rows_per_s_per_worker", "rows/s per worker"),
    ("cluster_start_s", "cluster start, s"),
    ("warm_up_s", "warm-up, s"),
    ("workers_for_1e8_rows_hour", "workers for 1e8 rows in an hour"),
)


def _dask_table(documents: Sequence[tuple[str, Mapping[str, Any]]]) -> str:
    """The Monte Carlo study on local:2 and local:1: rates, starts, workers for 1e8 rows/h."""
    head = ["side", "rows/s (median)", "worst round", *(column for _, column in DASK_EXTRAS), "run"]
    found = _latest(documents, "Monte Carlo on Dask")
    if not found:
        return _markdown(
            head, [["not measured yet (`bench/run --only dask`)", *[""] * (len(head) - 1)]]
        )
    stem, comparison = found[0]
    rows = [
        [who, shown_number(comparison["median"][who]),
         shown_number(comparison.get("worst", {}).get(who)),
         *(shown_number(comparison["median_extras"].get(who, {}).get(k)) for k, _ in DASK_EXTRAS),
         f"`{stem}`"]
        for who in comparison["median"]
    ]  # fmt: skip
    return _markdown(head, rows)


def _realtime_table(documents: Sequence[tuple[str, Mapping[str, Any]]]) -> str:
    """Per rate and side: the share of periods served, its worst round, the lateness."""
    head = ["comparison", "side", "median share", "worst round", "lateness p50 / p99 / max, µs",
            "met", "run"]  # fmt: skip
    rows = []
    for stem, comparison in _latest(documents, "realtime, "):
        for index, who in enumerate(comparison["median"]):
            extras = comparison.get("median_extras", {}).get(who, {})
            late = " / ".join(
                shown_number(extras.get(f"lateness_{q}_us")) for q in ("p50", "p99", "max")
            )
            worst = comparison.get("worst", {}).get(who)
            if worst is None:
                worst = min(r[who] for r in comparison["rounds"])
            rows.append([comparison["name"] if index == 0 else "", "ours" if who == "ours" else who,
                         f"{comparison['median'][who]:.3f}", f"{worst:.3f}", late,
                         _yes(comparison.get("met")) if index == 0 else "",
                         f"`{stem}`"])  # fmt: skip
    return _markdown(head, rows or [["not measured yet (`bench/run --only realtime`)", *[""] * 6]])


def bench_tables(documents: Sequence[tuple[str, Mapping[str, Any]]]) -> dict[str, str]:
    """The generated tables of the performance page, from the committed runs."""
    runs = [[f"[`{f['run']}`](../bench/results/{f['run']}.json)", f["date"], f["machine"],
             f["size"],
             f["load"]] for f in (run_facts(*item) for item in reversed(documents))]  # fmt: skip
    return {
        "bench-runs": _markdown(["run", "started", "machine", "size", "load (1 min)"], runs),
        "bench-targets": _markdown(
            ["issue 23's target", "comparison", "measured", "bound", "met", "run"],
            _issue_rows(documents),
        ),
        "bench-all": _markdown(
            ["run", "comparison", "ours", "reference", "reference's", "ratio", "target", "met"],
            _all_rows(documents),
        ),
        "bench-dask": _dask_table(documents),
        "bench-realtime": _realtime_table(documents),
    }


def job_bench(where: Path) -> dict[str, Any]:
    """The committed benchmark results, ``bench/results/*.json``: keys and tables.

    ``bench/run`` made them (about 35 minutes); this job reads them and runs nothing.
    """
    del where  # nothing is run
    numbers, tables = bench_numbers()
    OUTPUTS.mkdir(parents=True, exist_ok=True)
    for name, table in tables.items():
        (OUTPUTS / f"{name}.txt").write_text(table, encoding="utf-8")
    return numbers


JOBS: dict[str, Callable[[Path], dict[str, Any]]] = {
    "tune_pid": job_tune_pid,
    "bench": job_bench,
    "commission": job_commission,
    "sensor_cost": job_sensor_cost,
    "recommend": job_recommend,
    "run": job_run,
    "graph": job_graph,
    "modes": job_modes,
    "paper": job_paper,
    "paper_settle": job_paper_settle,
    "table2": job_table2,
    "mismatch_pid": job_mismatch_pid,
    "mismatch_smc": job_mismatch_smc,
}
#: What a plain run does; the studies take minutes each.
CHEAP = ("run", "graph", "modes", "paper", "paper_settle", "recommend", "sensor_cost", "bench")


def fill() -> int:
    """Write the committed numbers and outputs into README.md and docs/*.md."""
    numbers = json.loads(NUMBERS.read_text(encoding="utf-8"))
    missing: list[str] = []
    for path in markdown_files():
        text = path.read_text(encoding="utf-8")
        new = filled(text, numbers, missing)
        if new != text:
            path.write_text(new, encoding="utf-8")
            print(f"filled {path.relative_to(ROOT)}", file=sys.stderr)
    if missing:
        print(f"error: {len(missing)} numbers or outputs are not kept yet (run their jobs): "
              + ", ".join(sorted(set(missing))), file=sys.stderr)  # fmt: skip
        return 2
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the jobs asked for, merge their numbers into docs/numbers.json; then fill if asked."""
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="After committing fresh bench results (bench/results/*.json): "
        "`python scripts/doc_numbers.py --only bench --fill` reads them (it runs nothing) and "
        "writes their numbers and tables into the docs.",
    )
    parser.add_argument("--only", nargs="+", choices=sorted(JOBS), help="these jobs")
    parser.add_argument(
        "--fill",
        action="store_true",
        help="write the committed numbers and outputs into the docs (after the --only jobs, "
        "none without --only)",
    )
    args = parser.parse_args(argv)
    jobs = args.only or ([] if args.fill else CHEAP)
    numbers = json.loads(NUMBERS.read_text(encoding="utf-8")) if NUMBERS.exists() else {}
    for name in jobs:
        started = time.monotonic()
        with tempfile.TemporaryDirectory(prefix=f"doc-numbers-{name}-") as where:
            fresh = JOBS[name](Path(where))
        fresh[f"{name}.wall_s"] = time.monotonic() - started
        stale = {name} | {key.split(".", 1)[0] for key in fresh}
        numbers = {k: v for k, v in numbers.items() if k.split(".", 1)[0] not in stale} | fresh
        NUMBERS.write_text(json.dumps(numbers, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return fill() if args.fill else 0


if __name__ == "__main__":
    sys.exit(main())
