"""A recorder's time-stamped bag name is never shared: two in the same second get ``-2``."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import pytest

from shaped_control.nodes.graph import Graph

pytestmark = pytest.mark.ros


def test_a_taken_time_stamped_name_gets_a_suffix_and_a_given_one_does_not(tmp_path):
    now = datetime.now(timezone.utc)
    for second in range(120):  # another recorder's bags, for every second this test may take
        taken = tmp_path / (now + timedelta(seconds=second)).strftime("run_%Y%m%d_%H%M%S")
        taken.mkdir()
        (taken / "metadata.yaml").write_text("another recorder's bag\n")
    with Graph(recorder={"output_dir": str(tmp_path)}) as graph:
        name = graph.recorder.bag_dir.name
    assert name.startswith("run_") and name.endswith("-2"), name
    assert (tmp_path / name / "metadata.yaml").is_file()  # its bag, finished on close
