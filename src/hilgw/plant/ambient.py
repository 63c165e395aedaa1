"""Ambient conditions and the similarity (corrected-parameter) relations of a gas turbine.

The engine's static characteristics are stated at ISO conditions (+15 °C, 101.325 kPa).
At another ambient the engine runs on the same corrected characteristics:
``n_corr = n / sqrt(theta)``, ``G_corr = G / (delta*sqrt(theta))``,
``N_corr = N / (delta*sqrt(theta))`` with ``theta = T/288.15 K``, ``delta = p/101.325 kPa``.
This is the relation Table 2 of the paper uses to convert the +15 °C speeds of the test
program to its -60 °C and +45 °C columns (4,500 rpm -> 3,870 and 4,728 rpm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hilgw.errors import ConfigError

ISO_TEMPERATURE_K = 288.15
ISO_PRESSURE_KPA = 101.325
ZERO_CELSIUS_K = 273.15


@dataclass(frozen=True, slots=True)
class Ambient:
    """Engine inlet conditions."""

    temperature_c: float = 15.0
    pressure_kpa: float = ISO_PRESSURE_KPA

    def __post_init__(self) -> None:
        if not -90.0 <= self.temperature_c <= 70.0:
            raise ConfigError(
                f"{self.temperature_c} °C is outside -90..70 °C", field="ambient.temperature_c"
            )
        if not 50.0 <= self.pressure_kpa <= 120.0:
            raise ConfigError(
                f"{self.pressure_kpa} kPa is outside 50..120 kPa", field="ambient.pressure_kpa"
            )

    @property
    def theta(self) -> float:
        """Temperature ratio T / 288.15 K."""
        return (self.temperature_c + ZERO_CELSIUS_K) / ISO_TEMPERATURE_K

    @property
    def delta(self) -> float:
        """Pressure ratio p / 101.325 kPa."""
        return self.pressure_kpa / ISO_PRESSURE_KPA

    @property
    def speed_factor(self) -> float:
        """Physical speed per corrected speed, sqrt(theta)."""
        return math.sqrt(self.theta)

    @property
    def flow_factor(self) -> float:
        """Physical fuel flow or power per corrected value, delta*sqrt(theta)."""
        return self.delta * math.sqrt(self.theta)
