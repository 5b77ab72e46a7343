"""The live view over a real WebSocket: a Foxglove client sees the run as it happens.

A client of the Foxglove WebSocket protocol (the ``websockets`` package, nothing of
foxglove's) connects to the graph's live server, reads serverInfo and the channel
advertisements, subscribes to /plant/truth and decodes the messageData frames with
``rosbags`` from the advertised schema alone. The run is recorded at the same time, so the
forwarded bytes can be compared with the bag's, message by message.
"""

from __future__ import annotations

import json
import os
import re
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import websockets
from node_helpers import SHORT_TRAJECTORY, WAIT_S, write_params
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from websockets.sync.client import connect

from shaped_control import wire
from shaped_control.bag.reader import open_bag
from shaped_control.bag.schemas import message_definition
from shaped_control.core.errors import ConfigError
from shaped_control.nodes.graph import Graph, GraphResult
from shaped_control.nodes.live import SUBPROTOCOL, LiveServer

pytestmark = pytest.mark.ros

CONFIG = Path(__file__).resolve().parents[2] / "config"
VALUES = {"trajectory": SHORT_TRAJECTORY, "plant": {"duration_s": 1.5}}
STEPS = 1500
MESSAGE_DATA = 0x01  # the binary opcode of a messageData frame


class Client:
    """A Foxglove WebSocket client in a thread: subscribes to ``topics``, keeps every frame."""

    def __init__(self, port: int, topics: tuple[str, ...]) -> None:
        self.port = port
        self.topics = topics
        self.server_info: dict = {}
        self.channels: dict[str, dict] = {}  # topic -> advertised channel
        self.frames: list[tuple[int, int, bytes]] = []  # (subscription id, log time, payload)
        self.subprotocol = ""
        self.subscribed = threading.Event()
        self.stop = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            offered = ["foxglove.websocket.v1", SUBPROTOCOL]
            with connect(f"ws://127.0.0.1:{self.port}", subprotocols=offered) as ws:
                self.subprotocol = ws.subprotocol
                self.server_info = json.loads(ws.recv(timeout=WAIT_S))
                while not set(self.topics) <= self.channels.keys():
                    advertised = json.loads(ws.recv(timeout=WAIT_S))
                    assert advertised["op"] == "advertise", advertised
                    self.channels.update({c["topic"]: c for c in advertised["channels"]})
                wanted = [
                    {"id": i, "channelId": self.channels[t]["id"]}
                    for i, t in enumerate(self.topics)
                ]
                ws.send(json.dumps({"op": "subscribe", "subscriptions": wanted}))
                self.subscribed.set()
                while not self.stop.is_set():
                    try:
                        frame = ws.recv(timeout=0.1)
                    except TimeoutError:
                        continue
                    if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                        subscription, log_time = struct.unpack_from("<IQ", frame, 1)
                        self.frames.append((subscription, log_time, frame[13:]))
        except websockets.ConnectionClosed:
            pass
        except BaseException as error:
            self.error = error
            self.subscribed.set()

    def close(self) -> None:
        self.stop.set()
        self._thread.join(timeout=WAIT_S)
        assert self.error is None, self.error

    def wait_for(self, count: int, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while len(self.frames) < count and time.monotonic() < deadline:
            time.sleep(0.02)


def decoder(channel: dict):
    """A function decoding a payload of ``channel`` from its advertised schema alone."""
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
    return lambda payload: store.deserialize_cdr(payload, channel["schemaName"])


def spin_until(graph: Graph, done, timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        graph.spin_once(0.01)
    return done()


@pytest.fixture(scope="module")
def watched(tmp_path_factory) -> tuple[GraphResult, Client, Path]:
    folder = tmp_path_factory.mktemp("live")
    recorder = {"output_dir": str(folder), "run_name": "bag"}
    with LiveServer(port=0) as server:
        with Graph(CONFIG / "pid_zv.yaml", values=VALUES, recorder=recorder, live=server) as graph:
            client = Client(server.port, (wire.TRUTH,))
            assert client.subscribed.wait(WAIT_S), "the client never subscribed"
            assert spin_until(graph, lambda: wire.TRUTH in graph.live.serving)
            result = graph.run(wall_timeout_s=WAIT_S)
            client.wait_for(len(result.t_s), timeout_s=WAIT_S)
            forwarded = dict(graph.live.forwarded)
        client.close()
    assert result.finished
    assert forwarded == {wire.TRUTH: len(result.t_s)}  # the bridge serves what is subscribed only
    return result, client, folder / "bag"


def test_the_server_says_who_it_is_and_advertises_every_topic_with_the_bags_schemas(watched):
    _, client, bag = watched
    # foxglove-sdk speaks the v1 protocol under its new name: offered both, it picks that one
    assert client.subprotocol == SUBPROTOCOL == "foxglove.sdk.v1"
    assert client.server_info["op"] == "serverInfo"
    assert client.server_info["name"] == "shaped_control"
    assert set(client.channels) == set(wire.TOPIC_TYPES)
    recorded = open_bag(bag).topics()
    for topic, channel in client.channels.items():
        assert channel["encoding"] == "cdr"
        assert channel["schemaEncoding"] == "ros2msg"
        assert channel["schemaName"] == wire.TOPIC_TYPES[topic]
        assert channel["schema"] == message_definition(channel["schemaName"])
        if topic in recorded:
            assert channel["schema"] == recorded[topic].definition, topic


def test_the_client_decodes_every_step_of_the_truth_and_it_is_the_run(watched):
    result, client, _ = watched
    assert {subscription for subscription, _, _ in client.frames} == {0}
    decode = decoder(client.channels[wire.TRUTH])
    messages = [decode(payload) for _, _, payload in client.frames]
    stamps = np.array(
        [m.header.stamp.sec * wire.NS_PER_S + m.header.stamp.nanosec for m in messages]
    )
    log_times = np.array([log_time for _, log_time, _ in client.frames])
    assert len(messages) == len(result.t_s) == STEPS  # none lost between the graph and the client
    assert np.all(np.diff(stamps) > 0)
    np.testing.assert_array_equal(log_times, stamps)  # log time = the message's own (sim) stamp
    np.testing.assert_array_equal(stamps / wire.NS_PER_S, result.t_s)
    np.testing.assert_array_equal([m.position[0] for m in messages], result.x1)
    np.testing.assert_array_equal([m.position[1] for m in messages], result.x2)
    np.testing.assert_array_equal([m.effort[0] for m in messages], result.effort_n)
    assert all(list(m.name) == [wire.M1, wire.M2] for m in messages)


def test_the_payloads_are_the_bytes_the_recorder_wrote(watched):
    _, client, bag = watched
    recorded = [m.data for m in open_bag(bag).messages([wire.TRUTH])]
    assert [payload for _, _, payload in client.frames] == recorded


def test_with_no_client_the_graph_gets_no_extra_subscriber(capfd):
    with (
        LiveServer(port=0) as server,
        Graph(CONFIG / "pid_zv.yaml", values=VALUES, live=server) as graph,
    ):
        result = graph.run(wall_timeout_s=WAIT_S)
        assert result.finished and len(result.t_s) == STEPS
        assert graph.live.serving == frozenset() and graph.live.forwarded == {}
        for topic in wire.TOPIC_TYPES:
            nodes = {info.node_name for info in graph.plant.get_subscriptions_info_by_topic(topic)}
            assert "live" not in nodes, topic


def test_a_client_that_offers_only_the_old_subprotocol_name_is_refused():
    # What an old Foxglove or Lichtblick app meets: the SDK's server accepts foxglove.sdk.v1 only.
    with LiveServer(port=0) as server, pytest.raises(websockets.InvalidStatus, match="400"):
        connect(f"ws://127.0.0.1:{server.port}", subprotocols=["foxglove.websocket.v1"])


def test_a_port_in_use_or_out_of_range_is_one_clear_error():
    with LiveServer(port=0) as server, pytest.raises(ConfigError) as refused:
        LiveServer(port=server.port)
    assert re.fullmatch(
        rf"live: cannot serve on 127.0.0.1:{server.port}: .*in use.*", str(refused.value)
    )
    with pytest.raises(ConfigError, match=r"port=65536 is out of range"):
        LiveServer(port=65536)


@pytest.mark.slow
def test_the_live_executable_serves_a_graph_of_another_process(tmp_path, capfd):
    params = write_params(tmp_path / "short.yaml", VALUES)
    command = [sys.executable, "-m", "shaped_control.nodes.live", "--port", "0"]
    live = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    try:
        line = ""
        while "live view:" not in line:
            line = live.stderr.readline()
            assert line, "live ended before it said where it serves"
        port = int(re.search(r"ws://localhost:(\d+)", line)[1])
        client = Client(port, (wire.CLOCK,))
        assert client.subscribed.wait(WAIT_S)
        with Graph(params, values={"plant": {"duration_s": 3.0}}) as graph:
            # the graph waits for the subscribers it has discovered (the live process's)
            def served() -> bool:
                infos = graph.plant.get_subscriptions_info_by_topic(wire.CLOCK)
                return "live" in {i.node_name for i in infos}

            assert spin_until(graph, served, WAIT_S)
            result = graph.run(wall_timeout_s=WAIT_S)
        client.wait_for(len(result.t_s), timeout_s=WAIT_S)
        client.close()
    finally:
        live.send_signal(signal.SIGINT)
        assert live.wait(timeout=WAIT_S) == 0
    decode = decoder(client.channels[wire.CLOCK])
    stamps = [
        decode(p).clock.sec * wire.NS_PER_S + decode(p).clock.nanosec for _, _, p in client.frames
    ]
    # the graph waited for the live process to match: every step reached the client
    assert len(stamps) >= len(result.t_s), (len(stamps), len(result.t_s))
    assert np.all(np.diff(stamps) > 0)
    assert set(np.array(stamps) / wire.NS_PER_S) <= set(result.t_s) | {result.t_s[-1] + 0.001}


def run_live(*argv: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "shaped_control.nodes.live", *argv]
    return subprocess.run(
        command, capture_output=True, text=True, timeout=WAIT_S, env=env, check=False
    )


@pytest.mark.slow
def test_live_help_says_what_it_serves_and_starts_nothing():
    done = run_live("--help")
    assert done.returncode == 0 and done.stderr == ""
    assert "Foxglove WebSocket protocol" in done.stdout and "--port" in done.stdout
    assert all(topic in done.stdout for topic in wire.TOPIC_TYPES)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["--port", "70000"],
            "error: port=70000 is out of range for live: expected 0 <= port <= 65535",
        ),
        (["--port", "http"], "error: argument --port: invalid int value: 'http'"),
        (
            ["--address", "no.such.host.invalid"],
            "error: live: cannot serve on no.such.host.invalid:8765",
        ),
    ],
)
@pytest.mark.slow
def test_a_bad_port_or_address_is_one_line_and_status_2(argv, message):
    done = run_live(*argv)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(message) and done.stderr.count("\n") == 1, done.stderr


@pytest.mark.slow
def test_without_foxglove_sdk_it_says_what_to_install(tmp_path):
    fake = tmp_path / "fake" / "foxglove"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(
        'raise ImportError("No module named foxglove", name="foxglove")\n'
    )
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": f"{fake.parent}{os.pathsep}{root}"}
    done = run_live("--port", "0", env=env)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("error: the live view needs the foxglove-sdk package")
    assert "pip install foxglove-sdk" in done.stderr and done.stderr.count("\n") == 1


@pytest.mark.slow
def test_run_live_serves_every_scenario_and_refuses_offline(tmp_path):
    params = write_params(tmp_path / "short.yaml", VALUES)
    command = [
        sys.executable,
        "-m",
        "shaped_control",
        "run",
        str(params),
        "--out",
        str(tmp_path / "runs"),
    ]
    done = subprocess.run(
        [*command, "--live", "0"], capture_output=True, text=True, timeout=WAIT_S, check=False
    )
    assert done.returncode == 0, done.stderr
    assert re.search(r"^live view: ws://localhost:\d+ \(Foxglove", done.stderr, re.M), done.stderr
    assert len(list((tmp_path / "runs").glob("*/short/short_bag/metadata.yaml"))) == 1
    refused = subprocess.run(
        [*command, "--live", "--offline"],
        capture_output=True,
        text=True,
        timeout=WAIT_S,
        check=False,
    )
    assert refused.returncode == 2
    assert refused.stderr == "error: --live serves the ROS 2 graph's topics: leave out --offline\n"


@pytest.mark.slow
def test_a_parameter_for_live_is_refused_it_has_none():
    done = run_live("--port", "0", "--ros-args", "-p", "port:=9000")
    assert done.returncode == 2, done.stderr
    assert done.stderr == (
        "error: live.port is not a parameter of live: it has none; its options are --port and --address\n"
    )


def test_graph_waits_for_a_client_and_it_sees_the_run_from_step_0(tmp_path):
    params = write_params(tmp_path / "short.yaml", VALUES)
    command = [sys.executable, "-m", "shaped_control.nodes.graph", "--live", "0"]
    command += ["--wait-for-client", str(WAIT_S), "--ros-args", "--params-file", str(params)]
    graph = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = graph.stderr.readline()
        assert line.startswith("live view: waiting up to 300 s for a client to subscribe at"), line
        client = Client(int(re.search(r"ws://localhost:(\d+)", line)[1]), (wire.CLOCK,))
        assert client.subscribed.wait(WAIT_S)
        said = [graph.stderr.readline() for _ in range(2)]  # the bridge's log line, then this
        assert "live view: a client subscribed (/clock): starting\n" in said, said
        out, err = graph.communicate(timeout=WAIT_S)
        client.wait_for(1, timeout_s=WAIT_S)
        client.close()
    finally:
        graph.kill()
        graph.wait()
    assert graph.returncode == 0, err
    assert out.startswith(f"{STEPS} steps to t=1.499 s"), out
    decode = decoder(client.channels[wire.CLOCK])
    ticks = [decode(frame[2]).clock for frame in client.frames]
    # the client saw the run from its first step on, every tick in order: a prefix of the
    # run (the graph may end before its last frames reach a client: the tail is not judged)
    assert [(t.sec, t.nanosec) for t in ticks] == [
        divmod(k * 1_000_000, 1_000_000_000) for k in range(len(ticks))
    ]
    assert 0 < len(ticks) <= STEPS + 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--live", "0", "--wait-for-client", "0.2"], "no client in 0.2 s: starting without one"),
        (["--wait-for-client"], "error: --wait-for-client waits for a client of the live view"),
        (["--live", "0", "--wait-for-client", "-1"], "'-1' is out of range: expected 0 < seconds"),
    ],
)
def test_wait_for_client_is_bounded_and_checked(tmp_path, argv, message):
    params = write_params(tmp_path / "short.yaml", VALUES)
    command = [sys.executable, "-m", "shaped_control.nodes.graph", *argv]
    done = subprocess.run(
        [*command, "--ros-args", "--params-file", str(params)],
        capture_output=True, text=True, timeout=WAIT_S, check=False,
    )  # fmt: skip
    assert message in done.stderr, done.stderr
    assert done.returncode == (0 if "starting" in message else 2), done.stderr
