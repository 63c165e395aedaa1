"""The measuring chain: quantisation and saturation are exact, lags follow their time
constants, NE43 faults are flagged, speed pickups count, load cells calibrate."""

from __future__ import annotations

import math
import random

import pytest

from hilgw.channels.calibration import dead_weight_calibration
from hilgw.channels.chain import Adc, AnalogChain, DiscreteChain, SpeedPickupChain
from hilgw.channels.conversion import LinearConversion
from hilgw.channels.schema import AnalogChannelParams, DiscreteChannelParams
from hilgw.channels.sensors import CurrentLoop
from hilgw.channels.status import STATUS_FAULT_HIGH, STATUS_FAULT_LOW, STATUS_OK, STATUS_SATURATED
from hilgw.errors import ConfigError


def _analog(**kwargs: object) -> AnalogChannelParams:
    base: dict[str, object] = {"name": "x", "quantity": "q", "unit": "u", "range": [0, 100]}
    base.update(kwargs)
    return AnalogChannelParams.model_validate(base)


@pytest.mark.parametrize(
    ("low", "high", "bits", "signed"),
    [(0.0, 100.0, 16, False), (-70.0, 700.0, 12, False), (-2.0, 30.0, 16, True), (0, 1, 1, False)],
)
def test_conversion_quantises_and_saturates_exactly(
    low: float, high: float, bits: int, signed: bool
) -> None:
    c = LinearConversion.for_range(low, high, bits, signed)
    assert c.holds(low, high)
    assert c.to_raw(c.value_max + 100 * c.scale) == c.raw_max  # saturates, never wraps
    assert c.to_raw(c.value_min - 100 * c.scale) == c.raw_min
    assert c.to_raw(math.nan) == c.raw_min
    for raw in (c.raw_min, c.raw_min + 1, (c.raw_min + c.raw_max) // 2, c.raw_max):
        value = c.to_value(raw)
        assert c.to_raw(value) == raw
        assert c.to_raw(value + 0.49 * c.scale) == raw  # nearest code
    assert c.to_value(c.raw_min + 1) - c.to_value(c.raw_min) == pytest.approx(c.scale)


def test_adc_quantisation_and_saturation() -> None:
    adc = Adc(16, -10.0, 10.0)
    assert adc.convert(-10.0) == (0, False)
    assert adc.convert(10.0) == (65535, False)
    assert adc.convert(10.5) == (65535, True)
    assert adc.convert(-12.0) == (0, True)
    counts, _ = adc.convert(1.0)
    assert abs(adc.volts(counts) - 1.0) <= adc.volts_per_count / 2


def test_thermocouple_chain_quantises_to_its_lsb_and_lags_with_tau() -> None:
    params = _analog(
        range=[0, 1000], rate_hz=10, sensor={"kind": "thermocouple"}, time_constant_s=2.0
    )
    chain = AnalogChain(params, 0.0, random.Random(1))
    lsb_c = chain.adc.volts_per_count / chain.gain / 0.041
    value, _, status = chain.sample(400.0, 0.0)
    assert status == STATUS_OK
    assert abs(value - 400.0) <= lsb_c / 2 + 1e-9
    # step to 500 °C: after one time constant (20 samples at 10 Hz) 63.2 % of the step
    for k in range(1, 21):
        value, _, _ = chain.sample(500.0, k * 0.1)
    assert (value - 400.0) / 100.0 == pytest.approx(1.0 - math.exp(-1.0), abs=lsb_c / 100 + 1e-3)


def test_cold_junction_error_shows_as_an_offset() -> None:
    params = _analog(range=[0, 1000], sensor={"kind": "thermocouple", "cjc_error_c": 1.5})
    chain = AnalogChain(params, 0.0, random.Random(1))
    value, _, _ = chain.sample(300.0, 0.0)
    assert value == pytest.approx(301.5, abs=0.05)


def test_current_loop_ne43() -> None:
    params = _analog(range=[0, 1000], sensor={"kind": "current_loop"})
    chain = AnalogChain(params, 0.0, random.Random(1))
    assert chain.sample(500.0, 0.0)[2] == STATUS_OK
    over, _, status = chain.sample(5000.0, 0.0)  # transmitter saturates at 20.5 mA: no fault
    assert status == STATUS_OK
    assert over == pytest.approx(1000.0 * 16.5 / 16.0, abs=0.05)
    assert isinstance(chain.sensor, CurrentLoop)
    chain.sensor.forced_ma = 0.0  # open circuit
    value, _, status = chain.sample(500.0, 0.0)
    assert status & STATUS_FAULT_LOW
    assert value < 0.0  # below the range: a controller must not use it as a reading
    chain.sensor.forced_ma = 22.5  # short circuit
    assert chain.sample(500.0, 0.0)[2] & STATUS_FAULT_HIGH


def test_adc_saturation_sets_the_status_bit() -> None:
    params = _analog(range=[0, 10], sensor={"kind": "voltage"}, adc_range_v=[0, 5])
    chain = AnalogChain(params, 0.0, random.Random(1))
    value, counts, status = chain.sample(8.0, 0.0)  # 8 V at the ADC, full scale 5 V
    assert status == STATUS_SATURATED
    assert counts == chain.adc.max_code
    assert value == pytest.approx(5.0)


def test_speed_pickup_counts_pulses_over_the_gate() -> None:
    params = _analog(range=[0, 9000], rate_hz=10, sensor={"kind": "speed_pickup", "teeth": 60})
    chain = SpeedPickupChain(params, 60, 0.0)
    readings = [chain.sample(6503.0, k * 0.1)[0] for k in range(100)]
    assert set(readings) <= {6500.0, 6510.0}  # 10 rpm per pulse at a 0.1 s gate
    assert sum(readings) / len(readings) == pytest.approx(6503.0, abs=0.2)
    assert chain.sample(0.0, 0.0)[0] == 0.0


@pytest.mark.parametrize("sensor", [{"kind": "computed"}, {"kind": "current_loop"}])
def test_noise_is_seeded(sensor: dict[str, str]) -> None:
    params = _analog(noise=1.0, sensor=sensor)
    a = AnalogChain(params, 0.0, random.Random(7))
    b = AnalogChain(params, 0.0, random.Random(7))
    first = [a.sample(50.0, 0.0)[0] for _ in range(20)]
    assert first == [b.sample(50.0, 0.0)[0] for _ in range(20)]
    assert len(set(first)) > 5
    assert abs(sum(first) / 20 - 50.0) < 1.0


def test_discrete_hysteresis() -> None:
    chain = DiscreteChain(
        DiscreteChannelParams(name="ls", quantity="q", above=0.98, hysteresis=0.01)
    )
    states = [chain.sample(v, 0.0)[1] for v in (0.5, 0.985, 0.975, 0.969, 0.99)]
    assert states == [0, 1, 1, 0, 1]


def test_dead_weight_calibration_corrects_a_wrong_datasheet() -> None:
    params = _analog(
        range=[-2, 25],
        sensor={
            "kind": "bridge",
            "rated_kn": 25.0,
            "sensitivity_mv_per_v": 2.06,
            "datasheet_sensitivity_mv_per_v": 2.0,
        },
        noise=0.01,
    )
    chain = AnalogChain(params, 0.0, random.Random(3))
    before = chain.sample(15.0, 0.0)[0]
    assert before == pytest.approx(15.0 * 1.03, rel=5e-3)  # 3 % off before calibration
    result = dead_weight_calibration(chain, [0, 200, 400, 800, 1200, 1600], lever_m=1.2, arm_m=1.2)
    assert result.max_error_kn < 0.01
    after = sum(chain.sample(15.0, 0.0)[0] for _ in range(200)) / 200
    assert after == pytest.approx(15.0, abs=0.01)
    with pytest.raises(ConfigError, match="two different masses"):
        dead_weight_calibration(chain, [100, 100], 1.2, 1.2)
