"""`commission --robot` end to end: the MuJoCo crane commissioned from its trolley alone.

Two processes over DDS, as a user runs them: the ``mujoco_plant`` node (the crane, lockstep
on its own /clock at 100 Hz: it steps once per command, so the run is deterministic) and
``shaped-control commission --robot``. The client excites the trolley within the limits
given, identifies the swing from the trolley's effort and position, writes the command
shaper's params and verifies them on the same move. Checked: the frequency against the
payload truth (issue 20: within 2 %), the residual swing cut (>= 90 %, one window), every
command the bags recorded on the command topic within the limits (and, by the plant's step
count, no command reached it unrecorded), and the params file taken by a real command
shaper node.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from node_helpers import commission_plant

from shaped_control.bag.joint_states import read_joint
from shaped_control.bag.reader import open_bag
from shaped_control.config import ROS_PARAMETERS
from shaped_control.core.joint_shapers import COMMAND_SHAPER
from shaped_control.nodes.command_shaper import CommandShaperNode
from shaped_control.nodes.mujoco_messages import read_commands
from shaped_control.nodes.params import values_as_overrides
from shaped_control.nodes.spin import RosProcess

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DT_S = 0.01
SPAN, V_MAX, A_MAX = (-1.0, 1.5), 0.5, 1.0
COMMANDS = "/mujoco_plant/commands"


def commission(tmp_path) -> dict:
    return commission_plant(
        ["mode:=lockstep", f"control_period_s:={DT_S}"],
        ["--joint", "trolley", "--joints", "trolley,hoist", "--controller", "mujoco_plant",
         "--span", *map(str, SPAN), "--max-velocity", str(V_MAX),
         "--max-acceleration", str(A_MAX), "--sample-period", str(DT_S),
         "--excitation-distance", "0.2", "--move-distance", "0.5", "--umax", "400",
         "--max-wn", "20", "--out", str(tmp_path)],
    )  # fmt: skip


def commands(bag: str) -> np.ndarray:
    return np.array([read_commands(m.data) for m in open_bag(bag).messages([COMMANDS])])


def test_the_crane_is_commissioned_from_the_trolley_within_its_limits(tmp_path):
    summary = commission(tmp_path)
    excitation, verification = summary["excitation"], summary["verification"]
    print(json.dumps({"excitation": excitation, "rows": verification["rows"]}, indent=1))
    assert abs(excitation["wd_error"]) <= 0.02
    rows = {row["run"]: row for row in verification["rows"]}
    assert set(rows) == {"zvd", "zv", "unshaped"}
    for name in ("zvd", "zv"):
        assert rows[name]["reduction"] >= 0.90 and rows[name]["delay_s"] > 0.0
    assert verification["signal"].startswith("payload horizontal position (truth)")

    sent = np.concatenate([commands(excitation["bag"]), commands(verification["bag"])])
    trolley, hoist = sent[:, 0], sent[:, 1]
    assert len(commands(excitation["bag"])) == excitation["samples"]
    # the plant steps once per command it takes: its last state's time counts every command
    # that reached it, so none reached it outside the bags checked here
    last_s = read_joint(verification["bag"], "trolley").t_s[-1]
    assert round(last_s / DT_S) == len(sent)
    assert SPAN[0] <= trolley.min() and trolley.max() <= SPAN[1]
    assert np.max(np.abs(np.diff(trolley))) / DT_S <= V_MAX
    assert np.max(np.abs(np.diff(trolley, 2))) / DT_S**2 <= A_MAX * (1 + 1e-9)
    assert np.ptp(hoist) == 0.0  # the other joint held where it was

    (folder,) = tmp_path.iterdir()
    report = (folder / "report.md").read_text()
    assert "## Verification" in report and "| zvd | 2.020 |" in report
    assert json.loads((folder / "summary.json").read_text()) == summary
    text = (folder / "commissioned_shaper.yaml").read_text()
    section = yaml.safe_load(text)[COMMAND_SHAPER][ROS_PARAMETERS]
    flat = {k: v for k, v in section.items() if not isinstance(v, dict)}
    flat.update({f"{j}.{k}": v for j in section["joints"] for k, v in section[j].items()})
    process = RosProcess(["test"])
    try:
        node = CommandShaperNode(
            context=process.context, parameter_overrides=values_as_overrides(flat)
        )
        assert node.output_topic == COMMANDS and node.joints == ("trolley", "hoist")
        node.destroy_node()
    finally:
        process.close()
