"""Scaling between engineering values and raw integer codes (as cantools' conversions).

``value = raw * scale + offset``. Encoding saturates at the raw limits instead of
wrapping, as a real transmitter's code does at the end of its range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hilgw.errors import ConfigError


@dataclass(frozen=True, slots=True)
class LinearConversion:
    """A linear raw <-> value conversion over a ``bits``-wide integer."""

    scale: float
    offset: float
    bits: int
    signed: bool = False

    def __post_init__(self) -> None:
        if not 1 <= self.bits <= 64:
            raise ConfigError(f"bits must be 1..64, got {self.bits}", field="encoding.bits")
        if not (math.isfinite(self.scale) and self.scale > 0.0):
            raise ConfigError(f"scale must be positive, got {self.scale}", field="encoding")

    @classmethod
    def for_range(
        cls,
        low: float,
        high: float,
        bits: int,
        signed: bool = False,
        resolution: float | None = None,
    ) -> LinearConversion:
        """The conversion that spans [low, high] (or uses ``resolution`` per count)."""
        if signed:
            scale = resolution or max(abs(low), abs(high)) / ((1 << (bits - 1)) - 1)
            return cls(scale, 0.0, bits, True)
        scale = resolution or (high - low) / ((1 << bits) - 1)
        return cls(scale, low, bits, False)

    @property
    def raw_min(self) -> int:
        return -(1 << (self.bits - 1)) if self.signed else 0

    @property
    def raw_max(self) -> int:
        return (1 << (self.bits - 1)) - 1 if self.signed else (1 << self.bits) - 1

    @property
    def value_min(self) -> float:
        return self.raw_min * self.scale + self.offset

    @property
    def value_max(self) -> float:
        return self.raw_max * self.scale + self.offset

    def to_raw(self, value: float) -> int:
        """Nearest code, saturated at the raw limits (NaN becomes the lowest code)."""
        if value != value:
            return self.raw_min
        raw = round((value - self.offset) / self.scale)
        return self.raw_min if raw < self.raw_min else (self.raw_max if raw > self.raw_max else raw)

    def to_value(self, raw: int) -> float:
        return raw * self.scale + self.offset

    def holds(self, low: float, high: float) -> bool:
        """True when every value in [low, high] is representable (up to half a step)."""
        half = 0.5 * self.scale
        return self.value_min - half <= low and high <= self.value_max + half
