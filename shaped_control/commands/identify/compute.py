"""The work of `identify`: one bag's modes, every failure one line naming the bag."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from shaped_control.bag.identification import load_identification
from shaped_control.core.errors import ConfigError, ShapedControlError
from shaped_control.core.identify import Identification, identify


def identify_bag(
    bag: str | Path, use: Sequence[str] | None, max_wn: float, min_segment_s: float
) -> Identification:
    """Identify one bag; every failure is a one-line error that names the bag."""
    signals, _ = load_identification(bag)
    if use is not None and "imu" in use and signals.imu is None:
        raise ConfigError(
            f"bag {bag} has no /plant/imu: record a run with plant.imu_enabled (the "
            "commissioning scenario does), or leave imu out of --signals"
        )
    try:
        return identify(signals, use=use, max_wn_rad_s=max_wn, min_segment_s=min_segment_s)
    except ShapedControlError as error:
        raise ConfigError(f"bag {bag}: {error}") from None
