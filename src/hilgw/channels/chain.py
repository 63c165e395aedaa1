"""The measuring chain of one channel, sampled at the channel's own rate (paper Fig. 7).

physical value -> sensor lag -> offset, drift and noise (referred to the input) ->
sensor signal -> conditioning gain -> ADC (bits, range, saturation) -> counts ->
the DAQ's engineering value. A reading is (engineering value, ADC counts, status bits).
Computed channels (values the DAQ derives, like torque = F*L) have no ADC: their counts
are 0 and only the fieldbus encoding quantises them.

Each chain has two sampling paths: ``sample`` (the hot path, no faults) and
``sample_faulted``, which applies a :class:`~hilgw.channels.faults.FaultStack` at the
stages of the chain (value, signal, ADC code, output). The SCP system routes only the
channels that have faults through the second path, so faults cost nothing elsewhere.
"""

from __future__ import annotations

import math
import random

from hilgw.channels.faults import CONTACT, FaultStack, FaultTarget
from hilgw.channels.schema import AnalogChannelParams, DiscreteChannelParams
from hilgw.channels.sensors import DEFAULT_GAIN, Sensor, build_sensor
from hilgw.channels.status import STATUS_OK, STATUS_SATURATED

Reading = tuple[float, int, int]


class Adc:
    """An ideal ``bits``-wide converter over [low_v, high_v] that saturates at its ends."""

    __slots__ = ("bits", "high_v", "low_v", "max_code", "volts_per_count")

    def __init__(self, bits: int, low_v: float, high_v: float) -> None:
        self.bits = bits
        self.low_v = low_v
        self.high_v = high_v
        self.max_code = (1 << bits) - 1
        self.volts_per_count = (high_v - low_v) / self.max_code

    def convert(self, volts: float) -> tuple[int, bool]:
        """(counts, saturated)."""
        code = round((volts - self.low_v) / self.volts_per_count)
        if code < 0:
            return 0, True
        if code > self.max_code:
            return self.max_code, True
        return code, False

    def volts(self, counts: int) -> float:
        return self.low_v + counts * self.volts_per_count


class AnalogChain:
    """Sensor, conditioning and ADC of one analog channel."""

    def __init__(
        self, params: AnalogChannelParams, instance_offset: float, rng: random.Random
    ) -> None:
        self.params = params
        low, high = params.range
        self.sensor: Sensor = build_sensor(params.sensor, low, high)
        self.gain = params.gain or DEFAULT_GAIN[params.sensor.kind]
        self.adc = Adc(params.adc_bits, *params.adc_range_v)
        self.computed = params.sensor.kind == "computed"
        self.offset = params.offset + instance_offset
        self.rng = rng
        self.period_s = 1.0 / params.rate_hz
        tau = params.time_constant_s
        self.alpha = 1.0 - math.exp(-self.period_s / tau) if tau > 0.0 else 1.0
        self.lagged: float | None = None

    def _measured(self, value: float, t_s: float) -> float:
        """The sensor's lag, offset, drift and noise: the value it senses, in units."""
        p = self.params
        if self.lagged is None:
            self.lagged = value
        else:
            self.lagged += self.alpha * (value - self.lagged)
        measured = self.lagged + self.offset + p.drift_per_h * t_s / 3600.0
        if p.noise > 0.0:
            measured += self.rng.gauss(0.0, p.noise)
        return measured

    def sample(self, value: float, t_s: float) -> Reading:
        """One sample of the physical ``value`` at time ``t_s``."""
        measured = self._measured(value, t_s)
        if self.computed:
            return measured, 0, STATUS_OK
        signal = self.sensor.signal(measured)
        counts, saturated = self.adc.convert(self.gain * signal)
        status = self.sensor.status(signal) | (STATUS_SATURATED if saturated else STATUS_OK)
        reading = self.sensor.value(self.adc.volts(counts) / self.gain)
        return reading, counts, status

    def sample_faulted(self, faults: FaultStack, value: float, t_s: float) -> Reading:
        """:meth:`sample` with ``faults`` applied at their stages (the same draws from the
        chain's own noise generator, so other channels' noise is unchanged)."""
        measured = self._measured(value, t_s)
        for fault in faults.value:
            measured = fault.on_value(measured, t_s)
        if self.computed:
            reading: Reading = (measured, 0, faults.status)
        else:
            signal = self.sensor.signal(measured)
            for fault in faults.signal:
                signal = fault.on_signal(signal)
            counts, saturated = self.adc.convert(self.gain * signal)
            seen = signal
            if faults.code:
                for fault in faults.code:
                    counts = fault.on_code(counts, self.adc.max_code)
                seen = self.adc.volts(counts) / self.gain  # the DAQ judges what it converted
            status = self.sensor.status(seen) | (STATUS_SATURATED if saturated else STATUS_OK)
            value_out = self.sensor.value(self.adc.volts(counts) / self.gain)
            reading = (value_out, counts, status | faults.status)
        for fault in faults.output:
            reading = fault.on_output(reading)
        return reading

    def input_for_reading(self, reading: float) -> float:
        """The input-referred value that the DAQ reads as ``reading`` (before quantising).

        Sensor and DAQ conversion are affine over the range (a current loop clips only
        outside it), so two points of value(signal(x)) invert them, the DAQ's own errors
        (cold-junction estimate, load-cell constants) included.
        """
        low, high = self.params.range
        sensor = self.sensor
        at_low = sensor.value(sensor.signal(low))
        at_high = sensor.value(sensor.signal(high))
        if at_high == at_low:  # pragma: no cover - a sensor forced to one signal
            return reading
        return low + (reading - at_low) * (high - low) / (at_high - at_low)

    def fault_target(self, name: str, reading: Reading) -> FaultTarget:
        """This chain as a fault starting on it sees it (``reading``: its latest)."""
        adc = self.adc
        rail_signal = (2.0 * adc.high_v - adc.low_v) / self.gain  # one span past the top
        return FaultTarget(
            name, self.params.sensor.kind, reading, self.input_for_reading, rail_signal
        )


class SpeedPickupChain:
    """A magnetic pickup over a toothed wheel, counted over a gate of one sample period.

    Pulses are counted exactly from the accumulated wheel angle, so the gate quantises
    the reading to 60/(teeth*gate) rpm while the mean over many gates stays exact.
    """

    def __init__(self, params: AnalogChannelParams, teeth: int, instance_offset: float) -> None:
        self.params = params
        self.teeth = teeth
        self.gate_s = params.gate_s or 1.0 / params.rate_hz
        self.period_s = 1.0 / params.rate_hz
        self.offset = params.offset + instance_offset
        self.pulses = 0.0  # accumulated teeth passed, fractional
        self.rpm_per_pulse = 60.0 / (teeth * self.gate_s)

    def sample(self, value: float, t_s: float) -> Reading:
        """Count the pulses of the last gate at speed ``value`` (rpm)."""
        before = math.floor(self.pulses)
        self.pulses += max(value + self.offset, 0.0) * self.teeth / 60.0 * self.gate_s
        counts = math.floor(self.pulses) - before
        return counts * self.rpm_per_pulse, counts, STATUS_OK

    def sample_faulted(self, faults: FaultStack, value: float, t_s: float) -> Reading:
        """:meth:`sample` with ``faults``: value faults act on the speed the pickup sees
        (before the counter, so counts stay pulses), output faults on the reading."""
        speed_rpm = value + self.offset
        for fault in faults.value:
            speed_rpm = fault.on_value(speed_rpm, t_s)
        before = math.floor(self.pulses)
        self.pulses += max(speed_rpm, 0.0) * self.teeth / 60.0 * self.gate_s
        counts = math.floor(self.pulses) - before
        reading: Reading = (counts * self.rpm_per_pulse, counts, faults.status)
        for fault in faults.output:
            reading = fault.on_output(reading)
        return reading

    def fault_target(self, name: str, reading: Reading) -> FaultTarget:
        """This chain as a fault starting on it sees it (no ADC: counts are pulses)."""
        return FaultTarget(name, "speed_pickup", reading)


class DiscreteChain:
    """A limit switch or status contact: 1 when the quantity passes its threshold."""

    def __init__(self, params: DiscreteChannelParams) -> None:
        self.params = params
        self.period_s = 1.0 / params.rate_hz
        self.state = False

    def sample(self, value: float, t_s: float) -> Reading:
        """On past the threshold; back off only ``hysteresis`` beyond it the other way."""
        p = self.params
        release = p.hysteresis if self.state else 0.0
        if p.above is not None:
            on = value > p.above - release
        else:
            below = p.below if p.below is not None else 0.0
            on = value < below + release
        self.state = on
        return (1.0 if on else 0.0), int(on), STATUS_OK

    def sample_faulted(self, faults: FaultStack, value: float, t_s: float) -> Reading:
        """:meth:`sample` with ``faults``: value faults act on the contact state (0 or 1;
        the switch itself keeps following the quantity), output faults on the reading."""
        state = self.sample(value, t_s)[0]
        for fault in faults.value:
            state = fault.on_value(state, t_s)
        on = state >= 0.5
        reading: Reading = ((1.0 if on else 0.0), int(on), faults.status)
        for fault in faults.output:
            reading = fault.on_output(reading)
        return reading

    def fault_target(self, name: str, reading: Reading) -> FaultTarget:
        """This chain as a fault starting on it sees it."""
        return FaultTarget(name, CONTACT, reading)
