"""What an imperfect sensor on mass 1 costs: a run against its twin with an ideal sensor.

The paper counts as unobservable also modes that sensor noise or resolution hide. The
shaper needs no measurement of the mode, so it keeps working; the feedback turns the
sensor's errors into effort. Here a scenario runs beside the same scenario with an ideal
sensor (one batch of the offline simulator, equal to the lockstep graph), both measured
on one footing (``compare_metrics``), and the effort's deviation from the ideal run is
the price of the sensor.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from shaped_control.core.metrics import DEFAULT_SETTLE_S, Metrics, compare_metrics
from shaped_control.core.plant import SensorModel
from shaped_control.core.scenario import Scenario
from shaped_control.core.simulation import SimResult, simulate_batch


@dataclass(frozen=True)
class SensorCost:
    """A run with its sensor and with an ideal one: metrics, effort RMS and their difference."""

    sensor: SensorModel
    metrics: Metrics  # with the scenario's sensor
    ideal_metrics: Metrics  # the same scenario, ideal sensor
    effort_rms_n: float
    ideal_effort_rms_n: float
    deviation_rms_n: float  # RMS of u - u_ideal over the run
    deviation_peak_n: float  # max |u - u_ideal|
    run: SimResult
    ideal_run: SimResult

    def to_dict(self) -> dict[str, object]:
        """JSON layout: the sensor, the effort numbers (N) and both runs' metrics."""
        return {
            "sensor": {
                "noise_pos_m": self.sensor.noise_pos_m,
                "noise_vel_m_s": self.sensor.noise_vel_m_s,
                "resolution_m": self.sensor.resolution_m,
                "resolution_m_s": self.sensor.resolution_m_s,
                "seed": self.sensor.seed,
            },
            "effort_rms_n": self.effort_rms_n,
            "ideal_effort_rms_n": self.ideal_effort_rms_n,
            "deviation_rms_n": self.deviation_rms_n,
            "deviation_peak_n": self.deviation_peak_n,
            "metrics": self.metrics.to_dict(),
            "ideal_metrics": self.ideal_metrics.to_dict(),
        }


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if values.size else 0.0


def sensor_cost(scenario: Scenario, settle_s: float = DEFAULT_SETTLE_S) -> SensorCost:
    """Run ``scenario`` and its ideal-sensor twin side by side; what the sensor costs.

    Both runs take the same number of steps (one batch), so the efforts compare sample by
    sample.
    """
    ideal = replace(scenario, sensor=SensorModel())
    run, ideal_run = simulate_batch([scenario, ideal])
    measured = compare_metrics({"sensor": run.signals(), "ideal": ideal_run.signals()}, settle_s)
    deviation = run.effort_n - ideal_run.effort_n
    return SensorCost(
        sensor=scenario.sensor,
        metrics=measured["sensor"],
        ideal_metrics=measured["ideal"],
        effort_rms_n=_rms(run.effort_n),
        ideal_effort_rms_n=_rms(ideal_run.effort_n),
        deviation_rms_n=_rms(deviation),
        deviation_peak_n=float(np.max(np.abs(deviation))),
        run=run,
        ideal_run=ideal_run,
    )
