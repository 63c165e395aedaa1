"""Dead-weight calibration of the torque-measuring load cell (paper §2.2.2: "a device for
calibrating the torque measuring system").

Known masses hang on a calibration lever of length ``lever_m``; the torque m*g*lever reaches
the load cell on the torque arm ``arm_m`` as F = m*g*lever/arm. At each load the chain is
sampled (settling first, then averaging the noise out), and a least-squares line through
(force, bridge signal) gives the DAQ's zero and span, which replace the datasheet values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from hilgw.channels.chain import AnalogChain
from hilgw.channels.sensors import Bridge
from hilgw.errors import ConfigError

STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True, slots=True)
class CalibrationResult:
    """The fitted constants and how well the line fits (residuals in kN)."""

    zero_mv: float
    kn_per_mv: float
    forces_kn: tuple[float, ...]
    readings_kn: tuple[float, ...]  # after calibration

    @property
    def max_error_kn(self) -> float:
        return max(abs(r - f) for r, f in zip(self.readings_kn, self.forces_kn, strict=True))


def dead_weight_calibration(
    chain: AnalogChain,
    masses_kg: Sequence[float],
    lever_m: float,
    arm_m: float,
    settle_samples: int = 20,
    average_samples: int = 200,
) -> CalibrationResult:
    """Calibrate ``chain`` (a bridge channel) with dead weights; sets its DAQ constants."""
    sensor = chain.sensor
    if not isinstance(sensor, Bridge):
        raise ConfigError("dead-weight calibration needs a bridge (load cell) channel")
    if len(masses_kg) < 2 or len(set(masses_kg)) < 2:
        raise ConfigError("dead-weight calibration needs at least two different masses")
    forces = [m * STANDARD_GRAVITY * lever_m / arm_m / 1000.0 for m in masses_kg]
    signals = []
    for force in forces:
        for _ in range(settle_samples):
            chain.sample(force, 0.0)
        total = 0.0
        for _ in range(average_samples):
            _, counts, _ = chain.sample(force, 0.0)
            total += chain.adc.volts(counts) / chain.gain
        signals.append(total / average_samples)
    n = len(forces)
    mean_f = sum(forces) / n
    mean_s = sum(signals) / n
    sxx = sum((f - mean_f) ** 2 for f in forces)
    sxy = sum((f - mean_f) * (s - mean_s) for f, s in zip(forces, signals, strict=True))
    mv_per_kn = sxy / sxx
    sensor.kn_per_mv = 1.0 / mv_per_kn
    sensor.zero_mv = mean_s - mv_per_kn * mean_f
    readings = tuple(sensor.value(s) for s in signals)
    return CalibrationResult(sensor.zero_mv, sensor.kn_per_mv, tuple(forces), readings)
