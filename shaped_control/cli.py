"""The `shaped-control` command: run the paper's scenarios, simulate, design shapers, analyse.

Each subcommand's handler parses, calls the library, prints. Domain errors are caught once,
in ``main``, and printed as ``error: ...`` with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from shaped_control.bag.analysis import MissingLimitError, RecordedRun
from shaped_control.bag.replay_cli import add_arguments as add_replay_arguments
from shaped_control.commission import add_arguments as add_commission_arguments
from shaped_control.config import (
    RunConfig,
    cli_override,
    resolve_run,
    scenario_names,
    scenario_path,
)
from shaped_control.core.errors import (
    BagError,
    ConfigError,
    ShapedControlError,
    require_positive,
    require_range,
)
from shaped_control.core.metrics import DEFAULT_SETTLE_S
from shaped_control.core.parameters import PARAMETERS
from shaped_control.core.shapers import Shaper
from shaped_control.identify_cli import add_arguments as add_identify_arguments
from shaped_control.modes_cli import register as register_modes
from shaped_control.nodes.live_options import add_live_argument
from shaped_control.nodes.usage import report
from shaped_control.paper import add_arguments as add_paper_arguments
from shaped_control.recommend_cli import add_arguments as add_recommend_arguments
from shaped_control.report import figure_path, file_name, json_text, plot_folder
from shaped_control.startup import EXIT_INTERRUPTED
from shaped_control.sweep_cli import register as register_sweep
from shaped_control.tune_cli import add_arguments as add_tune_arguments

DEFAULT_TOLERANCE = next(
    p.default for p in PARAMETERS if p.node == "shaper" and p.name == "tolerance"
)
DEFAULT_ORDER = next(p.default for p in PARAMETERS if p.node == "shaper" and p.name == "order")
DEFAULT_SI_WIDTH = next(
    p.default for p in PARAMETERS if p.node == "shaper" and p.name == "si_width"
)
#: ``shaper --dt`` takes the sample periods that a node's control period may have.
PERIOD = next(p for p in PARAMETERS if p.name == "control_period_s")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are ConfigErrors: one line, ``error: ...``, status 2."""

    def error(self, message: str) -> NoReturn:
        raise ConfigError(f"{message} (see {self.prog} --help)")


def simulate_config(params_file: str | None, overrides: Sequence[str]) -> RunConfig:
    """The run of ``--params-file`` (a scenario name or file) with ``-p node.name=value``."""
    files = [scenario_path(params_file)] if params_file else []
    return resolve_run(files, [cli_override(text) for text in overrides])


def _cmd_shaper(args: argparse.Namespace) -> int:
    from shaped_control.core.discrete import discretize
    from shaped_control.core.shapers import SHAPERS, design_shaper, insensitivity_band

    if args.type is None:
        if not (args.plot and args.types):
            raise ConfigError("give a shaper type, or --plot FILE with --types zv,zvd,...")
        level = DEFAULT_TOLERANCE if args.band_tolerance is None else args.band_tolerance
        require_range("--band-tolerance", level, 0.0, 1.0, low_open=True, high_open=True)
        print(f"plot: {_shaper_plot(args, None, level)}")
        return 0
    if args.types and not args.plot:
        raise ConfigError("--types needs --plot FILE (it chooses the curves of the figure)")
    name = args.type.lower()
    spec = SHAPERS.get(name)
    if spec is not None and args.order is not None and not spec.uses_order:
        print(f"note: --order applies to zvdn only; {name} ignores it", file=sys.stderr)
    if spec is not None and args.tolerance is not None and not spec.uses_tolerance:
        print(
            f"note: --tolerance applies to the EI shapers only; {name} ignores it", file=sys.stderr
        )
    tolerance = DEFAULT_TOLERANCE if args.tolerance is None else args.tolerance
    order = DEFAULT_ORDER if args.order is None and name == "zvdn" else args.order
    shaper = design_shaper(
        name, args.wn, args.zeta, tolerance=tolerance, order=order,
        si_width=args.si_width, si_zeta_spread=args.si_zeta_spread,
    )  # fmt: skip
    level = args.band_tolerance
    if level is None:
        level = tolerance if spec is not None and spec.uses_tolerance else DEFAULT_TOLERANCE
    require_range("--band-tolerance", level, 0.0, 1.0, low_open=True, high_open=True)
    out: dict[str, Any] = {"amplitudes": list(shaper.amplitudes), "times": list(shaper.times_s)}
    if args.dt is not None:
        assert PERIOD.low is not None and PERIOD.high is not None
        require_range("--dt", args.dt, PERIOD.low, PERIOD.high, low_open=PERIOD.low_open)
        discrete = discretize(shaper, args.dt)
        out["discrete"] = {
            "dt_s": args.dt,
            "amplitudes": discrete.amplitudes.tolist(),
            "delays": discrete.delays.tolist(),
        }
    plot = None if args.plot is None else _shaper_plot(args, shaper, level)
    if args.json:
        print(json_text(out, indent=None))
        return 0
    print(f"{shaper.name.upper()} shaper for wn = {args.wn:g} rad/s, zeta = {args.zeta:g}")
    print(f"{'impulse':>8}  {'time [s]':>10}  {'amplitude':>10}")
    for i, (t, a) in enumerate(zip(shaper.times_s, shaper.amplitudes, strict=True), start=1):
        print(f"{i:>8}  {t:>10.4f}  {a:>10.4f}")
    print(f"duration {shaper.duration_s:.4f} s")
    band = insensitivity_band(shaper, level)
    print(
        f"insensitivity at V <= {100 * level:g}%: "
        f"{band.low_ratio:.3f} .. {band.high_ratio:.3f} of wn (width {band.width:.3f})"
    )
    if "discrete" in out:
        d = out["discrete"]
        pairs = ", ".join(f"{a:.4f}@{n}" for a, n in zip(d["amplitudes"], d["delays"], strict=True))
        print(f"at dt = {args.dt:g} s: {pairs} (amplitude@sample delay)")
    if plot is not None:
        print(f"plot: {plot}")
    return 0


def _shaper_plot(args: argparse.Namespace, first: Shaper | None, level: float) -> Path:
    """Overlay the sensitivity curves of the shaper and of --types, written to --plot."""
    from shaped_control.core.shapers import SHAPERS, design_shaper
    from shaped_control.sensitivity_figures import plot_sensitivity_overlay

    names = [name.strip().lower() for name in (args.types or "").split(",") if name.strip()]
    unknown = [name for name in names if name not in SHAPERS]
    if unknown:
        raise ConfigError(
            f"--types {args.types!r}: {', '.join(unknown)} is not a shaper type: expected "
            "names among " + ", ".join(SHAPERS)
        )
    shapers = [] if first is None else [first]
    for name in names:
        if first is not None and name == first.name:
            continue
        order = args.order if args.order is not None else DEFAULT_ORDER
        tolerance = DEFAULT_TOLERANCE if args.tolerance is None else args.tolerance
        shapers.append(design_shaper(
            name, args.wn, args.zeta, tolerance=tolerance, order=order,
            si_width=args.si_width, si_zeta_spread=args.si_zeta_spread,
        ))  # fmt: skip
    path = figure_path("--plot", Path(args.plot), "sensitivity")
    return plot_sensitivity_overlay(shapers, level, path)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from shaped_control.core.metrics import compute_metrics
    from shaped_control.core.simulation import simulate
    from shaped_control.report import plot_run, summary_table

    config = simulate_config(args.params_file, args.param)
    name = Path(args.params_file).stem if args.params_file else "defaults"
    plot = None if args.plot is None else figure_path("--plot", Path(args.plot), name)
    result = simulate(config.scenario)
    metrics = compute_metrics(result.signals(), settle_s=args.settle_s)
    if plot is not None:
        plot_run(result.signals(), f"{name} (offline simulation)", plot)
    if args.json:
        print(json_text(metrics.to_dict()))
    else:
        print(summary_table({name: metrics}))
        if plot is not None:
            print(f"plot: {plot}")
    return 0


def _cmd_params(args: argparse.Namespace) -> int:
    from shaped_control.core.parameters import NODES, node_parameters

    nodes = [args.node] if args.node else list(NODES)
    if args.markdown:
        print("| node | parameter | default | unit | range | runtime | meaning |")
        print("|---|---|---|---|---|---|---|")
    for node in nodes:
        specs = node_parameters(node)
        if args.markdown:
            for spec in specs:
                if spec.shared and node != nodes[0]:
                    continue
                where = "all" if spec.shared else node
                change = "read-only" if spec.read_only else "yes"
                default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
                print(
                    f"| {where} | `{spec.name}` | `{default}` | {spec.unit} | {spec.range_text} "
                    f"| {change} | {spec.description} |"
                )
            continue
        print(f"## {node}")
        for spec in specs:
            unit = f" [{spec.unit}]" if spec.unit else ""
            facts = ", ".join(f for f in (spec.range_text, "read-only" * spec.read_only) if f)
            print(f"  {spec.name}{unit} = {spec.default!r} ({facts}): {spec.description}")
    return 0


#: Reserved: the name of the comparison figure of ``analyze``.
_COMPARISON = "comparison"


def _short_name(parts: Sequence[str]) -> str:
    """The last path parts joined by ``/``, less a ``.mcap`` or ``_bag`` ending."""
    *parents, last = parts
    last = last.removesuffix(".mcap")
    return "/".join([*parents, last.removesuffix("_bag") or last])


def bag_labels(bags: Sequence[str]) -> list[str]:
    """A short, unambiguous name for each bag.

    Its name, with as many parent folders as it takes to tell bags of the same name
    apart; the same bag given again gets ``#2``.
    """
    resolved = [Path(bag).resolve().parts for bag in bags]
    depth = [1] * len(bags)
    while True:
        names = [_short_name(parts[-d:]) for parts, d in zip(resolved, depth, strict=True)]
        grow = [
            i for i, name in enumerate(names)
            if depth[i] < len(resolved[i]) - 1  # parts[0] is the root
            and (name == _COMPARISON or any(
                other == name and resolved[j] != resolved[i] for j, other in enumerate(names)
            ))
        ]  # fmt: skip
        if not grow:
            break
        for i in grow:
            depth[i] += 1
    return _numbered(names)


def _numbered(names: Sequence[str]) -> list[str]:
    """``names``, each repeat suffixed ``#2``, ``#3``, ... (keeps the first as it is)."""
    seen: dict[str, int] = {}
    out = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name} #{seen[name]}")
    return out


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr)


def _warn_about(run: RecordedRun) -> None:
    """Say what a user must know before trusting a bag's metrics."""
    bag = run.path
    end = float(run.signals.t_s[-1])
    if run.truncated:
        _warn(f"{bag} was never finished (a killed recorder?): analysed up to its last "
              f"complete chunk, t = {end:.3f} s")  # fmt: skip
    if run.ends_early:
        _warn(f"{bag} ends at t = {end:.3f} s, before the shaped trajectory ends at "
              f"{run.planned_end_s:.3f} s: the metrics cover a partial run")  # fmt: skip
    if run.dropped_samples:
        _warn(f"{bag}: {run.dropped_samples} samples lack a topic and are skipped")
    for note in run.notes:
        _warn(f"{bag}: {note}")


def _cmd_analyze(args: argparse.Namespace) -> int:
    from shaped_control.bag.analysis import load_run
    from shaped_control.core.metrics import compare_metrics, compute_metrics
    from shaped_control.report import plot_comparison, plot_run, summary_table

    if args.umax is not None:
        require_positive("--umax", args.umax)
    folder = None if args.no_plots else plot_folder(args.plots, args.bags)
    labels = bag_labels(args.bags)
    signals = {}
    for bag, label in zip(args.bags, labels, strict=True):
        try:
            run = load_run(bag, umax_n=args.umax)
        except MissingLimitError as error:
            raise ConfigError(f"{error}: give it with --umax N") from None
        _warn_about(run)
        try:
            compute_metrics(run.signals, settle_s=args.settle_s)  # each bag measurable alone
        except ShapedControlError as error:
            raise BagError(f"bag {bag}: {error}") from None
        signals[label] = run.signals
    try:
        metrics = compare_metrics(signals, settle_s=args.settle_s)
    except ShapedControlError as error:
        raise BagError(f"bags {', '.join(args.bags)}: {error}") from None
    keys = _numbered(args.bags)
    by_path = {key: metrics[label].to_dict() for key, label in zip(keys, labels, strict=True)}
    written = []
    if folder is not None:
        for label, run_signals in signals.items():
            path = folder / f"{file_name(label)}_analysis.png"
            written.append(plot_run(run_signals, f"{label} (from the bag)", path))
        if len(signals) > 1:
            written.append(plot_comparison(signals, folder / f"{_COMPARISON}_analysis.png"))
    if args.json:
        print(json_text(by_path))
    else:
        print(summary_table(metrics))
        if len(labels) > 1:
            for label, bag in zip(labels, args.bags, strict=True):
                print(f"{label}: {bag}")
        for path in written:
            print(f"plot: {path}")
    return 0


def _deferred(module: str, name: str) -> Callable[[argparse.Namespace], int]:
    """A handler that imports ``module`` only when its subcommand runs.

    The graph, the live view and the studies pull in rclpy, scipy or matplotlib; the
    other subcommands, and ``--help``, start without them.
    """

    def handle(args: argparse.Namespace) -> int:
        return int(getattr(importlib.import_module(module), name)(args))

    return handle


def _add_settle_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--settle-s",
        type=float,
        default=DEFAULT_SETTLE_S,
        metavar="S",
        help="open the residual window S s after the longest shaper among the runs has "
        f"finished (default {DEFAULT_SETTLE_S:g})",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(
        prog="shaped-control",
        description=(
            "Shaped-command control: an input shaper cancels a lightly damped mode that no "
            "sensor sees, while PID or sliding-mode feedback tracks the shaped reference."
        ),
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="run the paper's scenarios over the ROS 2 graph: recorded, summarised, plotted",
        description=(
            "Run scenarios (default: the paper's four: PID, PID+ZV, SMC, SMC+ZVD) over the ROS 2 "
            "node graph in lockstep, record each to MCAP, and write metrics, plots and a "
            "summary into a new run folder. Scenarios: " + ", ".join(scenario_names()) + "."
        ),
    )
    run.add_argument(
        "scenarios", nargs="*", help="scenario names or params files (default: the paper's four)"
    )
    run.add_argument(
        "--out", default="runs", help="parent folder of the run folder (default: runs)"
    )
    run.add_argument(
        "--offline", action="store_true", help="use the offline simulator instead of the graph"
    )
    run.add_argument(
        "--json", action="store_true", help="print the metrics as JSON, keyed by scenario"
    )
    add_live_argument(run)
    _add_settle_option(run)
    run.set_defaults(handler=_deferred("shaped_control.main_job", "run_main_job"))

    pap = sub.add_parser(
        "paper",
        help="the paper, claim by claim: its scenario matrix run, each claim checked",
        description=(
            "Run the paper's scenario matrix (PID and SMC with no shaping, ZV and ZVD; SMC + ZVD "
            "at the ends of Table II; the unshaped SMC over lambda) over the ROS 2 node graph "
            "in lockstep, recording each run, and check each of the paper's claims against "
            "numbers computed from the runs: holds, holds only against the shaped reference, "
            "or does not hold. Writes report.md, report.json, figures in the manner of Figs. "
            "6-12 and the bags into a new run folder."
        ),
    )
    add_paper_arguments(pap)
    _add_settle_option(pap)
    pap.set_defaults(handler=_deferred("shaped_control.paper", "run_paper"))

    sim = sub.add_parser(
        "simulate",
        help="run one scenario offline (no ROS) and print its metrics",
        description=(
            "Offline closed-loop simulation with the node graph's lockstep semantics. Without "
            "--params-file the defaults are the paper's PID + ZV scenario."
        ),
    )
    sim.add_argument(
        "--params-file", metavar="SCENARIO",
        help="scenario name (" + ", ".join(scenario_names()) + ") or ROS 2 params file",
    )  # fmt: skip
    sim.add_argument(
        "-p",
        "--param",
        action="append",
        default=[],
        metavar="NODE.NAME=VALUE",
        help="override a parameter, e.g. -p shaper.type=zvd (repeatable)",
    )
    sim.add_argument("--json", action="store_true", help="print the metrics as JSON")
    sim.add_argument(
        "--plot", metavar="FILE",
        help="write the tracking-error and effort figure to FILE (.png, .pdf, .svg, ...; "
        "a folder: FILE/<scenario>.png)",
    )  # fmt: skip
    _add_settle_option(sim)
    sim.set_defaults(handler=_cmd_simulate)

    shp = sub.add_parser(
        "shaper",
        help="design a shaper and print its impulses",
        description="Design an input shaper for one mode and print its impulse sequence.",
    )
    shp.add_argument("type", nargs="?", help="zv, zvd, zvdd, zvdn, mzv, ei, ei2, ei3, si or none")
    shp.add_argument("--wn", type=float, required=True, help="natural frequency [rad/s]")
    shp.add_argument("--zeta", type=float, required=True, help="damping ratio")
    shp.add_argument(
        "--tolerance", type=float, default=None,
        help=f"vibration tolerance of the EI shapers (default {DEFAULT_TOLERANCE})",
    )  # fmt: skip
    shp.add_argument(
        "--order", type=int, default=None,
        help=f"derivative constraints of zvdn (default {DEFAULT_ORDER}; 0 is ZV, 1 is ZVD)",
    )  # fmt: skip
    shp.add_argument(
        "--dt", type=float, default=None, help="also show the realisation at this sample period [s]"
    )
    shp.add_argument(
        "--band-tolerance", type=float, default=None,
        help="V level of the insensitivity band (default: the EI tolerance, else 0.05)",
    )  # fmt: skip
    shp.add_argument(
        "--si-width", type=float, default=DEFAULT_SI_WIDTH, metavar="W",
        help=f"si: the band wn (1 +- W/2) where V <= tolerance (default {DEFAULT_SI_WIDTH})",
    )  # fmt: skip
    shp.add_argument(
        "--si-zeta-spread", type=float, default=0.0, metavar="S",
        help="si: the band of damping zeta +- S (default 0)",
    )  # fmt: skip
    shp.add_argument(
        "--plot", metavar="FILE",
        help="write a figure overlaying the sensitivity curves (V against wn / design wn) of "
        "the shaper and of --types, with their durations and insensitivity bands",
    )  # fmt: skip
    shp.add_argument(
        "--types", metavar="T1,T2,...",
        help="with --plot: more shaper types to overlay, e.g. zv,zvd,ei,si (same wn, zeta)",
    )  # fmt: skip
    shp.add_argument(
        "--json", action="store_true", help='print {"amplitudes": [...], "times": [...]}'
    )
    shp.set_defaults(handler=_cmd_shaper)

    rec = sub.add_parser(
        "recommend",
        help="the shortest shaper that keeps V under a tolerance over an uncertainty band",
        description=(
            "Search every shaper type (zv, zvd, zvdd, zvdn, mzv, ei, ei2, ei3 and numerically "
            "designed Specified-Insensitivity shapers, si) over a design space of its own, "
            "measure each design's worst residual vibration over the band of wn and zeta, and "
            "recommend the shortest that keeps it within --tolerance. Writes a run folder "
            "(report.md, sensitivity.png, recommendation.json) and, with --write, a params file."
        ),
    )
    add_recommend_arguments(rec)
    rec.set_defaults(handler=_deferred("shaped_control.recommend_cli", "run"))

    ana = sub.add_parser(
        "analyze",
        help="compute the metrics of recorded bags, side by side, with plots",
        description=(
            "Compute, from each bag alone, the tracking errors of m1 and m2 against the unshaped "
            "and the shaped reference, the residual vibration of m2 (deflection and tool "
            "position), the peak effort and command, the saturation and the shaper's delay; "
            "print them side by side and write paper-style PNG figures. Bags given together "
            "are measured in one shared residual window and over their common duration."
        ),
    )
    ana.add_argument("bags", nargs="+", metavar="BAG", help="MCAP file or rosbag2 folder")
    ana.add_argument(
        "--json", action="store_true", help="print the metrics as JSON keyed by bag path"
    )
    ana.add_argument(
        "--plots",
        metavar="DIR",
        help="folder for the PNGs (default: the folder holding the first bag)",
    )
    ana.add_argument("--no-plots", action="store_true", help="write no figures")
    ana.add_argument(
        "--umax", type=float, default=None, metavar="N",
        help="actuator limit [N] (default: the tighter limit in the bag's run information)",
    )  # fmt: skip
    _add_settle_option(ana)
    ana.set_defaults(handler=_cmd_analyze)

    rep = sub.add_parser(
        "replay",
        help="publish a bag's topics again with their original timing and bytes",
        description=(
            "Publish the recorded topics again, raw CDR bytes unchanged, with their recorded "
            "timing scaled by --rate. Nodes in realtime mode can consume it: e.g. replay only "
            "/reference/shaped to drive a new controller and plant against the same reference."
        ),
    )
    add_replay_arguments(rep)
    rep.set_defaults(handler=_deferred("shaped_control.nodes.replay", "run"))

    rix = sub.add_parser(
        "reindex",
        help="finish a killed recording's files and write its metadata.yaml (ros2 bag reindex)",
        description=(
            "Rewrite each unfinished MCAP file of the bag (a recorder killed by SIGKILL) from "
            "its complete chunks into a finished one, and write metadata.yaml, so that rosbags, "
            "the mcap CLI and rosbag2 open the bag. Finished files are left alone."
        ),
    )
    rix.add_argument("bag", type=Path, help="the bag directory")
    rix.set_defaults(handler=_deferred("shaped_control.bag.reindex", "run"))

    idf = sub.add_parser(
        "identify",
        help="identify the lightly damped modes of recorded runs (commissioning)",
        description=(
            "Estimate the lightly damped modes of each recorded run from its free responses "
            "(the quiet waits after moves): frequency, damping ratio and their uncertainty, "
            "from the controller's effort and the measured x1 (and the accelerometer on the "
            "tool, if recorded). Each mode is classified structural (the model of mass 1 "
            "cannot explain it: what a shaper must cancel) or loop (the feedback's own), "
            "with the signals that saw it; what no signal could show is said, with the "
            "noise floor. Record a run of the commissioning scenario to identify."
        ),
    )
    add_identify_arguments(idf)
    idf.set_defaults(handler=_deferred("shaped_control.identify_cli", "run"))

    com = sub.add_parser(
        "commission",
        help="excite, identify the hidden mode, recommend a shaper, verify it (run folder)",
        description=(
            "The commissioning chain: 1. run the commissioning scenario (short moves and "
            "quiet waits) over the ROS 2 graph, recorded; 2. identify its modes; 3. recommend "
            "a shaper for the structural mode's band, convolved with one for each identified "
            "loop mode (the PID's own pair; multi-mode); 4. run the paper's move with it on the "
            "same machine; 5. compare with the unshaped run, the shaper designed for the "
            "nominal values and, if multi-mode, the structural design alone, in one window, "
            "each shaper's delay beside what it removes. Writes report.md, "
            "commissioned_shaper.yaml (a params file), "
            "figures and summary.json into a new run folder."
        ),
    )
    add_commission_arguments(com)
    com.set_defaults(handler=_deferred("shaped_control.commission", "run"))

    tune = sub.add_parser(
        "tune-pid",
        help="optimal PID gains (the paper's eq. 7) within the force limit, compared honestly",
        description=(
            "Minimise the integral of (x1 - xd)^2 on the reduced-order model (mass 1 alone) or "
            "the full plant, subject to max |F| <= umax, with a global sample and SLSQP from "
            "several starting points; compare the optimum with the scenario's gains (the "
            "paper's P=238, I=186, D=28) on the full plant with its shaper; write a params "
            "file, a Markdown report, a figure and JSON into a new run folder."
        ),
    )
    add_tune_arguments(tune)
    tune.set_defaults(handler=_deferred("shaped_control.tune_cli", "run_tune_pid"))

    register_modes(sub)
    register_sweep(sub)

    prm = sub.add_parser(
        "params",
        help="list every node parameter with unit, default and meaning",
        description="List the parameters of the graph's nodes: unit, default, range, meaning.",
    )
    prm.add_argument("node", nargs="?", help="only this node")
    prm.add_argument("--markdown", action="store_true", help="print a Markdown table (README)")
    prm.set_defaults(handler=_cmd_params)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `shaped-control` and `python -m shaped_control`."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.handler(args))
    except ShapedControlError as error:
        return report(error)
    except BrokenPipeError:  # output piped into `head` and the like: stop quietly
        sys.stderr.close()
        return 0
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        return report(f"{where}{error.strerror or error}")
    except ImportError as error:  # rclpy or a message package: the ROS 2 environment
        from shaped_control.startup import is_ros_import_error, ros_import_message

        if not is_ros_import_error(error):
            raise
        return report(ros_import_message(error))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
