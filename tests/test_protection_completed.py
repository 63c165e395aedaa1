"""The protection system completed (fast time mode, offline gateways): the gas-generator
overspeed trip from its physical cause, how a channel in NE43 fault votes (the
``faulted_channels`` policies on a 2-out-of-3 overspeed vote), and the flame trips on the
flame scanners' channels."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from hilgw.channels.faults import Offset, OpenCircuit, StuckAt
from hilgw.channels.schema import AnalogChannelParams
from hilgw.channels.status import STATUS_FAULT_LOW
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import load_profile
from hilgw.profile.schema import Profile
from hilgw.protection.params import (
    FaultedChannels,
    ProtectionParams,
    TripParams,
    channel_problems,
)
from hilgw.runtime.gateway import Gateway

TRANSMITTERS = [f"n_t_transmitter_{i}_rpm" for i in (1, 2, 3)]
VOTED_TRIP = "gg_overspeed_transmitters"
VOTED_ABOVE_RPM = 11000.0  # as the default profile's gg_overspeed_voted
NOMINAL_N_T_RPM = 10650.0  # the gas generator at 12 MW, 6,500 rpm (the RCP references)


def _run(gateway: Gateway, duration_s: float, until: Callable[[], bool] | None = None) -> float:
    """Run cycle by cycle for ``duration_s`` (or until ``until``); the peak true n_T."""
    end_s = gateway.clock.bench_time_s + duration_s
    peak = gateway.bench.plant.n_t_rpm
    while gateway.clock.bench_time_s < end_s - 1e-9:
        gateway.clock.wait(gateway.stop_event)
        gateway.cycle()
        peak = max(peak, gateway.bench.plant.n_t_rpm)
        if until is not None and until():
            break
    return peak


def _gateway(
    profile: Profile | None = None, steady: tuple[float, float] = (6500.0, 12000.0)
) -> Gateway:
    gateway = Gateway(profile or load_profile(), controller="internal", time_mode="fast")
    gateway.bench.set_steady(speed_rpm=steady[0], power_kw=steady[1])
    return gateway


def _protection_texts(gateway: Gateway) -> list[str]:
    return [e.text for e in gateway.event_log if e.kind == "protection"]


def _with_trips(profile: Profile, trips: list[TripParams]) -> Profile:
    protection = profile.protection.model_copy(update={"trips": trips})
    return profile.model_copy(update={"protection": protection})


# -- 1. gas-generator overspeed --------------------------------------------------------


def _overfuel(gateway: Gateway) -> None:
    """A stuck-open fuel valve at maximum power with an over-delivering metering valve
    (30 % extra fuel): nothing the governor does can take the fuel back, n_T climbs past
    its 10,900 rpm cap."""
    plant = gateway.bench.plant
    plant.set_fault("fuel_valve_stuck", True)
    plant.set_fault("fuel_metering_excess", 0.3)


def test_a_stuck_fuel_valve_at_high_fuel_trips_on_gas_generator_overspeed() -> None:
    gateway = _gateway(steady=(6730.0, 13332.0))
    protection = gateway.protection
    trip = next(t for t in gateway.profile.protection.trips if t.name == "gg_overspeed")
    assert trip.above is not None
    _run(gateway, 2.0)
    assert not protection.tripped
    _overfuel(gateway)
    peak = _run(gateway, 30.0, until=lambda: protection.tripped)
    assert protection.tripped and protection.cause == "gg_overspeed", _protection_texts(gateway)
    assert gateway.bench.plant.n_t_rpm == pytest.approx(trip.above, abs=15.0)  # 1 ms late
    peak = max(peak, _run(gateway, 3.0))
    # the trip reads the 1 kHz measurement (0.5 rpm noise): it fires within a few rpm of
    # the threshold, and the fuel shut-off ends the rise
    assert trip.above - 5.0 < peak < trip.above + 150.0
    assert gateway.bench.plant.snapshot()["g_f_kg_s"] < 0.01  # the shut-off valve closed
    assert gateway.bench.sequence.state in ("rundown", "off")
    # the shut-off valve put the flame out under a stuck-open regulator: a condition of
    # the shutdown, so the flame failure (while_tripped: false) neither fires nor holds
    # the reset off
    assert protection.causes == ["gg_overspeed"] and protection.active() == []


def test_the_voted_pickups_back_the_fast_gas_generator_overspeed_trip_up() -> None:
    """With the 1 kHz measurement's trip disabled (a failed period counter), the 2oo3
    of the 20 Hz pickups trips at the same setting (a 50 ms gate, 10 rpm per pulse)."""
    profile = load_profile()
    trips = [
        t.model_copy(update={"enabled": False}) if t.name == "gg_overspeed" else t
        for t in profile.protection.trips
    ]
    gateway = _gateway(_with_trips(profile, trips), steady=(6730.0, 13332.0))
    protection = gateway.protection
    _run(gateway, 2.0)
    _overfuel(gateway)
    peak = _run(gateway, 30.0, until=lambda: protection.tripped)
    assert protection.cause == "gg_overspeed_voted", _protection_texts(gateway)
    peak = max(peak, _run(gateway, 3.0))
    assert VOTED_ABOVE_RPM - 10.0 < peak < VOTED_ABOVE_RPM + 250.0  # 10 rpm per pulse
    assert gateway.bench.plant.snapshot()["g_f_kg_s"] < 0.01


# -- 2. a channel in fault votes as the profile says ------------------------------------


def _transmitter_profile(
    policy: FaultedChannels | None, protection_policy: FaultedChannels = "trip"
) -> Profile:
    """The default bench plus three 4-20 mA n_T speed transmitters (frequency-to-current
    converters, as benches wire speed into PLC analog inputs) voted 2oo3 at 11,000 rpm:
    a magnetic pickup has no current loop to break, a transmitter has (NE43)."""
    profile = load_profile()
    transmitters = AnalogChannelParams.model_validate(
        {
            "name": "n_t_transmitter_{i}_rpm",
            "count": 3,
            "quantity": "n_t_rpm",
            "unit": "rpm",
            "range": [0, 12000],
            "rate_hz": 50,
            "sensor": {"kind": "current_loop"},
            "time_constant_s": 0.02,
            "noise": 1.0,
        }
    )
    acquisition = profile.acquisition.model_copy(
        update={"scp": [*profile.acquisition.scp, transmitters]}
    )
    voted = TripParams(
        name=VOTED_TRIP,
        channels=TRANSMITTERS,
        vote=2,
        above=VOTED_ABOVE_RPM,
        faulted_channels=policy,
    )
    protection = profile.protection.model_copy(
        update={"trips": [*profile.protection.trips, voted], "faulted_channels": protection_policy}
    )
    return profile.model_copy(update={"acquisition": acquisition, "protection": protection})


def _high(gateway: Gateway, name: str) -> None:
    """A transmitter reading 800 rpm high (above the trip: 11,450 against 11,000 rpm)."""
    gateway.acquisition.scp.inject(name, f"high-{name}", Offset(800.0))


def _open(gateway: Gateway, name: str) -> None:
    gateway.acquisition.scp.inject(name, f"open-{name}", OpenCircuit())


def test_trip_policy_an_open_loop_votes_toward_the_trip() -> None:
    """``trip``: the open loop reads a quarter span below range (by accident it would
    never vote overspeed), but its NE43 fault-low bit makes it a trip vote: the 2oo3
    degrades to 1oo2, so one more high transmitter trips."""
    gateway = _gateway(_transmitter_profile("trip"))
    protection = gateway.protection
    _run(gateway, 0.5)
    _open(gateway, TRANSMITTERS[0])
    _run(gateway, 0.5)
    value, _, status = gateway.acquisition.scp.reading(TRANSMITTERS[0])
    assert status & STATUS_FAULT_LOW and value < 0.0
    assert not protection.tripped
    texts = _protection_texts(gateway)
    assert any(
        f"{VOTED_TRIP}: {TRANSMITTERS[0]} in fault" in t and "voting trip, vote 1oo2" in t
        for t in texts
    ), texts
    _high(gateway, TRANSMITTERS[1])
    _run(gateway, 0.5, until=lambda: protection.tripped)
    assert protection.cause == VOTED_TRIP, _protection_texts(gateway)
    trip_text = next(t for t in _protection_texts(gateway) if t.startswith("TRIP"))
    assert f"{TRANSMITTERS[0]} " in trip_text and "(fault)" in trip_text
    assert f"1 of 3 above {VOTED_ABOVE_RPM:g}" in trip_text and "vote 1oo2" in trip_text


def test_trip_policy_two_open_loops_trip_at_once() -> None:
    gateway = _gateway(_transmitter_profile("trip"))
    _run(gateway, 0.5)
    _open(gateway, TRANSMITTERS[0])
    _open(gateway, TRANSMITTERS[2])
    _run(gateway, 0.5, until=lambda: gateway.protection.tripped)
    assert gateway.protection.cause == VOTED_TRIP
    # the cause persists while the loops are open: no reset
    assert not gateway.protection.reset()
    assert f"rejected: {VOTED_TRIP} still beyond limits" in _protection_texts(gateway)[-1]


def test_exclude_policy_an_open_loop_leaves_a_two_out_of_two() -> None:
    """``exclude``: the open loop leaves the vote, 2 of the 2 healthy are needed; an event
    says so, and another when the loop is mended."""
    gateway = _gateway(_transmitter_profile("exclude"))
    protection = gateway.protection
    _run(gateway, 0.5)
    _open(gateway, TRANSMITTERS[0])
    _run(gateway, 0.5)
    texts = _protection_texts(gateway)
    assert any(
        f"{VOTED_TRIP}: {TRANSMITTERS[0]} in fault" in t
        and "excluded from the vote, vote 2oo2 (1 in fault excluded)" in t
        for t in texts
    ), texts
    _high(gateway, TRANSMITTERS[1])
    _run(gateway, 1.0)
    assert not protection.tripped  # 1 of the 2 healthy: below the vote
    _high(gateway, TRANSMITTERS[2])
    _run(gateway, 0.5, until=lambda: protection.tripped)
    assert protection.cause == VOTED_TRIP
    assert "vote 2oo2" in next(t for t in _protection_texts(gateway) if t.startswith("TRIP"))
    gateway.acquisition.scp.clear(f"open-{TRANSMITTERS[0]}")
    _run(gateway, 0.2)
    mended = [t for t in _protection_texts(gateway) if "healthy again" in t]
    assert mended and f"{TRANSMITTERS[0]} healthy again" in mended[0]
    assert mended[0].endswith("vote 2oo3")


def test_exclude_policy_without_a_healthy_channel_trips() -> None:
    gateway = _gateway(_transmitter_profile("exclude"))
    _run(gateway, 0.5)
    for name in TRANSMITTERS:
        _open(gateway, name)
    _run(gateway, 0.5, until=lambda: gateway.protection.tripped)
    assert gateway.protection.cause == VOTED_TRIP
    assert any("no healthy channel of 3" in t for t in _protection_texts(gateway))


def test_a_trip_without_a_policy_follows_the_protection() -> None:
    gateway = _gateway(_transmitter_profile(None, protection_policy="exclude"))
    _run(gateway, 0.5)
    _open(gateway, TRANSMITTERS[0])
    _high(gateway, TRANSMITTERS[1])
    _run(gateway, 1.0)
    assert not gateway.protection.tripped  # excluded, as the protection says
    gateway = _gateway(_transmitter_profile(None, protection_policy="trip"))
    _run(gateway, 0.5)
    _open(gateway, TRANSMITTERS[0])
    _high(gateway, TRANSMITTERS[1])
    _run(gateway, 1.0, until=lambda: gateway.protection.tripped)
    assert gateway.protection.cause == VOTED_TRIP


def test_the_default_profile_states_its_policy() -> None:
    profile = load_profile()
    assert profile.protection.faulted_channels == "trip"
    overspeed = [t for t in profile.protection.trips if "overspeed" in t.name]
    assert overspeed and all(t.faulted_channels in (None, "trip") for t in overspeed)


def test_an_unknown_policy_is_a_schema_error() -> None:
    with pytest.raises(ValueError, match="faulted_channels"):
        ProtectionParams.model_validate({"faulted_channels": "ignore"})
    with pytest.raises(ValueError, match="faulted_channels"):
        TripParams.model_validate(
            {"name": "x", "channels": ["a"], "above": 1.0, "faulted_channels": "vote"}
        )


# -- 3. flame detection on the flame scanners' channels ---------------------------------


def _flame_readings(gateway: Gateway) -> list[float]:
    scp = gateway.acquisition.scp
    return [scp.reading(f"flame_detected_{i}")[0] for i in (1, 2)]


def test_a_flame_out_darkens_the_scanners_and_the_sequence_cuts_the_fuel() -> None:
    """The flame goes out at nominal: N_E = 0 at once, both scanners read no flame (not
    the fuel flow, which still runs), the sequence runs the engine down and its closed
    fuel gate ends the unburnt fuel within the flame-failure time: no trip."""
    gateway = _gateway()
    _run(gateway, 1.0)
    assert _flame_readings(gateway) == [1.0, 1.0]
    gateway.bench.plant.set_fault("flame_out", True)
    _run(gateway, 0.2)  # the discrete channels sample at 10 Hz
    snapshot = gateway.bench.plant.snapshot()
    assert snapshot["n_e_kw"] == 0.0 and snapshot["flame_intensity"] == 0.0
    assert _flame_readings(gateway) == [0.0, 0.0]
    assert gateway.bench.sequence.state == "rundown"
    _run(gateway, 5.0)
    assert gateway.bench.plant.snapshot()["g_f_kg_s"] < 0.01
    assert not gateway.protection.tripped, _protection_texts(gateway)


def test_a_flame_out_with_a_stuck_fuel_valve_trips_on_flame_failure() -> None:
    """The same flame-out with the regulator stuck open: unburnt fuel keeps flowing into
    a hot engine, the scanners see no flame, the flame-failure trip closes the shut-off
    valve."""
    gateway = _gateway()
    protection = gateway.protection
    _run(gateway, 1.0)
    plant = gateway.bench.plant
    plant.set_fault("fuel_valve_stuck", True)
    plant.set_fault("flame_out", True)
    out_s = gateway.clock.bench_time_s
    _run(gateway, 5.0, until=lambda: protection.tripped)
    assert protection.cause == "flame_failure", _protection_texts(gateway)
    assert protection.tripped_at_s is not None and protection.tripped_at_s - out_s < 1.5
    _run(gateway, 1.0)
    assert plant.snapshot()["g_f_kg_s"] < 0.01


def test_a_normal_stop_does_not_trip_on_flame_failure() -> None:
    """A normal stop closes the fuel gate: the flame blows out lean, the fuel is gone
    within the flame-failure time, so no trip (the flame-out is expected)."""
    gateway = _gateway()
    _run(gateway, 1.0)
    gateway.bench.sequence.stop(gateway.clock.bench_time_s)
    _run(gateway, 20.0)
    assert not gateway.bench.plant.flame_on
    assert _flame_readings(gateway) == [0.0, 0.0]
    assert not gateway.protection.tripped, _protection_texts(gateway)


def test_the_start_sequence_sees_light_off_through_the_scanners() -> None:
    """Both scanners blind (stuck dark): the plant lights, but the sequence, which sees
    the flame only through them, waits in ignition and the light-off timeout trips."""
    gateway = Gateway(load_profile(), controller="internal", time_mode="fast")
    scp = gateway.acquisition.scp
    for i in (1, 2):
        scp.inject(f"flame_detected_{i}", f"blind-{i}", StuckAt(0.0))
    gateway.bench.sequence.start(gateway.clock.bench_time_s)
    lit: list[bool] = []

    def tripped() -> bool:
        lit.append(gateway.bench.plant.flame_on)
        return gateway.protection.tripped

    _run(gateway, 120.0, until=tripped)
    assert gateway.protection.cause == "no_light_off", _protection_texts(gateway)
    assert any(lit)  # the combustion was there, the control system did not see it
    events = [e.text for e in gateway.event_log if e.kind == "sequence"]
    assert not any("light-off detected" in text for text in events), events


def test_flame_scanners_must_be_scp_channels() -> None:
    profile = load_profile()
    registry = build_artifacts(profile).registry
    params = profile.protection.model_copy(update={"flame_scanners": ["flame_nope", "stop"]})
    fields = [field for field, _ in channel_problems(params, registry)]
    assert fields == ["protection.flame_scanners.0", "protection.flame_scanners.1"]
