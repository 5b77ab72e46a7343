"""What the live view costs the lockstep graph: steps/s without it, with it idle, with a client.

Runs one scenario over the composed graph (no recorder) in three ways, side by side, in
rounds: ``off`` (no live server), ``idle`` (``--live``, no client connected) and
``watched`` (``--live`` with a Foxglove WebSocket client, another process, subscribed to
every topic and reading every frame). Each round runs the three in turn, so that a change
of the machine's load hits all three alike; the table gives the median steps/s of each and
its ratio to ``off``. On a shared machine only the ratios mean something.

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
from shaped_control.config import scenario_path
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.nodes.graph import Graph
from shaped_control.nodes.live import SUBPROTOCOL, LiveServer
from shaped_control.nodes.usage import report
from shaped_control.report import json_text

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


def one_run(mode: str, params: Path, duration_s: float) -> dict[str, float]:
    """One run of the graph in ``mode``: its steps/s (and the frames a client read)."""
    values = {"plant": {"duration_s": duration_s}}
    quiet = ["--ros-args", "--log-level", "warn"]
    if mode == "off":
        with Graph(params, values=values, args=quiet) as graph:
            result = graph.run(wall_timeout_s=600.0)
        return {"steps_per_s": result.cycles_per_s, "frames": 0}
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
            result = graph.run(wall_timeout_s=600.0)
        frames = 0
        if reader is not None:
            server.close()  # the client reads to the end, then sees the connection close
            out, _ = reader.communicate(timeout=60)
            frames = int(out.split()[-1])
    return {"steps_per_s": result.cycles_per_s, "frames": frames}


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
            for mode in MODES:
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
    base = statistics.median(r["steps_per_s"] for r in runs["off"])
    results = {
        mode: {
            "steps_per_s": [round(r["steps_per_s"], 1) for r in runs[mode]],
            "median_steps_per_s": statistics.median(r["steps_per_s"] for r in runs[mode]),
            "ratio_to_off": statistics.median(r["steps_per_s"] for r in runs[mode]) / base,
            "frames_read": [int(r["frames"]) for r in runs[mode]],
        }
        for mode in MODES
    }
    idle_slowdown = 1.0 - results["idle"]["ratio_to_off"]
    if args.json:
        print(
            json_text(
                {
                    "scenario": args.scenario,
                    "duration_s": args.duration_s,
                    "modes": results,
                    "idle_slowdown": idle_slowdown,
                    "idle_bound": IDLE_BOUND,
                }
            )
        )
    else:
        print(f"{'mode':<8} {'median steps/s':>15} {'ratio to off':>13}  runs (steps/s)")
        for mode, row in results.items():
            each = ", ".join(f"{v:.0f}" for v in row["steps_per_s"])
            print(
                f"{mode:<8} {row['median_steps_per_s']:>15.0f} {row['ratio_to_off']:>13.3f}  {each}"
            )
        verdict = "within" if idle_slowdown <= IDLE_BOUND else "OVER"
        print(
            f"\nidle live server: {100 * idle_slowdown:.1f} % slower than off ({verdict} the "
            f"{100 * IDLE_BOUND:.0f} % bound); frames the client read: "
            f"{results['watched']['frames_read']}"
        )
    return 0 if idle_slowdown <= IDLE_BOUND else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
