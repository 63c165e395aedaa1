"""Sensor and channel faults through the SCP (and RCP) system of the default bench: every
fault kind on the channel kinds it fits, with value, counts and status bits consistent
(a stuck value still goes through the ADC, an open loop shows NE43), clearing restores
the healthy reading, misfits and unknown channels are ConfigErrors, seeds reproduce.

Faulted readings are compared with a twin system (same seed, same plant, no fault): the
chains' own noise is drawn identically in both, so a fault's effect is exact.
"""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest

from hilgw.channels.chain import AnalogChain, DiscreteChain, Reading, SpeedPickupChain
from hilgw.channels.faults import (
    ChannelFault,
    Drift,
    Dropout,
    Noise,
    Offset,
    OpenCircuit,
    Saturation,
    Spikes,
    StuckAt,
)
from hilgw.channels.rcp import RcpSystem
from hilgw.channels.registry import ChannelRegistry
from hilgw.channels.scp import ScpSystem
from hilgw.channels.status import (
    STATUS_FAULT_HIGH,
    STATUS_FAULT_LOW,
    STATUS_OK,
    STATUS_SATURATED,
    STATUS_STALE,
)
from hilgw.errors import ConfigError
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import load_profile

STEP_S = 0.01
#: one channel of each kind in the default profile
THERMOCOUPLE = "t_exhaust_03_c"
CURRENT_LOOP = "p_fuel_supply_kpa"
VOLTAGE = "a_di_pos_1_deg"
BRIDGE = "f_load_cell_kn"
COMPUTED = "torque_knm"
PICKUP = "n_fr_pickup_2_rpm"  # 60 teeth, 0.1 s gate: 10 rpm per pulse
CONTACT = "brake_full"
ANALOG = [THERMOCOUPLE, CURRENT_LOOP, VOLTAGE, BRIDGE, COMPUTED, PICKUP]
WITH_ADC = [THERMOCOUPLE, CURRENT_LOOP, VOLTAGE, BRIDGE]
EVERY_KIND = [*ANALOG, CONTACT]
#: a distinctive in-range value per channel (a pickup: a whole number of pulses)
STUCK = {
    THERMOCOUPLE: 612.5,
    CURRENT_LOOP: 3210.0,
    VOLTAGE: 42.0,
    BRIDGE: 7.5,
    COMPUTED: 21.25,
    PICKUP: 7770.0,
    CONTACT: 1.0,
}


@pytest.fixture(scope="module")
def registry() -> ChannelRegistry:
    return build_artifacts(load_profile()).registry


class Rig:
    """An SCP system on the default registry, fed with a plant whose quantities all rise
    slowly (so a frozen reading is told apart from a steady one), inside their ranges for
    the 40 s a test runs at most."""

    def __init__(self, registry: ChannelRegistry, seed: int = 0) -> None:
        self.scp = ScpSystem(registry, seed)
        self.t_s = 0.0
        self._span: dict[str, tuple[float, float]] = {}
        for spec, quantity in zip(self.scp.specs, self.scp.quantity_of, strict=True):
            self._span.setdefault(quantity, (spec.low, spec.high))

    def quantities(self) -> dict[str, float]:
        share = 0.4 + 0.005 * self.t_s  # 40 % of the range at t = 0, +0.5 % per second
        return {q: low + share * (high - low) for q, (low, high) in self._span.items()}

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds / STEP_S)):
            self.scp.update(self.t_s, self.quantities())
            self.t_s += STEP_S

    def reading(self, name: str) -> Reading:
        return self.scp.reading(name)

    def index(self, name: str) -> int:
        return [s.name for s in self.scp.specs].index(name)

    def chain(self, name: str) -> AnalogChain | SpeedPickupChain | DiscreteChain:
        return self.scp.chains[self.index(name)]

    def span(self, name: str) -> float:
        spec = self.scp.specs[self.index(name)]
        return spec.high - spec.low


def pair(registry: ChannelRegistry, seed: int = 0) -> tuple[Rig, Rig]:
    """A rig and its healthy twin, both run for 2 s."""
    faulty, healthy = Rig(registry, seed), Rig(registry, seed)
    faulty.run(2.0)
    healthy.run(2.0)
    return faulty, healthy


def run_both(faulty: Rig, healthy: Rig, name: str, seconds: float) -> list[tuple[Reading, Reading]]:
    """Both rigs step by step: (faulty, healthy) readings of each new sample of ``name``."""
    k = faulty.index(name)
    out = []
    for _ in range(round(seconds / STEP_S)):
        t_s = faulty.t_s
        faulty.run(STEP_S)
        healthy.run(STEP_S)
        if faulty.scp.sample_time_s[k] == t_s:
            out.append((faulty.reading(name), healthy.reading(name)))
    return out


def lsb(rig: Rig, name: str) -> float:
    """One ADC count in engineering units (a pickup: one pulse; computed: exact)."""
    chain = rig.chain(name)
    if isinstance(chain, SpeedPickupChain):
        return chain.rpm_per_pulse
    if isinstance(chain, AnalogChain) and not chain.computed:
        sensor, volts = chain.sensor, chain.adc.volts_per_count / chain.gain
        return abs(sensor.value(volts) - sensor.value(0.0))
    return 1e-9


def assert_consistent(rig: Rig, name: str) -> None:
    """The value is what the DAQ computes from the counts (the counts carry the fault)."""
    value, counts, _ = rig.reading(name)
    chain = rig.chain(name)
    if isinstance(chain, AnalogChain):
        if chain.computed:
            assert counts == 0
        else:
            expected = chain.sensor.value(chain.adc.volts(counts) / chain.gain)
            assert value == pytest.approx(expected, rel=1e-12, abs=1e-12)
    elif isinstance(chain, SpeedPickupChain):
        assert value == counts * chain.rpm_per_pulse
    else:
        assert value == float(counts)


# -- one fault at a time --


@pytest.mark.parametrize("name", EVERY_KIND)
def test_stuck_at_reads_its_value_through_the_adc(registry: ChannelRegistry, name: str) -> None:
    rig = Rig(registry)
    rig.run(2.0)
    rig.scp.inject(name, "stuck", StuckAt(STUCK[name]))
    rig.run(0.2)
    first = rig.reading(name)
    rig.run(1.0)  # the plant keeps rising, the reading does not move
    value, counts, status = rig.reading(name)
    assert (value, counts, status) == first
    assert value == pytest.approx(STUCK[name], abs=lsb(rig, name) / 2 + 1e-9)
    assert status == STATUS_OK
    assert_consistent(rig, name)


@pytest.mark.parametrize("name", EVERY_KIND)
def test_stuck_at_none_freezes_the_reading_of_the_moment(
    registry: ChannelRegistry, name: str
) -> None:
    rig = Rig(registry)
    rig.run(2.0)
    before = rig.reading(name)
    rig.scp.inject(name, "frozen", StuckAt(None))
    rig.run(1.0)
    assert rig.reading(name) == before  # value, counts and status exactly


@pytest.mark.parametrize("name", ANALOG)
def test_offset_shifts_the_reading_by_delta(registry: ChannelRegistry, name: str) -> None:
    faulty, healthy = pair(registry)
    delta = 150.0 if name == PICKUP else 0.05 * faulty.span(name)
    faulty.scp.inject(name, "offset", Offset(delta))
    pairs = run_both(faulty, healthy, name, 1.0)
    assert len(pairs) >= 10
    tolerance = lsb(faulty, name) + 1e-9
    for (value, _, status), (good, _, _) in pairs:
        assert value - good == pytest.approx(delta, abs=tolerance)
        assert status == STATUS_OK
    assert_consistent(faulty, name)


def test_a_disagreeing_redundant_pickup_is_an_offset_on_one_instance(
    registry: ChannelRegistry,
) -> None:
    rig = Rig(registry)
    rig.run(2.0)
    rig.scp.inject("n_fr_pickup_2_rpm", "disagree", Offset(300.0))
    rig.run(1.0)
    one, two, three = (rig.reading(f"n_fr_pickup_{i}_rpm")[0] for i in (1, 2, 3))
    assert abs(one - three) <= 10.0
    assert two - one == pytest.approx(300.0, abs=10.0)


@pytest.mark.parametrize("name", [THERMOCOUPLE, CURRENT_LOOP, COMPUTED, PICKUP])
def test_drift_grows_from_its_start_time(registry: ChannelRegistry, name: str) -> None:
    faulty, healthy = pair(registry)
    rate_per_s = 0.02 * faulty.span(name)
    start_s = faulty.t_s + 0.5
    faulty.scp.inject(name, "drift", Drift(rate_per_s, start_s))
    k = faulty.index(name)
    tolerance = lsb(faulty, name) + 1e-9
    for _ in range(100):
        faulty.run(STEP_S)
        healthy.run(STEP_S)
        expected = max(0.0, faulty.scp.sample_time_s[k] - start_s) * rate_per_s
        diff = faulty.reading(name)[0] - healthy.reading(name)[0]
        assert diff == pytest.approx(expected, abs=tolerance), faulty.t_s
    assert faulty.reading(name)[0] - healthy.reading(name)[0] > 0.005 * faulty.span(name)


def test_drift_without_a_start_starts_at_injection(registry: ChannelRegistry) -> None:
    faulty, healthy = pair(registry)
    faulty.scp.inject(COMPUTED, "drift", Drift(2.0))
    pairs = run_both(faulty, healthy, COMPUTED, 1.0)
    assert pairs[0][0][0] == pytest.approx(pairs[0][1][0], abs=1e-9)
    assert pairs[-1][0][0] - pairs[-1][1][0] == pytest.approx(2.0 * 0.99, abs=1e-6)


@pytest.mark.parametrize("name", [THERMOCOUPLE, CURRENT_LOOP, COMPUTED])
def test_noise_adds_seeded_gaussian_noise(registry: ChannelRegistry, name: str) -> None:
    sigma = 10.0 if name != COMPUTED else 1.0
    faulty, healthy = pair(registry)
    faulty.scp.inject(name, "noise", Noise(sigma, seed=11))
    pairs = run_both(faulty, healthy, name, 20.0)
    diffs = [f[0] - h[0] for f, h in pairs]
    assert len(diffs) >= 200
    assert statistics.mean(diffs) == pytest.approx(0.0, abs=4 * sigma / math.sqrt(len(diffs)))
    assert statistics.stdev(diffs) == pytest.approx(sigma, rel=0.15)
    assert_consistent(faulty, name)
    replay, replay_healthy = pair(registry)
    replay.scp.inject(name, "noise", Noise(sigma, seed=11))
    replayed = run_both(replay, replay_healthy, name, 20.0)
    assert [f for f, _ in replayed] == [f for f, _ in pairs]  # the same seed, the same run
    other, other_healthy = pair(registry)
    other.scp.inject(name, "noise", Noise(sigma, seed=12))
    assert [f for f, _ in run_both(other, other_healthy, name, 20.0)] != [f for f, _ in pairs]


@pytest.mark.parametrize("name", [CURRENT_LOOP, COMPUTED, PICKUP])
def test_spikes_hit_a_share_of_the_samples(registry: ChannelRegistry, name: str) -> None:
    amplitude, probability = 500.0, 0.2
    faulty, healthy = pair(registry)
    faulty.scp.inject(name, "spikes", Spikes(amplitude, probability, seed=5))
    diffs = [f[0] - h[0] for f, h in run_both(faulty, healthy, name, 30.0)]
    assert len(diffs) >= 300
    tolerance = lsb(faulty, name) + 1e-9
    hits = [d for d in diffs if abs(d) > amplitude / 2]
    assert all(abs(abs(d) - amplitude) <= tolerance for d in hits)
    assert all(abs(d) <= tolerance for d in diffs if abs(d) <= amplitude / 2)
    four_sigma = 4.0 * math.sqrt(probability * (1.0 - probability) / len(diffs))
    assert len(hits) / len(diffs) == pytest.approx(probability, abs=four_sigma)
    assert any(d > 0 for d in hits) and any(d < 0 for d in hits)


@pytest.mark.parametrize("hold_last", [False, True])
@pytest.mark.parametrize("name", EVERY_KIND)
def test_dropout_goes_stale(registry: ChannelRegistry, name: str, hold_last: bool) -> None:
    rig = Rig(registry)
    rig.run(2.0)
    value, counts, status = rig.reading(name)
    rig.scp.inject(name, "dropout", Dropout(hold_last=hold_last))
    rig.run(1.0)
    if hold_last:
        assert rig.reading(name) == (value, counts, status | STATUS_STALE)
    else:
        now, now_counts, now_status = rig.reading(name)
        assert math.isnan(now) and now_counts == 0 and now_status == STATUS_STALE


def test_open_current_loop_reads_zero_ma_with_the_ne43_bit(registry: ChannelRegistry) -> None:
    rig = Rig(registry)
    rig.run(2.0)
    rig.scp.inject(CURRENT_LOOP, "open", OpenCircuit())
    rig.run(0.5)
    value, counts, status = rig.reading(CURRENT_LOOP)
    chain = rig.chain(CURRENT_LOOP)
    assert isinstance(chain, AnalogChain)
    assert status == STATUS_FAULT_LOW
    assert counts == chain.adc.convert(0.0)[0]  # 0 mA: 0 V across the shunt
    assert value == pytest.approx(0.0 - 4000.0 / 4, abs=lsb(rig, CURRENT_LOOP))  # 0 mA
    assert_consistent(rig, CURRENT_LOOP)


def test_open_thermocouple_reads_upscale_burnout(registry: ChannelRegistry) -> None:
    rig = Rig(registry)
    rig.run(2.0)
    rig.scp.inject(THERMOCOUPLE, "open", OpenCircuit())
    rig.run(0.5)
    value, counts, status = rig.reading(THERMOCOUPLE)
    chain = rig.chain(THERMOCOUPLE)
    assert isinstance(chain, AnalogChain)
    assert counts == chain.adc.max_code
    assert status == STATUS_FAULT_HIGH | STATUS_SATURATED
    assert value > 800.0  # beyond the top of the range: full scale of the converter
    assert_consistent(rig, THERMOCOUPLE)


@pytest.mark.parametrize("high", [True, False])
@pytest.mark.parametrize("name", WITH_ADC)
def test_saturation_pins_the_adc(registry: ChannelRegistry, name: str, high: bool) -> None:
    rig = Rig(registry)
    rig.run(2.0)
    rig.scp.inject(name, "saturated", Saturation(high=high))
    rig.run(0.5)
    _, counts, status = rig.reading(name)
    chain = rig.chain(name)
    assert isinstance(chain, AnalogChain)
    assert counts == (chain.adc.max_code if high else 0)
    assert status & STATUS_SATURATED
    if name == CURRENT_LOOP:  # +-10 V at the ADC is +-40 mA: NE43 flags it too
        assert status & (STATUS_FAULT_HIGH if high else STATUS_FAULT_LOW)
    else:
        assert status == STATUS_SATURATED
    assert_consistent(rig, name)


def test_discrete_stuck_at_forces_the_contact(registry: ChannelRegistry) -> None:
    rig = Rig(registry)
    rig.run(1.0)
    assert rig.reading(CONTACT) == (0.0, 0, STATUS_OK)  # brake fill 40 %: not full
    rig.scp.inject(CONTACT, "forced", StuckAt(1.0))
    rig.run(0.5)
    assert rig.reading(CONTACT) == (1.0, 1, STATUS_OK)
    rig.scp.clear("forced")
    rig.run(0.5)
    assert rig.reading(CONTACT) == (0.0, 0, STATUS_OK)


# -- several faults, clearing --


def test_faults_on_one_channel_apply_in_injection_order(registry: ChannelRegistry) -> None:
    rig = Rig(registry)
    rig.run(1.0)
    rig.scp.inject(COMPUTED, "stuck", StuckAt(10.0))
    rig.scp.inject(COMPUTED, "offset", Offset(2.0))
    rig.run(0.1)
    assert rig.reading(COMPUTED)[0] == pytest.approx(12.0)  # stuck, then offset
    rig.scp.clear("stuck")
    rig.scp.clear("offset")
    rig.scp.inject(COMPUTED, "offset", Offset(2.0))
    rig.scp.inject(COMPUTED, "stuck", StuckAt(10.0))
    rig.run(0.1)
    assert rig.reading(COMPUTED)[0] == pytest.approx(10.0)  # the stuck value wins
    rig.scp.inject(COMPUTED, "dropout", Dropout())
    rig.run(0.1)
    assert math.isnan(rig.reading(COMPUTED)[0])  # output stage: after every value fault
    assert rig.scp.active_faults() == {
        "offset": [COMPUTED],
        "stuck": [COMPUTED],
        "dropout": [COMPUTED],
    }


@pytest.mark.parametrize(
    "fault",
    [StuckAt(650.0), Offset(25.0), Drift(3.0), Noise(5.0, 1), Spikes(50.0, 0.5, 2), Dropout()],
    ids=lambda f: type(f).__name__,
)
def test_clear_restores_the_healthy_reading(registry: ChannelRegistry, fault: ChannelFault) -> None:
    names = [THERMOCOUPLE, CURRENT_LOOP, COMPUTED]
    faulty, healthy = pair(registry)
    for name in names:
        faulty.scp.inject(name, "fault", fault)
    faulty.run(1.0)
    healthy.run(1.0)
    assert faulty.scp.active_faults() == {"fault": names}
    faulty.scp.clear("fault")
    assert faulty.scp.active_faults() == {}
    faulty.run(0.2)
    healthy.run(0.2)
    for name in names:  # the chains kept their lag and noise draws: readings are exact
        assert faulty.reading(name) == healthy.reading(name), name
    for k, chain in enumerate(faulty.scp.chains):  # every channel back on the plain path
        assert faulty.scp._samplers[k] == chain.sample


def test_one_fault_id_covers_several_channels(registry: ChannelRegistry) -> None:
    rig = Rig(registry)
    rig.run(1.0)
    for name in ("p_oil_bearing_1_kpa", "p_oil_bearing_2_kpa"):
        rig.scp.inject(name, "oil", StuckAt(123.0))
    rig.scp.inject(CURRENT_LOOP, "fuel", OpenCircuit())
    rig.run(0.2)
    assert rig.scp.active_faults() == {
        "oil": ["p_oil_bearing_1_kpa", "p_oil_bearing_2_kpa"],
        "fuel": [CURRENT_LOOP],
    }
    assert [name for name, _ in rig.scp.faults_on("p_oil_bearing_2_kpa")] == ["oil"]
    rig.scp.clear("oil")
    rig.scp.clear("oil")  # clearing is idempotent
    rig.scp.clear("never-injected")
    rig.run(0.2)
    assert rig.scp.active_faults() == {"fuel": [CURRENT_LOOP]}
    assert rig.reading("p_oil_bearing_1_kpa")[0] != pytest.approx(123.0, abs=1.0)
    assert rig.reading(CURRENT_LOOP)[2] == STATUS_FAULT_LOW


def test_each_channel_of_one_fault_id_has_its_own_noise(registry: ChannelRegistry) -> None:
    faulty, healthy = pair(registry)
    names = ["p_oil_bearing_1_kpa", "p_oil_bearing_2_kpa"]
    noise = Noise(20.0, seed=3)
    for name in names:
        faulty.scp.inject(name, "noise", noise)
    faulty.run(1.0)
    healthy.run(1.0)
    one, two = (faulty.reading(n)[0] - healthy.reading(n)[0] for n in names)
    assert one != pytest.approx(two, abs=1.0)


# -- misfits and bad input --


@pytest.mark.parametrize(
    ("name", "fault", "kind"),
    [
        (CONTACT, Offset(1.0), "contact"),
        (CONTACT, Noise(1.0), "contact"),
        (CONTACT, Drift(1.0), "contact"),
        (CONTACT, Spikes(1.0, 0.1), "contact"),
        (CONTACT, OpenCircuit(), "contact"),
        (CONTACT, Saturation(), "contact"),
        (VOLTAGE, OpenCircuit(), "voltage"),
        (BRIDGE, OpenCircuit(), "bridge"),
        (COMPUTED, OpenCircuit(), "computed"),
        (PICKUP, OpenCircuit(), "speed_pickup"),
        (COMPUTED, Saturation(), "computed"),
        (PICKUP, Saturation(), "speed_pickup"),
    ],
)
def test_a_fault_that_does_not_fit_the_channel_is_a_config_error(
    registry: ChannelRegistry, name: str, fault: ChannelFault, kind: str
) -> None:
    scp = ScpSystem(registry, 0)
    with pytest.raises(ConfigError, match=rf"does not apply to '{name}', a {kind} channel"):
        scp.inject(name, "misfit", fault)
    assert scp.active_faults() == {}


def test_a_discrete_channel_sticks_at_0_or_1_only(registry: ChannelRegistry) -> None:
    scp = ScpSystem(registry, 0)
    with pytest.raises(ConfigError, match=r"needs 0 or 1, got 0\.5"):
        scp.inject(CONTACT, "forced", StuckAt(0.5))


def test_an_unknown_channel_lists_close_matches(registry: ChannelRegistry) -> None:
    scp = ScpSystem(registry, 0)
    with pytest.raises(ConfigError, match=r"no SCP or discrete channel named 't_exhuast_03_c'.*"):
        scp.inject("t_exhuast_03_c", "typo", Offset(1.0))
    with pytest.raises(ConfigError, match="close matches: t_exhaust_03_c"):
        scp.inject("t_exhuast_03_c", "typo", Offset(1.0))
    with pytest.raises(ConfigError, match="it is an RCP channel"):
        scp.inject("acc_gg_1_g", "rcp", Offset(1.0))
    with pytest.raises(ConfigError) as unknown:
        scp.inject("no_such_thing", "typo", Offset(1.0))
    assert "close matches" not in str(unknown.value)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: StuckAt(math.nan), "StuckAt.value: must be a finite number"),
        (lambda: Offset(math.inf), "Offset.delta: must be a finite number"),
        (lambda: Drift(math.nan), "Drift.rate_per_s: must be a finite number"),
        (lambda: Noise(-1.0), "Noise.sigma: must be >= 0"),
        (lambda: Spikes(1.0, 1.5), r"Spikes.probability: must be in \[0, 1\]"),
    ],
)
def test_bad_fault_parameters_are_config_errors(make: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        make()  # type: ignore[operator]


# -- RCP channels --


@pytest.fixture()
def rcp(registry: ChannelRegistry) -> RcpSystem:
    system = RcpSystem(registry, 25600.0, seed=1)
    system.block(256, 10500.0, 6500.0)
    return system


def _row(system: RcpSystem, name: str) -> int:
    return [s.name for s in system.specs].index(name)


def test_rcp_stuck_at_offset_saturation_and_dropout(
    registry: ChannelRegistry, rcp: RcpSystem
) -> None:
    twin = RcpSystem(registry, 25600.0, seed=1)
    twin.block(256, 10500.0, 6500.0)
    full_scale = float(rcp._full_scale[_row(rcp, "acc_gg_3_g"), 0])
    rcp.inject("acc_gg_1_g", "stuck", StuckAt(3.0))
    rcp.inject("acc_gg_2_g", "offset", Offset(1.5))
    rcp.inject("acc_gg_3_g", "saturated", Saturation())
    rcp.inject("acc_gg_4_g", "dropout", Dropout())
    rcp.inject("acc_gg_5_g", "held", Dropout(hold_last=True))
    last = float(rcp._last_block[_row(rcp, "acc_gg_5_g"), -1])  # type: ignore[index]
    block, healthy = rcp.block(256, 10500.0, 6500.0), twin.block(256, 10500.0, 6500.0)
    assert np.allclose(block[_row(rcp, "acc_gg_1_g")], 3.0, atol=1e-5)
    assert np.allclose(block[1] - healthy[1], 1.5, atol=1e-4)
    assert np.allclose(block[_row(rcp, "acc_gg_3_g")], full_scale, rtol=1e-6)
    assert np.isnan(block[_row(rcp, "acc_gg_4_g")]).all()
    assert (block[_row(rcp, "acc_gg_5_g")] == np.float32(last)).all()
    assert np.array_equal(block[6:], healthy[6:])  # the other channels are untouched
    assert rcp.active_faults() == {
        "stuck": ["acc_gg_1_g"],
        "offset": ["acc_gg_2_g"],
        "saturated": ["acc_gg_3_g"],
        "dropout": ["acc_gg_4_g"],
        "held": ["acc_gg_5_g"],
    }
    for fault_id in ("stuck", "offset", "saturated", "dropout", "held"):
        rcp.clear(fault_id)
    assert np.array_equal(rcp.block(256, 10500.0, 6500.0), twin.block(256, 10500.0, 6500.0))


def test_rcp_faults_that_do_not_fit_and_unknown_names(rcp: RcpSystem) -> None:
    with pytest.raises(ConfigError, match="Noise does not apply to 'acc_gg_1_g', a vibration"):
        rcp.inject("acc_gg_1_g", "noise", Noise(1.0))
    with pytest.raises(ConfigError, match="OpenCircuit does not apply"):
        rcp.inject("strain_shaft_1_ue", "open", OpenCircuit())
    with pytest.raises(ConfigError, match="no RCP channel named 'acc_gg_7_g'; close matches"):
        rcp.inject("acc_gg_7_g", "typo", Offset(1.0))
    assert rcp.active_faults() == {}
