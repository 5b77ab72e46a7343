"""Reading one joint of a JointState topic from a bag, for identification (no rclpy)."""

from __future__ import annotations

import numpy as np
import pytest

from shaped_control.bag.cdr_layouts import joint_state_layout
from shaped_control.bag.joint_states import (
    JointSeries,
    identification_signals,
    read_joint,
    resampled,
)
from shaped_control.bag.writer import BagWriter
from shaped_control.core.errors import BagError


def write_bag(path, rows, names=("a", "b")):
    layout = joint_state_layout(names, len(names), len(names), len(names))
    writer = BagWriter(path)
    writer.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    for stamp_ns, values in rows:
        writer.write("/joint_states", layout.pack(stamp_ns, values), stamp_ns)
    writer.close()
    return path


def test_one_joint_is_read_by_name_in_stamp_order(tmp_path):
    rows = [(2_000_000, [1, 2, 3, 4, 5, 6]), (1_000_000, [7, 8, 9, 10, 11, 12])]
    series = read_joint(write_bag(tmp_path / "bag", rows), "b")
    assert series.t_s.tolist() == [0.001, 0.002]
    assert series.position.tolist() == [8.0, 2.0]
    assert series.velocity.tolist() == [10.0, 4.0]
    assert series.effort.tolist() == [12.0, 6.0]


def test_what_the_bag_lacks_is_named(tmp_path):
    bag = write_bag(tmp_path / "bag", [(0, [1, 2, 3, 4, 5, 6])])
    with pytest.raises(BagError, match="joint='c' is in no message of /joint_states"):
        read_joint(bag, "c")
    with pytest.raises(BagError, match="topic=/states is not in bag"):
        read_joint(bag, "a", topic="/states")


def test_the_reference_moves_until_the_excitation_ends(tmp_path):
    rows = [(k * 1_000_000, [k, 0, 0, 0, 0, 0]) for k in range(10)]
    series = read_joint(write_bag(tmp_path / "bag", rows), "a")
    signals = identification_signals(series, 0.004)
    assert np.diff(signals.shaped_pos[:5]).min() > 0 and np.ptp(signals.shaped_pos[5:]) == 0
    with pytest.raises(BagError, match=r"excitation_end_s=0\.5 is outside the recording of a"):
        identification_signals(series, 0.5)


def test_jittered_stamps_are_resampled_onto_a_uniform_grid_and_gaps_refused():
    rng = np.random.default_rng(0)
    stamps = 0.01 * np.arange(300) + rng.uniform(-0.004, 0.004, 300)
    signal = np.sin(10.0 * stamps)
    series = JointSeries("a", stamps, signal, 10.0 * np.cos(10.0 * stamps), -signal)
    even, note = resampled(series)
    assert np.ptp(np.diff(even.t_s)) < 1e-12 and even.t_s[0] == stamps[0]
    assert even.t_s[-1] <= stamps[-1] and abs(np.diff(even.t_s)[0] - 0.01) < 1e-3
    assert np.max(np.abs(even.position - np.sin(10.0 * even.t_s))) < 0.01  # (w dt)^2 / 8
    assert note.startswith("joint a's stamps are jittered (periods ") and "onto a uniform" in note
    uniform = JointSeries("a", 0.01 * np.arange(5), *np.zeros((3, 5)))
    same, no_note = resampled(uniform)
    assert same is uniform and no_note is None
    gap = JointSeries("a", np.r_[0.01 * np.arange(5), 0.2], *np.zeros((3, 6)))
    with pytest.raises(BagError, match=r"joint='a': a gap of 0\.1600 s .* max_gap_periods=5"):
        resampled(gap)
    twice = JointSeries("a", np.array([0.0, 0.01, 0.01, 0.02]), *np.zeros((3, 4)))
    with pytest.raises(BagError, match=r"two messages share the stamp t=0\.010000 s"):
        resampled(twice)
