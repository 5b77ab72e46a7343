"""What the live view costs the lockstep graph: steps/s without it, with it idle, with a client.

Runs one scenario over the composed graph (no recorder) in three ways, side by side, in
rounds: ``off`` (no live server), ``idle`` (``--live``, no client connected) and
``watched`` (``--live`` with a Foxglove WebSocket client, another process, subscribed to
every topic and reading every frame). Each round runs the three in turn (a different one
first in each round), so that a change of the machine's load hits all three alike. Two
measures per run: the wall-clock steps/s, and the graph process's CPU time per step (its
own threads and the WebSocket server's; the client's process is not counted, as
Foxglove's would not be). The table gives the median of each and the median of the
per-round ratios to ``off``. On a shared machine only the ratios mean something, and the
CPU time much more steadily than the wall time.

``python scripts/bench_live.py [--scenario pid_zv] [--rounds 3] [--duration-s 5] [--json]``
with the project's environment (``source scripts/env.sh``). Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's package

from shaped_control import wire
from shaped_control.commands._shared.output import json_text
from shaped_control.config import scenario_path
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.nodes.graph import Graph
from shaped_control.nodes.live import SUBPROTOCOL, LiveServer
from shaped_control.nodes.usage import report

MODES = ("off", "idle", "watched")
#: The issue's bound: live serving with no client may slow the graph by at most this.
IDLE_BOUND = 0.15


def client(port: int) -> None:
    """Subscribe to every channel of the server on ``port``; read frames until it closes."""
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    with connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]) as ws:
        ws.recv(timeout=10)  # serverInfo
        channels: list[dict] = []
        while len(channels) < len(wire.TOPIC_TYPES):
            channels += json.loads(ws.recv(timeout=10)).get("channels", [])
        wanted = [{"id": i, "channelId": c["id"]} for i, c in enumerate(channels)]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
        print("subscribed", flush=True)
        frames = 0
        try:
            while True:
                ws.recv()
                frames += 1
        except ConnectionClosed:
            print(f"frames {frames}", flush=True)


def timed_run(graph: Graph) -> dict[str, float]:
    """Run ``graph``: steps/s (wall) and CPU microseconds per step of this process."""
    cpu = time.process_time()
    result = graph.run(wall_timeout_s=600.0)
    cpu = time.process_time() - cpu
    steps = len(result.t_s)
    return {"steps_per_s": result.cycles_per_s, "cpu_us_per_step": 1e6 * cpu / steps}


def one_run(mode: str, params: Path, duration_s: float) -> dict[str, float]:
    """One run of the graph in ``mode``: its rates (and the frames a client read)."""
    values = {"plant": {"duration_s": duration_s}}
    quiet = ["--ros-args", "--log-level", "warn"]
    if mode == "off":
        with Graph(params, values=values, args=quiet) as graph:
            return {**timed_run(graph), "frames": 0}
    with LiveServer(port=0) as server:
        with Graph(params, values=values, args=quiet, live=server) as graph:
            reader = None
            if mode == "watched":
                command = [sys.executable, __file__, "--client", str(server.port)]
                reader = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
                if reader.stdout.readline().strip() != "subscribed":
                    raise ShapedControlError("the benchmark's client did not subscribe")
                deadline = time.monotonic() + 10.0
                while graph.live.serving != set(wire.TOPIC_TYPES):
                    if time.monotonic() > deadline:
                        raise ShapedControlError("the bridge did not serve every topic in 10 s")
                    graph.spin_once(0.01)
            measured = timed_run(graph)
        frames = 0
        if reader is not None:
            server.close()  # the client reads to the end, then sees the connection close
            out, _ = reader.communicate(timeout=60)
            frames = int(out.split()[-1])
    return {**measured, "frames": frames}


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--scenario", default="pid_zv", help="scenario name or params file (default pid_zv)"
    )
    parser.add_argument(
        "--rounds", type=int, default=3, help="rounds of the three runs (default 3)"
    )
    parser.add_argument(
        "--duration-s", type=float, default=5.0, help="sim time of each run, s (default 5)"
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--client", type=int, metavar="PORT", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.rounds < 1:
        raise ConfigError(f"--rounds {args.rounds} must be at least 1")
    if not 0.5 <= args.duration_s <= 3600.0:
        raise ConfigError(f"--duration-s {args.duration_s:g} is out of range: expected 0.5 to 3600")
    return args


def main(argv: list[str]) -> int:
    try:
        args = parse_args(argv)
        if args.client is not None:
            client(args.client)
            return 0
        params = scenario_path(args.scenario)
        runs: dict[str, list[dict[str, float]]] = {mode: [] for mode in MODES}
        for round_index in range(1, args.rounds + 1):
            turn = (round_index - 1) % len(MODES)  # each mode goes first in turn
            for mode in MODES[turn:] + MODES[:turn]:
                print(
                    f"[round {round_index}/{args.rounds}] {mode}: ...",
                    end="",
                    file=sys.stderr,
                    flush=True,
                )
                runs[mode].append(one_run(mode, params, args.duration_s))
                print(f" {runs[mode][-1]['steps_per_s']:.0f} steps/s", file=sys.stderr, flush=True)
    except ShapedControlError as error:
        return report(error)
    results = summarise(runs)
    idle_slowdown = 1.0 - results["idle"]["steps_ratio_to_off"]
    idle_cpu = results["idle"]["cpu_ratio_to_off"] - 1.0
    if args.json:
        summary = {"scenario": args.scenario, "duration_s": args.duration_s, "modes": results}
        summary |= {"idle_slowdown": idle_slowdown, "idle_cpu_increase": idle_cpu}
        print(json_text(summary | {"idle_bound": IDLE_BOUND}))
    else:
        print(table(results))
        verdict = "within" if max(idle_slowdown, idle_cpu) <= IDLE_BOUND else "OVER"
        print(
            f"\nidle live server: {100 * idle_slowdown:.1f} % fewer steps/s, "
            f"{100 * idle_cpu:.1f} % more CPU per step than off ({verdict} the "
            f"{100 * IDLE_BOUND:.0f} % bound); frames the client read: "
            f"{results['watched']['frames_read']}"
        )
    return 0 if max(idle_slowdown, idle_cpu) <= IDLE_BOUND else 1


def summarise(runs: dict[str, list[dict[str, float]]]) -> dict[str, dict[str, object]]:
    """Per mode: the runs, their medians and the medians of the per-round ratios to off."""
    off = runs["off"]
    results: dict[str, dict[str, object]] = {}
    for mode in MODES:
        rows = runs[mode]
        results[mode] = {
            "steps_per_s": [round(r["steps_per_s"], 1) for r in rows],
            "cpu_us_per_step": [round(r["cpu_us_per_step"], 1) for r in rows],
            "median_steps_per_s": statistics.median(r["steps_per_s"] for r in rows),
            "median_cpu_us_per_step": statistics.median(r["cpu_us_per_step"] for r in rows),
            "steps_ratio_to_off": statistics.median(
                r["steps_per_s"] / o["steps_per_s"] for r, o in zip(rows, off, strict=True)
            ),
            "cpu_ratio_to_off": statistics.median(
                r["cpu_us_per_step"] / o["cpu_us_per_step"] for r, o in zip(rows, off, strict=True)
            ),
            "frames_read": [int(r["frames"]) for r in rows],
        }
    return results


def table(results: dict[str, dict[str, object]]) -> str:
    """The summary table: medians and ratios to off, per mode."""
    lines = [
        f"{'mode':<8} {'steps/s':>8} {'ratio':>6} {'CPU us/step':>12} {'ratio':>6}  runs (steps/s)"
    ]
    for mode, row in results.items():
        each = ", ".join(f"{v:.0f}" for v in row["steps_per_s"])
        lines.append(
            f"{mode:<8} {row['median_steps_per_s']:>8.0f} {row['steps_ratio_to_off']:>6.3f} "
            f"{row['median_cpu_us_per_step']:>12.0f} {row['cpu_ratio_to_off']:>6.3f}  {each}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
