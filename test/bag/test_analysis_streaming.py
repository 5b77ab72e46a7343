"""A long bag is joined as it is read and measured a chunk at a time.

The same signals as joining the whole bag (bit for bit), the same metrics as the
whole-array path (maxima, counts and windows exact, root mean squares to 1e-12
relative), the figures' samples keep every plotted line's extremes, and the memory does
not grow with the bag's length (counted by tracemalloc, not timed).
"""

import json
import tracemalloc
from dataclasses import replace

import numpy as np
import pytest

from bench.analysis import make_bag
from shaped_control.bag import analysis
from shaped_control.bag.analysis import SignalStore, load_run
from shaped_control.cli import main
from shaped_control.commands import analyze
from shaped_control.core.chunked_metrics import chunked_compare_metrics, chunked_compute_metrics
from shaped_control.core.errors import ConfigError
from shaped_control.core.metrics import compare_metrics, compute_metrics

RMS = {"rms_error", "rms_error_shaped"}


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """A 20 s bag at 1 kHz (20,000 steps) as the bench makes its long ones."""
    path = tmp_path_factory.mktemp("streaming") / "run"
    make_bag(path, 20.0)
    return path


def _whole_run(path):
    reader, truncated = analysis._open(path)
    return analysis._whole(reader, path, None, truncated)


def test_a_bag_in_stamp_order_is_joined_as_it_is_read_with_the_signals_of_the_whole(
    bag, monkeypatch
):
    whole = _whole_run(bag)
    monkeypatch.setattr(analysis, "_SEGMENT_SAMPLES", 997)  # many segments, cut anywhere

    def refused(*_):
        raise AssertionError("joined whole")

    with monkeypatch.context() as patch:
        patch.setattr(analysis, "_whole", refused)
        streamed = load_run(bag)
    assert len(streamed.store) == len(whole.store) == 20_000
    for name in ("t_s", "raw_pos", "shaped_pos", "x1", "x2", "effort_n", "command_n"):
        assert np.array_equal(getattr(streamed.signals, name), getattr(whole.signals, name))
    assert (streamed.notes, streamed.dropped_samples) == (whole.notes, whole.dropped_samples)
    assert streamed.store.last_s == pytest.approx(19.999, abs=1e-12)


def _differences(full, chunked):
    """Each metric whose chunked value is not the full one (RMS: beyond 1e-12 relative)."""
    wrong = []
    for group, values in full.to_dict().items():
        other = chunked.to_dict()[group]
        for key, value in values.items() if isinstance(values, dict) else [("", values)]:
            got = other[key] if key else other
            if key in RMS:
                if abs(got - value) > 1e-12 * abs(value):
                    wrong.append((group, key, value, got))
            elif got != value:
                wrong.append((group, key, value, got))
    return wrong


def _every(signals, stride):
    """Every ``stride``-th sample of ``signals``."""
    return replace(signals, **{name: getattr(signals, name)[::stride] for name in analysis._STORED})


@pytest.mark.parametrize(("rows", "stride"), [(5, 20), (4096, 1), (1_000_000, 1)])
def test_chunked_metrics_equal_the_whole_arrays(bag, rows, stride):
    signals = _every(load_run(bag).signals, stride)
    saturating = replace(signals, umax_n=0.5 * float(np.max(np.abs(signals.effort_n))))
    cut = replace(  # a shorter run: the common duration ends with it
        saturating,
        **{
            name: getattr(saturating, name)[: len(signals.t_s) * 3 // 4]
            for name in analysis._STORED
        },
    )
    for settle in (0.0, 0.5):
        for run in (signals, saturating):
            chunked = chunked_compute_metrics(_Chunks(run, rows), settle)
            assert not _differences(compute_metrics(run, settle), chunked)
        full = compare_metrics({"a": signals, "b": cut}, settle)
        chunked = chunked_compare_metrics(
            {"a": _Chunks(signals, rows), "b": _Chunks(cut, rows)}, settle
        )
        for name in full:
            assert not _differences(full[name], chunked[name])
    assert compute_metrics(saturating).effort.saturated_ms > 0


class _Chunks:
    """RunSignals handed out ``rows`` at a time."""

    def __init__(self, signals, rows):
        self.signals, self.rows = signals, rows
        self.umax_n, self.has_command = signals.umax_n, signals.command_n is not None

    def __len__(self):
        return len(self.signals.t_s)

    def chunks(self):
        store = SignalStore.of(self.signals)
        yield from store.chunks(self.rows)


def test_chunked_metrics_refuse_what_the_whole_arrays_refuse(bag):
    signals = load_run(bag).signals
    still = replace(signals, raw_pos=np.zeros_like(signals.raw_pos))
    late = replace(signals, shaped_pos=signals.shaped_pos - 1.0)
    for run in (still, late):
        with pytest.raises(ConfigError) as full:
            compute_metrics(run)
        with pytest.raises(ConfigError) as chunked:
            chunked_compute_metrics(_Chunks(run, 333))
        assert str(chunked.value) == str(full.value)
    with pytest.raises(ConfigError) as full:
        compute_metrics(signals, settle_s=100.0)
    with pytest.raises(ConfigError) as chunked:
        chunked_compute_metrics(_Chunks(signals, 333), settle_s=100.0)
    assert str(chunked.value) == str(full.value)


def test_a_long_run_figures_keep_every_plotted_lines_extremes(bag):
    store = load_run(bag).store
    full = store.load()
    drawn = analyze.figure_signals(store, buckets=50)
    assert len(drawn.t_s) <= 50 * 14
    assert drawn.t_s[0] == full.t_s[0] and drawn.t_s[-1] == full.t_s[-1]
    assert np.all(np.diff(drawn.t_s) > 0)
    for line in (
        lambda s: s.x2 - s.x1, lambda s: s.x1 - s.raw_pos, lambda s: s.x2 - s.shaped_pos,
        lambda s: np.abs(s.effort_n),
    ):  # fmt: skip
        assert np.max(line(drawn)) == np.max(line(full))
        assert np.min(line(drawn)) == np.min(line(full))


def test_analyze_of_a_long_bag_streams_with_the_same_report(bag, monkeypatch, capsys, tmp_path):
    assert main(["analyze", str(bag), "--json", "--no-plots"]) == 0
    short = json.loads(capsys.readouterr().out)
    monkeypatch.setattr(analyze, "LONG_RUN_SAMPLES", 1_000)
    assert main(["analyze", str(bag), "--json", "--plots", str(tmp_path)]) == 0
    long = json.loads(capsys.readouterr().out)
    assert (tmp_path / "run_analysis.png").stat().st_size > 10_000
    assert long.keys() == short.keys()
    for key in short:
        flat_short, flat_long = _flat(short[key]), _flat(long[key])
        for name, value in flat_short.items():
            assert flat_long[name] == pytest.approx(value, rel=1e-12, abs=0.0), name


def _flat(tree, prefix=""):
    if isinstance(tree, dict):
        return {k: v for key, sub in tree.items() for k, v in _flat(sub, f"{prefix}.{key}").items()}
    if isinstance(tree, list):
        return {k: v for i, sub in enumerate(tree) for k, v in _flat(sub, f"{prefix}[{i}]").items()}
    return {prefix: tree}


@pytest.mark.slow  # making the bag of 200,000 steps takes seconds
def test_the_memory_of_a_long_analysis_does_not_grow_with_the_bag(tmp_path):
    """200,000 steps: the old whole-bag join held about 0.25 KB a step (50 MB here).

    What is kept of the run's length: the store, on disk (56 B a step), and the sample
    steps for their median (8 B a step, 1.6 MB here). The rest is a segment's and a chunk's.
    """
    path = tmp_path / "long"
    make_bag(path, 200.0)
    tracemalloc.start()
    try:
        run = load_run(path)
        chunked_compute_metrics(run.store)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    steps = len(run.store)
    assert steps == 200_000
    assert peak < 12e6 < steps * 250 / 4


def _columns(stamps, width):
    stamps = np.asarray(stamps, dtype=np.int64)
    values = np.ones((len(stamps), width))
    return analysis.Columns(stamps, values, np.zeros_like(values, dtype=bool))


def test_a_sample_later_than_its_slack_makes_the_bag_joined_whole(monkeypatch):
    monkeypatch.setattr(analysis, "_SEGMENT_SAMPLES", 10)
    topics = (*analysis._TOPICS, "/plant/effort", "/controller/saturation")
    segments = analysis._Segments("bag", topics, SignalStore(1.0, True), slack_ns=5)
    for topic in topics[:-1]:
        segments.add(topic, _columns(range(20), len(analysis._WANTED[topic])))
    assert segments.done == 19 - 5 and len(segments.store) == 14
    segments.add("/controller/saturation", _columns([16], 1))  # late, within the slack
    with pytest.raises(analysis._NotStreamedError):
        segments.add("/controller/saturation", _columns([13], 1))  # already joined
