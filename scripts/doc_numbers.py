"""The numbers of README.md and docs/: measured by runs, written to docs/numbers.json.

A number in the Markdown is written ``<!-- num:KEY -->12.5<!-- /num -->``: KEY names a
value of ``docs/numbers.json``, optionally scaled (``run.pid_zv.m2.residual_vibration*1000``:
metres shown in mm). A command's printed output is kept in ``docs/outputs/NAME.txt`` and
shown after a line ``<!-- output:NAME -->`` as a fenced block. ``test/test_docs.py``
checks both against the committed files (cheap: it reads JSON and text); this script
makes those files from runs, and ``--fill`` writes them into the Markdown:

    source scripts/env.sh
    python scripts/doc_numbers.py                  # the cheap jobs (a few minutes)
    python scripts/doc_numbers.py --only table2 mismatch_pid mismatch_smc   # the studies
    python scripts/doc_numbers.py --fill           # write the numbers into the Markdown

Each job runs the command the documentation shows, in a scratch folder, and merges its
numbers into ``docs/numbers.json`` (a job not run keeps its numbers from before).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
NUMBERS = DOCS / "numbers.json"
OUTPUTS = DOCS / "outputs"
FIGURES = DOCS / "figures"

#: ``<!-- num:KEY -->TEXT<!-- /num -->``, KEY optionally ``*SCALE``.
NUM = re.compile(r"<!-- num:([\w.\-]+)(?:\*([0-9.e+\-]+))? -->(.*?)<!-- /num -->")
#: ``<!-- output:NAME -->`` then a fenced block.
OUTPUT = re.compile(r"(<!-- output:([\w\-]+) -->\n```\w*\n)(.*?)(^```)", re.S | re.M)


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
    try:
        want = formatted(marked_value(numbers, key, scale), shown)
    except KeyError as error:
        return f"{key}: not in docs/numbers.json ({error})"
    return None if want == shown else f"{key}: the text says {shown}, the run gave {want}"


def outputs_in(text: str) -> Iterator[tuple[str, str]]:
    """(name, shown block text) of every output block."""
    for match in OUTPUT.finditer(text):
        yield match.group(2), match.group(3)


def filled(text: str, numbers: Mapping[str, Any]) -> str:
    """``text`` with every marker and output block written from the committed files."""

    def number(match: re.Match[str]) -> str:
        value = marked_value(numbers, match.group(1), match.group(2))
        head = match.group(0)[: match.start(3) - match.start(0)]
        return f"{head}{formatted(value, match.group(3))}<!-- /num -->"

    def block(match: re.Match[str]) -> str:
        shown = (OUTPUTS / f"{match.group(2)}.txt").read_text(encoding="utf-8")
        return match.group(1) + shown + match.group(4)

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


def command(where: Path, *argv: str, output: str | None = None) -> str:
    """Run ``shaped-control ARGV`` (or an executable) in ``where``; its stdout (and stderr)."""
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
        text = _shown(done.stderr + done.stdout)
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
    bags = [folder / name / f"{name}_bag" for name in ("pid_unshaped", "pid_zv")]
    analysed = json.loads(command(where, "analyze", *map(str, bags), "--json"))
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
    for name, scenario in (("pid", "pid_zv"), ("smc", "smc_zvd")):
        study = json.loads(command(where, "modes", "--params-file", scenario, "--json",
                                   "--out", "runs"))  # fmt: skip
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


def _study(where: Path, name: str, *argv: str) -> dict[str, Any]:
    """A sweep study: its worst cases and the size of each arm."""
    document = json.loads(command(where, "sweep", *argv, "--json", "--out", "runs"))
    document.pop("rows", None)
    document.pop("folder", None)
    return flat(document, name)


def job_table2(where: Path) -> dict[str, Any]:
    """``sweep --study table2``."""
    return _study(where, "table2", "--study", "table2")


def job_mismatch_pid(where: Path) -> dict[str, Any]:
    """``sweep --study mismatch`` on pid_zv."""
    return _study(where, "mismatch_pid", "--study", "mismatch")


def job_mismatch_smc(where: Path) -> dict[str, Any]:
    """``sweep --study mismatch --params-file smc_zvd``."""
    return _study(where, "mismatch_smc", "--study", "mismatch", "--params-file", "smc_zvd")


JOBS: dict[str, Callable[[Path], dict[str, Any]]] = {
    "run": job_run,
    "graph": job_graph,
    "modes": job_modes,
    "paper": job_paper,
    "table2": job_table2,
    "mismatch_pid": job_mismatch_pid,
    "mismatch_smc": job_mismatch_smc,
}
#: What a plain run does; the studies take minutes each.
CHEAP = ("run", "graph", "modes", "paper")


def fill() -> int:
    """Write the committed numbers and outputs into README.md and docs/*.md."""
    numbers = json.loads(NUMBERS.read_text(encoding="utf-8"))
    for path in markdown_files():
        text = path.read_text(encoding="utf-8")
        try:
            new = filled(text, numbers)
        except KeyError as error:
            print(f"error: {path.relative_to(ROOT)}: {error.args[0]} is not in {NUMBERS.name}",
                  file=sys.stderr)  # fmt: skip
            return 2
        if new != text:
            path.write_text(new, encoding="utf-8")
            print(f"filled {path.relative_to(ROOT)}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the jobs asked for, merge their numbers into docs/numbers.json; or fill."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", choices=sorted(JOBS), help="these jobs")
    parser.add_argument("--fill", action="store_true", help="write the files into the docs")
    args = parser.parse_args(argv)
    if args.fill:
        return fill()
    numbers = json.loads(NUMBERS.read_text(encoding="utf-8")) if NUMBERS.exists() else {}
    for name in args.only or CHEAP:
        with tempfile.TemporaryDirectory(prefix=f"doc-numbers-{name}-") as where:
            fresh = JOBS[name](Path(where))
        stale = {name} | {key.split(".", 1)[0] for key in fresh}
        numbers = {k: v for k, v in numbers.items() if k.split(".", 1)[0] not in stale} | fresh
        NUMBERS.write_text(json.dumps(numbers, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
