"""Operator requests over Zenoh (the ``op`` queryable), with real gateways behind loopback
TCP and a real Zenoh client session (scouting off): checked by the rule of every command,
refused with specific reasons and counted, logged with the operator's name; manual control
of the internal controllers (a running scenario program stops, the run goes on), a trip
reset pulse, a scenario stop; the status record's operator-station fields; the scenario
driver's assertion verdicts as events.
"""

from __future__ import annotations

import json
import os
import queue
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from hilgw.endpoints.zenoh.endpoint import MAX_COMMAND_BYTES, ZenohEndpoint
from hilgw.endpoints.zenoh.session import client_session
from hilgw.launch import build_gateway
from hilgw.profile.loader import load_profile
from hilgw.runtime.gateway import Gateway
from hilgw.scenarios.driver import ScenarioDriver
from hilgw.scenarios.loader import load_scenario
from hilgw.scenarios.runner import offline_gateway
from livegateway import Running, free_port, wait_for

START_RPM = 6500.0
START_KW = 12000.0
CAN_CHANNELS = iter(range(10_000))


# -- helpers --


def make_gateway(controller: str = "internal", **kwargs: Any) -> tuple[Gateway, int]:
    """A real-time gateway, Zenoh on a free loopback port, no Modbus, no socketcand."""
    port = free_port()
    gateway = build_gateway(
        None,
        controller=controller,  # type: ignore[arg-type]
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"hilgw-operator-test-{os.getpid()}-{next(CAN_CHANNELS)}",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen=f"tcp/127.0.0.1:{port}",
        **kwargs,
        opcua_port=-1,
    )
    return gateway, port


def zenoh_of(gateway: Gateway) -> ZenohEndpoint:
    endpoint = next(e for e in gateway.endpoints if e.kind == "zenoh")
    assert isinstance(endpoint, ZenohEndpoint)
    return endpoint


@dataclass
class Station:
    """A gateway running live and an operator station's Zenoh client session to it."""

    gateway: Gateway
    endpoint: ZenohEndpoint
    session: Any

    @property
    def root(self) -> str:
        return self.endpoint.root

    def ask(self, request: dict[str, Any] | str | bytes, timeout_s: float = 3.0) -> Any:
        """The JSON reply of the ``op`` queryable to ``request``."""
        payload = json.dumps(request) if isinstance(request, dict) else request
        replies = list(self.session.get(f"{self.root}/op", payload=payload, timeout=timeout_s))
        assert len(replies) == 1, replies
        assert replies[0].ok is not None, replies[0].err.payload.to_string()
        assert str(replies[0].ok.key_expr) == f"{self.root}/op"
        return json.loads(replies[0].ok.payload.to_bytes())

    def events(self, kind: str) -> list[str]:
        return [event.text for event in self.gateway.event_log if event.kind == kind]


def _answered(session: Any, selector: str) -> bool:
    return any(reply.ok is not None for reply in session.get(selector, timeout=1.0))


@pytest.fixture()
def station_factory() -> Iterator[Any]:
    """Start gateways (``station_factory(controller, **build_gateway kwargs)``), each with
    a client session that reached it; all stopped at the end of the test."""
    opened: list[tuple[Running, Any]] = []

    def start(controller: str = "internal", **kwargs: Any) -> Station:
        gateway, port = make_gateway(controller, **kwargs)
        running = Running(gateway).start()
        session = client_session([f"tcp/127.0.0.1:{port}"])
        opened.append((running, session))
        station = Station(gateway, zenoh_of(gateway), session)
        assert wait_for(lambda: _answered(session, f"{station.root}/meta/health"), 10.0)
        return station

    yield start
    for running, session in opened:
        session.close()
        running.stop()


@pytest.fixture(scope="module")
def external_station() -> Iterator[Station]:
    """One external-controller gateway (no heartbeat: nothing is applied) for the checks."""
    gateway, port = make_gateway("external", start_speed_rpm=START_RPM, start_power_kw=START_KW)
    with Running(gateway):
        session = client_session([f"tcp/127.0.0.1:{port}"])
        try:
            station = Station(gateway, zenoh_of(gateway), session)
            assert wait_for(lambda: _answered(session, f"{station.root}/meta/health"), 10.0)
            yield station
        finally:
            session.close()


def command(values: dict[str, float], operator: str = "alice") -> dict[str, Any]:
    return {"operator": operator, "action": "command", "values": values}


# -- checks: refused with a specific reason, counted, logged --


TOO_LARGE = (
    json.dumps({"operator": "alice", "action": "command", "values": {"loading_mode": 1}})
    + " " * MAX_COMMAND_BYTES
)

REFUSALS = [
    pytest.param(
        command({"speed_setpoint_rpm": 9000}),
        "out_of_range",
        "speed_setpoint_rpm = 9000 rpm outside 0..8000",
        id="speed-out-of-range",
    ),
    pytest.param(
        command({"loading_mode": 7}), "out_of_range", "loading_mode = 7", id="mode-out-of-range"
    ),
    pytest.param(
        command({"loading_mode": 1.5}), "out_of_range", "not a whole number", id="mode-fraction"
    ),
    pytest.param(
        command({"loading_mode": 1, "warp_drive": 1}),
        "unknown_command",
        "'warp_drive' is not a command of this bench",
        id="unknown-command",
    ),
    pytest.param(command({"heartbeat": 3}), "not_for_operators", "alive counter", id="heartbeat"),
    pytest.param(
        command({"trip_reset": 1}), "not_for_operators", 'action "trip_reset"', id="held-reset"
    ),
    pytest.param(
        command({"speed_setpoint_rpm": True}), "malformed", "is not a number", id="bool-value"
    ),
    pytest.param('{"operator": "alice", "action": ', "malformed", "is not JSON", id="bad-json"),
    pytest.param("[1, 2]", "malformed", "not a JSON object", id="array"),
    pytest.param("", "malformed", "empty request", id="empty"),
    pytest.param(
        {"action": "command", "values": {"loading_mode": 1}},
        "operator",
        "operator: missing",
        id="no-operator",
    ),
    pytest.param(command({"loading_mode": 1}, ""), "operator", "1 to 64", id="empty-operator"),
    pytest.param(command({"loading_mode": 1}, "x" * 65), "operator", "1 to 64", id="long-name"),
    pytest.param(
        command({"loading_mode": 1}, "al\nice"), "operator", "printable", id="control-char"
    ),
    pytest.param(
        {"operator": 7, "action": "command", "values": {}}, "operator", "1 to 64", id="number"
    ),
    pytest.param(
        {"operator": "alice", "action": "warp"}, "action", "not one of command", id="action"
    ),
    pytest.param({"operator": "alice"}, "action", "action: missing", id="no-action"),
    pytest.param(
        {"operator": "alice", "action": "command"}, "values", "at least one", id="no-values"
    ),
    pytest.param(
        {"operator": "alice", "action": "trip_reset", "values": {"loading_mode": 1}},
        "values",
        "takes no values",
        id="values-for-reset",
    ),
    pytest.param(
        {"operator": "alice", "action": "command", "values": [1]},
        "values",
        "JSON object",
        id="values-array",
    ),
    pytest.param(
        {"operator": "alice", "action": "command", "values": {"loading_mode": 1}, "x": 1},
        "malformed",
        "unknown field(s) x",
        id="extra-field",
    ),
    pytest.param(TOO_LARGE, "payload_too_large", "not parsed", id="too-large"),
    pytest.param(
        {"operator": "alice", "action": "scenario_stop"},
        "refused",
        "no scenario program is running",
        id="no-program",
    ),
]


@pytest.mark.parametrize(("request_", "reason", "text"), REFUSALS)
def test_bad_requests_are_refused_with_a_specific_reason_and_counted(
    external_station: Station, request_: Any, reason: str, text: str
) -> None:
    counters = external_station.endpoint.counters
    before = dict(counters)
    values_before = dict(external_station.gateway.commands.values)
    reply = external_station.ask(request_)
    assert reply["accepted"] is False
    assert text in reply["reason"]
    assert set(reply) == {"accepted", "reason"}
    assert counters["op_rejected"] == before.get("op_rejected", 0) + 1
    assert counters[f"op_rejected_{reason}"] == before.get(f"op_rejected_{reason}", 0) + 1
    assert counters["op_accepted"] == before.get("op_accepted", 0)
    assert counters["rejected"] == before.get("rejected", 0)  # not a fieldbus rejection
    time.sleep(0.01)  # a cycle boundary, where accepted values would be applied
    assert external_station.gateway.commands.values == values_before
    refusal = f": refused: {reply['reason']}"
    assert any(t.endswith(refusal) for t in external_station.events("operator"))


def test_refusals_name_the_operator_when_it_was_given(external_station: Station) -> None:
    reply = external_station.ask(command({"speed_setpoint_rpm": 9000}, "bob"))
    assert not reply["accepted"]
    assert f"bob: refused: {reply['reason']}" in external_station.events("operator")
    reply = external_station.ask({"action": "command", "values": {"loading_mode": 1}})
    assert f"(no operator): refused: {reply['reason']}" in external_station.events("operator")


def test_external_controller_command_goes_to_the_command_state(
    external_station: Station,
) -> None:
    gateway = external_station.gateway
    counters = external_station.endpoint.counters
    accepted = counters["op_accepted"]
    reply = external_station.ask(command({"loading_mode": 2, "torque_setpoint_knm": 12.5}))
    assert reply["accepted"] is True, reply
    assert set(reply) == {"accepted", "text"}
    assert "like a fieldbus command" in reply["text"]
    assert "heartbeat" in reply["text"]  # none yet: nothing applies before it
    assert counters["op_accepted"] == accepted + 1
    values = gateway.commands.values
    assert wait_for(lambda: values["loading_mode"] == 2.0, 1.0)
    assert values["torque_setpoint_knm"] == 12.5
    assert "alice: loading_mode=2 torque_setpoint_knm=12.5" in external_station.events("operator")
    assert gateway.operators.manual == ""  # an external controller's bench: no takeover
    assert gateway.bench.dyno.mode == "speed"  # not applied: no controller seen


# -- manual control of the internal controllers --


def test_operator_takes_manual_control_of_a_static_point(station_factory: Any) -> None:
    station = station_factory(start_speed_rpm=START_RPM, start_power_kw=START_KW)
    gateway = station.gateway
    assert gateway.bench.governor.mode == "power"
    target = 6400.0
    reply = station.ask(command({"loading_mode": 1, "speed_setpoint_rpm": target}))
    assert reply["accepted"] is True, reply
    assert "manual control" in reply["text"]
    assert gateway.operators.manual == "alice"
    events = station.events("operator")
    assert "alice took manual control from the internal controllers" in events
    assert f"alice: loading_mode=1 speed_setpoint_rpm={target:g}" in events
    # the governor keeps its mode and setpoint (seeded from the bench), the brake follows
    seeded = gateway.commands.values
    assert seeded["governor_mode"] == 3.0 and seeded["power_setpoint_kw"] == START_KW
    plant = gateway.bench.plant
    assert wait_for(lambda: abs(plant.n_fr_rpm - target) < 15.0, 20.0, 0.05), plant.n_fr_rpm
    assert gateway.bench.governor.mode == "power"
    assert gateway.bench.governor.setpoint == START_KW
    assert not gateway.commands.watchdog.fired  # no heartbeat, and none supervised
    status = gateway.status()
    assert status.manual_operator == "alice" and "MANUAL alice" in status.line()
    # a second operator takes over from the first
    reply = station.ask(command({"speed_setpoint_rpm": target}, "bob"))
    assert reply["accepted"] and gateway.operators.manual == "bob"
    assert "bob took manual control from alice" in station.events("operator")


@pytest.mark.parametrize(
    ("request_", "event"),
    [
        pytest.param(
            command({"loading_mode": 1, "speed_setpoint_rpm": 1000}),
            "alice took manual control; scenario 'Table 2 acceptance test program' stopped "
            "at step 1 of 10 (start-up)",
            id="command",
        ),
        pytest.param(
            {"operator": "alice", "action": "scenario_stop", "values": {}},
            "alice stopped scenario 'Table 2 acceptance test program' at step 1 of 10 (start-up)",
            id="scenario_stop",
        ),
    ],
)
def test_operator_stops_the_program_and_the_run_goes_on(
    station_factory: Any, request_: dict[str, Any], event: str
) -> None:
    station = station_factory(scenario="table2-acceptance")
    gateway = station.gateway
    driver = gateway.program
    assert isinstance(driver, ScenarioDriver)
    assert wait_for(lambda: driver.index == 0, 5.0)
    status = gateway.status()
    assert (status.program, status.program_step, status.program_steps) == (
        "Table 2 acceptance test program",
        1,
        10,
    )
    assert status.program_step_name == "start-up" and not status.program_done
    reply = station.ask(request_)
    assert reply["accepted"] is True, reply
    assert driver.done and driver.aborted is not None and "alice" in driver.aborted
    assert not driver.passed  # judged as a run stopped early
    assert event in station.events("operator")
    time.sleep(0.5)
    assert not gateway.stop_event.is_set()
    cycle = gateway.clock.cycle
    assert wait_for(lambda: gateway.clock.cycle > cycle + 100, 2.0)  # still running
    assert gateway.status().program_done
    again = station.ask({"operator": "alice", "action": "scenario_stop"})
    assert again == {"accepted": False, "reason": "no scenario program is running"}


# -- trip reset --


def test_trip_reset_clears_a_protection_trip_once(station_factory: Any) -> None:
    station = station_factory(start_speed_rpm=START_RPM, start_power_kw=START_KW)
    gateway = station.gateway
    protection = gateway.protection
    overspeed = next(t for t in protection.trips if t.params.name == "ft_overspeed")
    nothing = station.ask({"operator": "alice", "action": "trip_reset", "values": {}})
    assert nothing["accepted"] and "nothing to reset" in nothing["text"]

    def lower() -> None:
        overspeed.threshold = 5000.0  # the bench's 6500 rpm is now an overspeed

    assert gateway.run_on_cycle(lower, 2.0)
    assert wait_for(lambda: protection.tripped, 2.0)
    assert protection.cause == "ft_overspeed"
    # the condition still holds (n_FR reads above 5000 rpm): refused, stays latched
    refused = station.ask({"operator": "alice", "action": "trip_reset"})
    assert refused["accepted"] is False
    assert "ft_overspeed still beyond limits" in refused["reason"]
    assert protection.tripped

    def restore() -> None:
        overspeed.threshold = 7250.0

    assert gateway.run_on_cycle(restore, 2.0)
    reply = station.ask({"operator": "alice", "action": "trip_reset"})
    assert reply == {"accepted": True, "text": "protection trip ft_overspeed cleared"}
    assert not protection.tripped
    assert gateway.commands.values["trip_reset"] == 0.0  # a pulse: nothing is held
    assert "trip reset (ft_overspeed)" in station.events("protection")
    assert station.events("operator").count("alice: trip reset") == 3
    assert wait_for(lambda: gateway.bench.plant.fuel_shutoff_open, 1.0)


# -- the status record on Zenoh --


def test_status_record_carries_the_operator_station_fields(station_factory: Any) -> None:
    station = station_factory(start_speed_rpm=START_RPM, start_power_kw=START_KW)
    records: queue.Queue[dict[str, Any]] = queue.Queue()
    subscriber = station.session.declare_subscriber(
        f"{station.root}/status", lambda s: records.put(json.loads(s.payload.to_bytes()))
    )
    try:
        record = records.get(timeout=5.0)
        assert record["governor_mode"] == "power" and record["dyno_mode"] == "speed"
        assert record["manual_operator"] == "" and record["program"] == ""
        assert (record["program_step"], record["program_steps"]) == (0, 0)
        assert record["program_step_name"] == "" and record["program_done"] is False
        assert abs(record["wall_time_s"] - time.time()) < 5.0
        assert station.ask(command({"speed_setpoint_rpm": START_RPM}, "carol"))["accepted"]

        def manual() -> bool:
            return records.get(timeout=2.0)["manual_operator"] == "carol"

        assert wait_for(manual, 5.0)
    finally:
        subscriber.undeclare()


# -- assertion verdicts as events --


VERDICTS = """
name: verdicts
reference: physical
start: {speed_rpm: 6500, power_kw: 12000}
steps:
  - name: hold
    duration_s: 1
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
    expect:
      - {value: plant.n_fr_rpm, within: [6400, 6600], after_s: 0.2}
      - {value: plant.n_fr_rpm, above: 7000}
  - name: wait
    until: {value: plant.n_fr_rpm, above: 6000, timeout_s: 1}
"""


def test_assertion_verdicts_are_events_once_each(tmp_path: Path) -> None:
    path = tmp_path / "verdicts.yaml"
    path.write_text(VERDICTS)
    gateway = offline_gateway(load_profile(), lower_level=False)
    driver = ScenarioDriver(gateway, load_scenario(path))
    gateway.program = driver
    gateway.run()
    assert driver.done and len(driver.results) == 3
    events = [e.text for e in gateway.event_log if e.kind == "assertion"]
    expected = [f"{'PASS' if r.passed else 'FAIL'} {r.name}: {r.message}" for r in driver.results]
    assert events == expected
    assert [text.split()[0] for text in events] == ["PASS", "FAIL", "PASS"]
    assert all(entry.kind != "assertion" for entry in driver.timeline)  # the report's own


# -- scenario_start: a bundled scenario becomes the program --


SHORTEST = "sensor-faults"  # the shortest bundled scenario: 26 s from a steady point
SHORTEST_NAME = "sensor fault library"


def scenario_start(name: Any, operator: str = "alice", **extra: Any) -> dict[str, Any]:
    return {"operator": operator, "action": "scenario_start", "scenario": name, **extra}


SCENARIO_REFUSALS = [
    pytest.param(scenario_start("../scenarios/table2-acceptance"), "scenario", "a path", id="up"),
    pytest.param(scenario_start("scenarios/table2-acceptance"), "scenario", "a path", id="dir"),
    pytest.param(scenario_start("/etc/passwd"), "scenario", "a path", id="absolute"),
    pytest.param(scenario_start("..\\table2-acceptance"), "scenario", "a path", id="backslash"),
    pytest.param(scenario_start(".."), "scenario", "a path", id="dotdot"),
    pytest.param(
        scenario_start("table2-acceptance.yml"), "scenario", "suffix other than .yaml", id="yml"
    ),
    pytest.param(scenario_start("table 2"), "scenario", "not a name of 1 to 64", id="space"),
    pytest.param(scenario_start(""), "scenario", "not a name", id="empty"),
    pytest.param(scenario_start(7), "scenario", "is not a name", id="number"),
    pytest.param(
        {"operator": "alice", "action": "scenario_start"}, "scenario", "missing", id="missing"
    ),
    pytest.param(
        scenario_start(SHORTEST, values={"loading_mode": 1}),
        "values",
        "takes no values",
        id="values",
    ),
    pytest.param(
        {"operator": "alice", "action": "scenario_stop", "scenario": SHORTEST},
        "scenario",
        "action scenario_stop names no scenario",
        id="stop-with-scenario",
    ),
    pytest.param(
        scenario_start("no-such-scenario"),
        "unknown_scenario",
        "no bundled scenario 'no-such-scenario' (bundled: brake-water-loss, ",
        id="unknown",
    ),
    pytest.param(
        scenario_start("passwd"), "unknown_scenario", "no bundled scenario", id="not-bundled"
    ),
]


@pytest.mark.parametrize(("request_", "reason", "text"), SCENARIO_REFUSALS)
def test_scenario_start_refusals(
    external_station: Station, request_: dict[str, Any], reason: str, text: str
) -> None:
    counters = external_station.endpoint.counters
    before = dict(counters)
    reply = external_station.ask(request_)
    assert reply["accepted"] is False
    assert set(reply) == {"accepted", "reason"}
    assert text in reply["reason"], reply["reason"]
    assert counters["op_rejected"] == before.get("op_rejected", 0) + 1
    assert counters[f"op_rejected_{reason}"] == before.get(f"op_rejected_{reason}", 0) + 1
    assert counters["op_accepted"] == before.get("op_accepted", 0)
    assert external_station.gateway.program is None
    assert f"alice: refused: {reply['reason']}" in external_station.events("operator")


def test_scenario_start_is_refused_while_a_program_runs(station_factory: Any) -> None:
    station = station_factory(scenario="table2-acceptance")
    gateway = station.gateway
    driver = gateway.program
    assert isinstance(driver, ScenarioDriver)
    assert wait_for(lambda: driver.index == 0, 5.0)
    reply = station.ask(scenario_start(SHORTEST))
    assert reply == {
        "accepted": False,
        "reason": "scenario 'Table 2 acceptance test program' is still running at step 1 of "
        "10 (start-up): stop it first (action scenario_stop)",
    }
    assert station.endpoint.counters["op_rejected_program_running"] == 1
    assert gateway.program is driver and not driver.done
    # stopped, another starts: the run goes on, the new program steers
    assert station.ask({"operator": "alice", "action": "scenario_stop"})["accepted"]
    reply = station.ask(scenario_start(SHORTEST, "bob"))
    assert reply["accepted"] is True, reply
    started = gateway.program
    assert isinstance(started, ScenarioDriver) and started is not driver
    assert started.scenario.name == SHORTEST_NAME
    assert wait_for(lambda: started.index == 0, 2.0)
    assert not gateway.stop_event.is_set()


@pytest.mark.parametrize("controller", ["internal", "external"])
def test_scenario_start_on_a_static_point_bench(station_factory: Any, controller: str) -> None:
    station = station_factory(controller, start_speed_rpm=START_RPM, start_power_kw=START_KW)
    gateway = station.gateway
    records: queue.Queue[dict[str, Any]] = queue.Queue()
    subscriber = station.session.declare_subscriber(
        f"{station.root}/status", lambda s: records.put(json.loads(s.payload.to_bytes()))
    )
    try:
        assert records.get(timeout=5.0)["program"] == ""
        reply = station.ask(scenario_start(f"{SHORTEST}.yaml"))
        assert reply["accepted"] is True, reply
        assert set(reply) == {"accepted", "text"}
        assert reply["text"].startswith(
            f"scenario '{SHORTEST_NAME}' ({SHORTEST}, 9 steps) started at the bench's ambient"
        )
        assert "the run goes on when it ends" in reply["text"]
        assert ("external controller" in reply["text"]) == (controller == "external")
        assert station.endpoint.counters["op_accepted"] == 1
        driver = gateway.program
        assert isinstance(driver, ScenarioDriver) and driver.scenario.name == SHORTEST_NAME
        assert driver.internal == (controller == "internal") and not driver.stop_when_done
        operator_events = station.events("operator")
        assert f"alice started scenario '{SHORTEST_NAME}'" in operator_events
        assert wait_for(lambda: "settle" in station.events("step"), 2.0)

        def at_step(step: int) -> bool:
            record = records.get(timeout=2.0)
            return record["program"] == SHORTEST_NAME and record["program_step"] >= step

        assert wait_for(lambda: at_step(1), 5.0)
        assert wait_for(lambda: at_step(2), 10.0)  # the 2 s settle step is over
        status = gateway.status()
        assert (status.program, status.program_steps) == (SHORTEST_NAME, 9)
        assert status.program_step_name != "settle" and not status.program_done
        assert gateway.operators.manual == ""
    finally:
        subscriber.undeclare()
    reply = station.ask({"operator": "alice", "action": "scenario_stop"})
    assert reply["accepted"] is True, reply
    cycle = gateway.clock.cycle
    assert wait_for(lambda: gateway.clock.cycle > cycle + 100, 2.0)  # the run goes on
    assert not gateway.stop_event.is_set()


def test_scenario_start_ends_manual_control(station_factory: Any) -> None:
    station = station_factory(start_speed_rpm=START_RPM, start_power_kw=START_KW)
    gateway = station.gateway
    assert station.ask(command({"loading_mode": 1, "speed_setpoint_rpm": 6400.0}))["accepted"]
    assert gateway.operators.manual == "alice"
    assert not gateway.commands.supervised and gateway.commands.controller_seen
    reply = station.ask(scenario_start(SHORTEST, "bob"))
    assert reply["accepted"] is True, reply
    assert "alice's manual control ended: the scenario steers" in reply["text"]
    assert gateway.operators.manual == "" and gateway.status().manual_operator == ""
    commands = gateway.commands
    assert commands.supervised and not commands.controller_seen  # as before the takeover
    events = station.events("operator")
    assert "alice's manual control ended: bob starts a scenario" in events
    assert events.index(f"bob started scenario '{SHORTEST_NAME}'") > events.index(
        "alice's manual control ended: bob starts a scenario"
    )
    driver = gateway.program
    assert isinstance(driver, ScenarioDriver)
    assert wait_for(lambda: driver.index >= 1, 10.0)  # past the 2 s settle step
    # the scenario steers: its settle step's modes and setpoints reach the controllers
    assert gateway.bench.governor.mode == "power" and gateway.bench.dyno.mode == "speed"
    reply = station.ask({"operator": "alice", "action": "scenario_stop"})
    assert reply["accepted"] is True and driver.done
    time.sleep(0.3)
    assert not gateway.stop_event.is_set()
    cycle = gateway.clock.cycle
    assert wait_for(lambda: gateway.clock.cycle > cycle + 100, 2.0)


# -- the desk and the command state without a network --


TINY = """
name: tiny
reference: physical
steps:
  - name: hold
    duration_s: 0.2
    governor: {mode: power, power_kw: 12000}
    dynamometer: {mode: speed, speed_rpm: 6500}
"""


def _offline_started(tmp_path: Path, text: str) -> tuple[Gateway, Any]:
    from hilgw.endpoints.base import OperatorRequest
    from hilgw.runtime.operator import LoadedScenario

    path = tmp_path / "tiny.yaml"
    path.write_text(text)
    gateway = offline_gateway(load_profile())
    gateway.bench.set_steady(speed_rpm=START_RPM, power_kw=START_KW)
    loaded = LoadedScenario(load_scenario(path), None)
    request = OperatorRequest("alice", "scenario_start", {}, "tiny", loaded)
    return gateway, gateway.operators.request(request)


def test_a_scenario_an_operator_started_never_ends_the_run(tmp_path: Path) -> None:
    gateway, reply = _offline_started(tmp_path, TINY)
    assert reply.accepted, reply
    driver = gateway.program
    assert isinstance(driver, ScenarioDriver)
    gateway.run(duration_s=1.0)
    assert driver.done and driver.aborted is None
    assert gateway.clock.bench_time_s >= 1.0 - 1e-9  # ran on past the scenario's end
    assert not gateway.stop_event.is_set()
    assert gateway.bench.after_next_control == []  # nothing of it left on the bench


def test_a_scenario_that_does_not_fit_the_bench_is_refused(tmp_path: Path) -> None:
    misfit = TINY + "    expect: [{value: plant.warp_factor, above: 1}]\n"
    gateway, reply = _offline_started(tmp_path, misfit)
    assert not reply.accepted and reply.reason == "scenario_invalid"
    assert reply.text.startswith("scenario 'tiny' does not fit this bench: ")
    assert "warp_factor" in reply.text
    assert gateway.program is None


def test_prepare_loads_only_bundled_scenarios_at_the_bench_ambient() -> None:
    from hilgw.endpoints.base import OperatorRequest
    from hilgw.errors import CommandRejectedError
    from hilgw.plant.ambient import Ambient
    from hilgw.runtime.operator import LoadedScenario

    gateway = offline_gateway(load_profile())
    gateway.bench.set_ambient(Ambient(5.0, gateway.bench.ambient.pressure_kpa))
    desk = gateway.operators
    variant = desk.prepare(
        OperatorRequest("alice", "scenario_start", {}, "table2-acceptance-minus60")
    )
    assert isinstance(variant.prepared, LoadedScenario)
    assert variant.prepared.scenario.ambient_c == 5.0  # the bench's, not its own -60
    assert variant.prepared.own_ambient_c == -60.0
    with pytest.raises(CommandRejectedError) as refused:
        desk.prepare(OperatorRequest("alice", "scenario_start", {}, "warp"))
    assert refused.value.reason == "unknown_scenario"


def test_release_operator_undoes_hand_to_operator() -> None:
    from hilgw.runtime.operator import bench_commands

    gateway = offline_gateway(load_profile())
    bench = gateway.bench
    bench.set_steady(speed_rpm=START_RPM, power_kw=START_KW)
    commands = gateway.commands
    assert commands.supervised and not commands.controller_seen
    loop = bench.torque_loop
    assert loop is not None
    commands.hand_to_operator(bench_commands(bench))
    assert not commands.supervised and commands.controller_seen
    commands.receive({"loading_mode": 5.0}, 0.0)  # the operator drives the brake valves
    commands.apply(0.0)
    assert bench.torque_loop is None and bench.dyno.mode == "off"
    commands.receive({"loading_mode": 2.0, "torque_setpoint_knm": 10.0}, 0.001)  # pending
    commands.release_operator()
    assert commands.supervised and not commands.controller_seen
    assert not commands.pending
    assert bench.torque_loop is loop  # the valves are the torque loop's again
    commands.receive({"loading_mode": 2.0, "torque_setpoint_knm": 10.0}, 0.002)
    commands.apply(0.002)
    assert bench.dyno.mode == "off"  # nothing drives the bench from the command state
    commands.release_operator()  # twice: nothing more
    assert commands.supervised and not commands.controller_seen
    # a second takeover works as the first
    commands.hand_to_operator(bench_commands(bench))
    commands.receive({"loading_mode": 1.0, "speed_setpoint_rpm": 6400.0}, 0.003)
    commands.apply(0.003)
    assert bench.dyno.mode == "speed" and bench.dyno.speed_rpm == 6400.0
