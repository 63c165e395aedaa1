"""Sensor models of the bench (paper Fig. 7, first box): physical value -> electrical signal.

Each sensor also knows the data-acquisition system's inverse, signal -> engineering
value, with the DAQ's own view of it (the cold-junction estimate of a thermocouple, the
calibration constants of a load cell), so the errors of a real chain are reproduced.

* thermocouple: EMF = S*(T - T_cj) (type K, S = 41 µV/°C, linearised); the DAQ adds its
  cold-junction estimate T_cj + cjc_error.
* current_loop: 4-20 mA over the channel range; NAMUR NE43: the transmitter saturates at
  3.8 and 20.5 mA, and a current below 3.6 mA or above 21 mA signals a fault.
* voltage: 0..full_scale_v over the channel range (position sensors, LVDTs).
* bridge: strain-gauge load cell, mV/V * excitation over its rated force; the DAQ converts
  with zero and span constants that a dead-weight calibration sets.
* speed_pickup: a magnetic pickup over a toothed wheel, teeth*rpm/60 pulses per second,
  counted over a gate (handled by :class:`~hilgw.channels.chain.SpeedPickupChain`).
* computed: no sensor; a value the DAQ computes (e.g. torque = F*L) passes through.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Annotated, Literal

from pydantic import Field

from hilgw.channels.status import STATUS_FAULT_HIGH, STATUS_FAULT_LOW
from hilgw.schema import PositiveFloat, StrictModel

FAULT_LOW_MA = 3.6
FAULT_HIGH_MA = 21.0
SATURATION_LOW_MA = 3.8
SATURATION_HIGH_MA = 20.5


class ThermocoupleParams(StrictModel):
    kind: Literal["thermocouple"] = "thermocouple"
    seebeck_mv_per_c: PositiveFloat = 0.041
    cold_junction_c: float = 25.0
    cjc_error_c: float = Field(0.0, description="error of the DAQ's cold-junction estimate")


class CurrentLoopParams(StrictModel):
    kind: Literal["current_loop"] = "current_loop"
    shunt_ohm: PositiveFloat = 250.0


class VoltageParams(StrictModel):
    kind: Literal["voltage"] = "voltage"
    full_scale_v: PositiveFloat = 10.0


class BridgeParams(StrictModel):
    kind: Literal["bridge"] = "bridge"
    rated_kn: PositiveFloat
    sensitivity_mv_per_v: PositiveFloat = Field(2.0, description="output at rated force")
    excitation_v: PositiveFloat = 10.0
    datasheet_sensitivity_mv_per_v: PositiveFloat | None = Field(
        None, description="what the DAQ assumes before calibration (default: the true one)"
    )


class SpeedPickupParams(StrictModel):
    kind: Literal["speed_pickup"] = "speed_pickup"
    teeth: int = Field(60, ge=1)


class ComputedParams(StrictModel):
    kind: Literal["computed"] = "computed"


SensorParams = Annotated[
    ThermocoupleParams
    | CurrentLoopParams
    | VoltageParams
    | BridgeParams
    | SpeedPickupParams
    | ComputedParams,
    Field(discriminator="kind"),
]

#: conditioning gain (ADC volts per signal unit) when a channel names none
DEFAULT_GAIN = {
    "thermocouple": 0.1,  # x100 amplifier, mV -> V: 0..1,200 °C is 0..49 mV -> 0..4.9 V
    "current_loop": 0.25,  # mA through 250 ohm -> 1..5 V
    "voltage": 1.0,
    "bridge": 0.2,  # mV -> V: 20 mV at rated -> 4 V
    "speed_pickup": 1.0,
    "computed": 1.0,
}


class Sensor(ABC):
    """Physical value <-> electrical signal, in the signal unit the ADC sees."""

    #: the unit of ``signal`` (mV, mA, V)
    signal_unit = ""

    @abstractmethod
    def signal(self, value: float) -> float:
        """The sensor's output for a physical value."""

    @abstractmethod
    def value(self, signal: float) -> float:
        """The DAQ's engineering value for a signal."""

    def status(self, signal: float) -> int:
        """Fault bits the signal itself carries (0: none)."""
        return 0


class Thermocouple(Sensor):
    signal_unit = "mV"

    def __init__(self, params: ThermocoupleParams) -> None:
        self.params = params

    def signal(self, value: float) -> float:
        p = self.params
        return p.seebeck_mv_per_c * (value - p.cold_junction_c)

    def value(self, signal: float) -> float:
        p = self.params
        return signal / p.seebeck_mv_per_c + p.cold_junction_c + p.cjc_error_c


class CurrentLoop(Sensor):
    """A 4-20 mA transmitter; ``forced_ma`` overrides its current (open circuit: 0)."""

    signal_unit = "mA"

    def __init__(self, params: CurrentLoopParams, low: float, high: float) -> None:
        self.params = params
        self.low = low
        self.span = high - low
        self.forced_ma: float | None = None

    def signal(self, value: float) -> float:
        if self.forced_ma is not None:
            return self.forced_ma
        current = 4.0 + 16.0 * (value - self.low) / self.span
        return min(max(current, SATURATION_LOW_MA), SATURATION_HIGH_MA)

    def value(self, signal: float) -> float:
        return self.low + (signal - 4.0) * self.span / 16.0

    def status(self, signal: float) -> int:
        if signal < FAULT_LOW_MA:
            return STATUS_FAULT_LOW
        if signal > FAULT_HIGH_MA:
            return STATUS_FAULT_HIGH
        return 0


class Voltage(Sensor):
    signal_unit = "V"

    def __init__(self, params: VoltageParams, low: float, high: float) -> None:
        self.low = low
        self.per_volt = (high - low) / params.full_scale_v

    def signal(self, value: float) -> float:
        return (value - self.low) / self.per_volt

    def value(self, signal: float) -> float:
        return self.low + signal * self.per_volt


class Bridge(Sensor):
    """Strain-gauge load cell; ``zero_mv`` and ``kn_per_mv`` are the DAQ's calibration."""

    signal_unit = "mV"

    def __init__(self, params: BridgeParams) -> None:
        self.params = params
        self.mv_per_kn = params.sensitivity_mv_per_v * params.excitation_v / params.rated_kn
        assumed = params.datasheet_sensitivity_mv_per_v or params.sensitivity_mv_per_v
        self.zero_mv = 0.0
        self.kn_per_mv = params.rated_kn / (assumed * params.excitation_v)

    def signal(self, value: float) -> float:
        return value * self.mv_per_kn

    def value(self, signal: float) -> float:
        return (signal - self.zero_mv) * self.kn_per_mv


class Passthrough(Sensor):
    """No transducer: the value is the signal (computed channels, speed counters)."""

    def signal(self, value: float) -> float:
        return value

    def value(self, signal: float) -> float:
        return signal


def build_sensor(params: SensorParams, low: float, high: float) -> Sensor:
    """The sensor model for a channel whose range is [low, high]."""
    if isinstance(params, ThermocoupleParams):
        return Thermocouple(params)
    if isinstance(params, CurrentLoopParams):
        return CurrentLoop(params, low, high)
    if isinstance(params, VoltageParams):
        return Voltage(params, low, high)
    if isinstance(params, BridgeParams):
        return Bridge(params)
    return Passthrough()
