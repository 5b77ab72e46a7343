"""The work of `identify`: one bag's modes, every failure one line naming the bag."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from shaped_control.bag.identification import load_identification
from shaped_control.bag.joint_states import (
    JOINT_STATES,
    identification_signals,
    read_imu,
    read_joint,
)
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.core.identify import Identification, IdentificationSignals, identify


@dataclass(frozen=True)
class JointSource:
    """One joint of a ``sensor_msgs/JointState`` topic, and what such a bag cannot say.

    ``excitation_end_s``: when the excitation ended (the free response after it is
    fitted; a JointState bag holds no reference). ``umax_n``: the actuator's limit
    (infinite: unknown, so no sample is taken as saturated). ``imu_topic``: a
    ``sensor_msgs/Imu`` on the tip or payload, if recorded, and which axis of its linear
    acceleration to fit.
    """

    joint: str
    excitation_end_s: float
    topic: str = JOINT_STATES
    umax_n: float = math.inf
    imu_topic: str | None = None
    imu_axis: str = "x"


def identify_bag(
    bag: str | Path, use: Sequence[str] | None, max_wn: float, min_segment_s: float
) -> Identification:
    """Identify one bag of this package's runs; every failure is one line naming the bag."""
    signals, _ = load_identification(bag)
    if use is not None and "imu" in use and signals.imu is None:
        raise ConfigError(
            f"bag {bag} has no /plant/imu: record a run with plant.imu_enabled (the "
            "commissioning scenario does), or leave imu out of --signals"
        )
    return _identified(bag, signals, use, max_wn, min_segment_s)


def identify_joint(
    bag: str | Path,
    source: JointSource,
    use: Sequence[str] | None,
    max_wn: float,
    min_segment_s: float,
) -> Identification:
    """Identify one joint of a JointState topic (any robot's ``/joint_states``).

    Its effort and position are fitted (``x1`` is the joint's position), and the Imu's
    axis if one is given; the joint's own model is unknown, so every mode found is counted
    structural. Jittered stamps are resampled (the report says so). One line per failure.
    """
    try:
        series = read_joint(bag, source.joint, source.topic)
        imu = None
        if source.imu_topic is not None:
            imu = read_imu(bag, source.imu_topic, source.imu_axis)
        signals = identification_signals(
            series, source.excitation_end_s, umax_n=source.umax_n, imu=imu
        )
    except ShapedControlError as error:
        raise ConfigError(f"bag {bag}: {error}") from None
    return _identified(bag, signals, use, max_wn, min_segment_s)


def _identified(
    bag: str | Path,
    signals: IdentificationSignals,
    use: Sequence[str] | None,
    max_wn: float,
    min_segment_s: float,
) -> Identification:
    """``identify`` of ``signals``; a failure becomes one line naming the bag."""
    try:
        return identify(signals, use=use, max_wn_rad_s=max_wn, min_segment_s=min_segment_s)
    except ShapedControlError as error:
        raise ConfigError(f"bag {bag}: {error}") from None
