"""Column decoding of blocks: the numpy gather equals decoding message by message, and a
block of mixed layouts (which the gather cannot read) gives the same signals."""

import numpy as np
import pytest
import test_analysis as recorded
from test_analysis import SMC_SECTIONS, write_run_bag

from shaped_control import wire
from shaped_control.bag import columns
from shaped_control.bag.analysis import _TOPICS, load_run
from shaped_control.bag.reader import open_bag
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import simulate

SHORT = {
    **SMC_SECTIONS,
    "trajectory": {
        "ros__parameters": {
            "start_delay_s": 0.1,
            "ramp_s": 0.3,
            "wait_s": 1.5,
            "return_s": 0.3,
            "hold_s": 0.2,
        }
    },
}


@pytest.fixture(scope="module")
def run():
    return simulate(Scenario.from_params(SHORT))


@pytest.mark.slow
def test_the_gather_equals_decoding_one_by_one(tmp_path, run):
    write_run_bag(tmp_path / "bag", run)
    reader = open_bag(tmp_path / "bag")
    blocks = list(reader.blocks(_TOPICS))
    assert {b.topic for b in blocks} == set(_TOPICS) and all(len(b.start) > 100 for b in blocks)
    for block in blocks:
        wanted = _TOPICS[block.topic]
        fast = columns.decode_block(block, wanted)
        slow = columns._one_by_one(block, columns._DECODERS[block.type_name], wanted)
        np.testing.assert_array_equal(fast.stamp_ns, slow.stamp_ns)
        np.testing.assert_array_equal(fast.values, slow.values)
        assert not fast.missing.any()
    truth = next(b for b in blocks if b.topic == wire.TRUTH)
    np.testing.assert_array_equal(
        columns.decode_block(truth, _TOPICS[wire.TRUTH]).values[:, 2],
        run.effort_n[: len(truth.start)],
    )


@pytest.mark.slow
def test_a_block_of_mixed_layouts_gives_the_same_signals(tmp_path, run, monkeypatch):
    write_run_bag(tmp_path / "plain", run)
    original = recorded._joints
    count = {"n": 0}

    def swapped(t_ns, names, position=(), velocity=(), effort=()):
        count["n"] += 1
        if list(names) == ["m1", "m2"] and count["n"] % 7 == 0:  # the same joints, the other order
            return original(t_ns, ["m2", "m1"], position[::-1], velocity[::-1], [0.0, effort[0]])
        return original(t_ns, names, position, velocity, effort)

    monkeypatch.setattr(recorded, "_joints", swapped)
    write_run_bag(tmp_path / "mixed", run)
    plain, mixed = load_run(tmp_path / "plain"), load_run(tmp_path / "mixed")
    for name in ("t_s", "raw_pos", "shaped_pos", "x1", "x2", "effort_n"):
        np.testing.assert_array_equal(
            getattr(mixed.signals, name), getattr(plain.signals, name), err_msg=name
        )
    np.testing.assert_array_equal(plain.signals.x2, run.state[:, 2])
