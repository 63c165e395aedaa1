"""Schema of the acquisition section of a profile: quantities, channels, commands.

Channel entries with ``count: N`` stand for N channels whose ``name`` is a format string
with ``{i}`` (1-based), e.g. ``t_exhaust_{i:02d}_c`` (a ``quantity`` may use ``{i}`` too,
to read a per-instance quantity); ``spread`` gives each instance its
own offset (the exhaust-temperature spread around a combustor, say). Placement overrides
(``can``, ``modbus``, ``zenoh``) are allowed on single channels only; everything else is
allocated from the channel order by each endpoint.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, PrivateAttr, field_validator, model_validator

from hilgw.channels.sensors import ComputedParams, SensorParams
from hilgw.plant.auxiliary import AuxiliaryQuantityParams
from hilgw.schema import NonNegativeFloat, PositiveFloat, StrictModel

Range = tuple[float, float]
Fieldbus = Literal["can", "modbus", "zenoh"]
FIELDBUSES: tuple[Fieldbus, ...] = ("can", "modbus", "zenoh")
NAME_PATTERN = r"^[a-z][a-z0-9_{}:]*$"


class EncodingParams(StrictModel):
    """How a value travels as an integer on the fieldbus (CAN signal, Modbus int16)."""

    bits: int = Field(16, ge=1, le=32)
    signed: bool = False
    resolution: PositiveFloat | None = Field(None, description="value per count (default: span)")


class CanPlacement(StrictModel):
    frame_id: int = Field(ge=0, le=0x1FFFFFFF)
    start_bit: int = Field(0, ge=0, le=63)


class ModbusPlacement(StrictModel):
    address: int = Field(ge=0, le=65535)


class ZenohPlacement(StrictModel):
    key: str


class ChannelBase(StrictModel):
    """What every channel entry has."""

    name: str = Field(pattern=NAME_PATTERN)
    count: int = Field(1, ge=1, le=64)
    description: str = ""
    can: CanPlacement | None = None
    modbus: ModbusPlacement | None = None
    zenoh: ZenohPlacement | None = None
    fieldbuses: list[Fieldbus] = Field(
        default_factory=lambda: list(FIELDBUSES),
        min_length=1,
        description="which endpoints carry the channel (e.g. one loop on CAN, one on Modbus)",
    )

    @model_validator(mode="after")
    def _check_count(self) -> ChannelBase:
        if self.count > 1 and "{i" not in self.name:
            raise ValueError("a channel with count > 1 needs '{i}' in its name")
        if self.count > 1 and (self.can or self.modbus or self.zenoh):
            raise ValueError("placement overrides need count: 1")
        return self


class AnalogChannelParams(ChannelBase):
    """An SCP analog channel: quantity -> sensor -> conditioning -> ADC -> code."""

    quantity: str
    spread: list[float] | None = Field(None, description="per-instance offsets, one per count")
    unit: str
    range: Range = Field(description="measuring range in engineering units")
    rate_hz: PositiveFloat = 10.0
    sensor: SensorParams = ComputedParams()
    time_constant_s: NonNegativeFloat = Field(0.0, description="sensor lag")
    noise: NonNegativeFloat = Field(0.0, description="standard deviation, engineering units")
    offset: float = 0.0
    drift_per_h: float = 0.0
    gain: PositiveFloat | None = Field(None, description="conditioning gain (default per sensor)")
    adc_bits: int = Field(16, ge=8, le=24)
    adc_range_v: Range = (-10.0, 10.0)
    gate_s: PositiveFloat | None = Field(None, description="counting gate of a speed pickup")
    encoding: EncodingParams = EncodingParams()
    #: the names of the codes of an enumerated status channel whose table the profile as a
    #: whole defines (``gateway_trip_cause``: the protection's trips), never typed in the
    #: entry: :func:`hilgw.channels.value_tables.name_trip_causes` sets it
    _choices: dict[int, str] = PrivateAttr(default_factory=dict)

    @property
    def choices(self) -> dict[int, str]:
        """The value table set by :meth:`set_choices` ({} for a plain analog channel)."""
        return self._choices

    def set_choices(self, table: dict[int, str]) -> None:
        """Name the channel's codes (the entry is frozen; its private table is not)."""
        self._choices = dict(table)

    @model_validator(mode="after")
    def _check_analog(self) -> AnalogChannelParams:
        if self.range[0] >= self.range[1]:
            raise ValueError(f"range {list(self.range)} must rise")
        if self.adc_range_v[0] >= self.adc_range_v[1]:
            raise ValueError(f"adc_range_v {list(self.adc_range_v)} must rise")
        if self.spread is not None and len(self.spread) != self.count:
            raise ValueError(f"spread has {len(self.spread)} values for count {self.count}")
        return self


class DiscreteChannelParams(ChannelBase):
    """A discrete input: a quantity above (or below) a threshold, with hysteresis."""

    quantity: str
    above: float | None = None
    below: float | None = None
    hysteresis: NonNegativeFloat = 0.0
    rate_hz: PositiveFloat = 10.0

    @model_validator(mode="after")
    def _check_threshold(self) -> DiscreteChannelParams:
        if (self.above is None) == (self.below is None):
            raise ValueError("give exactly one of above and below")
        return self


class HarmonicParams(StrictModel):
    """A rotor harmonic in a dynamic channel: amplitude ~ (n/n_ref)^exponent."""

    shaft: Literal["gas_generator", "free_turbine"]
    order: PositiveFloat = 1.0
    amplitude: NonNegativeFloat = Field(description="at reference_rpm, engineering units")
    reference_rpm: PositiveFloat
    speed_exponent: float = 2.0
    phase_deg: float = 0.0


class ToneParams(StrictModel):
    """A fixed-frequency component (combustion pulsation, say)."""

    frequency_hz: PositiveFloat
    amplitude: NonNegativeFloat


class RcpChannelParams(ChannelBase):
    """An RCP dynamic channel (PXI-4472 class, 24 bit): rotor harmonics, tones, noise."""

    kind: Literal["vibration", "pulsation", "strain"]
    unit: str
    range: Range
    sensitivity_mv_per_unit: PositiveFloat = Field(100.0, description="IEPE: 100 mV/g")
    harmonics: list[HarmonicParams] = Field(default_factory=list)
    tones: list[ToneParams] = Field(default_factory=list)
    noise: NonNegativeFloat = 0.0
    adc_bits: int = Field(24, ge=8, le=24)
    adc_range_v: Range = (-10.0, 10.0)

    @model_validator(mode="after")
    def _check_range(self) -> RcpChannelParams:
        if self.range[0] >= self.range[1]:
            raise ValueError(f"range {list(self.range)} must rise")
        return self


class CommandParams(ChannelBase):
    """A command channel the controller writes."""

    kind: Literal["analog", "enum", "discrete", "counter"] = "analog"
    unit: str = ""
    range: Range = (0.0, 1.0)
    default: float = 0.0
    choices: dict[int, str] = Field(default_factory=dict, description="enum values")
    encoding: EncodingParams = EncodingParams()
    timeout_s: PositiveFloat | None = Field(None, description="heartbeat: stale after this")

    @field_validator("range")
    @classmethod
    def _check_rising(cls, value: Range) -> Range:
        """A falling range would reject every command (or, scaled, turn them around)."""
        if value[0] >= value[1]:
            raise ValueError(f"[{value[0]:g}, {value[1]:g}] must rise (low, high)")
        return value

    @model_validator(mode="after")
    def _check_default(self) -> CommandParams:
        low, high = self.range
        if not low <= self.default <= high:
            raise ValueError(f"default {self.default:g} lies outside the range {list(self.range)}")
        return self


class AcquisitionParams(StrictModel):
    """The bench's lower level: SCP and RCP systems and the command channels."""

    seed: int = Field(0, description="noise generator seed: the same seed, the same noise")
    quantities: dict[str, AuxiliaryQuantityParams] = Field(default_factory=dict)
    scp: list[AnalogChannelParams] = Field(default_factory=list)
    discrete: list[DiscreteChannelParams] = Field(default_factory=list)
    rcp: list[RcpChannelParams] = Field(default_factory=list)
    rcp_sample_rate_hz: float = Field(25600.0, gt=0.0, le=102400.0)
    rcp_block_s: PositiveFloat = Field(0.01, description="length of one generated block")
    commands: list[CommandParams] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check_rcp_count(self) -> AcquisitionParams:
        total = sum(channel.count for channel in self.rcp)
        if total > 24:
            raise ValueError(f"{total} RCP channels: a PXI-4472 class system has at most 24")
        return self
