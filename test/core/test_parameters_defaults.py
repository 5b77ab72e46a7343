"""The defaults are stated once: every dataclass default equals its row of the parameter table.

The core dataclasses (gains, plant, sensor, trajectory, accelerometer) keep defaults so
that they are usable alone; the parameter table is what the nodes, the simulator and the
README read. Each pair is checked, so neither can drift from the other.
"""

import dataclasses
import enum

from shaped_control.core.controllers import PIDGains, SMCParams
from shaped_control.core.imu import ImuModel
from shaped_control.core.parameters import parameter
from shaped_control.core.plant import SensorModel, TwoMassParams
from shaped_control.core.trajectory import RampWaitReturn

#: Each dataclass, the node whose table rows hold its defaults, and its renamed fields.
CLASSES = [
    (PIDGains, "controller", {}),
    (
        SMCParams,
        "controller",
        {"eta": "smc_eta", "boundary_layer": "smc_boundary_layer", "switching": "smc_switching"},
    ),
    (TwoMassParams, "plant", {}),
    (SensorModel, "plant", {}),
    (RampWaitReturn, "trajectory", {}),
    (ImuModel, "plant", {}),
]


def _plain(value):
    return value.value if isinstance(value, enum.Enum) else value


def _pairs(classes):
    """(dataclass.field, its default, the table's default) for every field with a default."""
    for cls, node, renamed in classes:
        for field in dataclasses.fields(cls):
            if field.default is not dataclasses.MISSING:
                row = parameter(node, renamed.get(field.name, field.name))
                yield f"{cls.__name__}.{field.name}", _plain(field.default), row.default


def test_every_dataclass_default_is_its_table_row():
    pairs = list(_pairs(CLASSES))
    assert len(pairs) >= 30
    assert [name for name, mine, table in pairs if mine != table] == []


def test_the_check_sees_a_drifted_default():
    @dataclasses.dataclass(frozen=True)
    class Drifted:
        kp: float = 239.0
        ki: float = 186.0

    pairs = _pairs([(Drifted, "controller", {})])
    assert [name for name, mine, table in pairs if mine != table] == ["Drifted.kp"]
