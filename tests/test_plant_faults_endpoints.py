"""Every plant fault kind is observable through each endpoint, started the way a scenario
starts it (a fault spec through the injector), on a live gateway at nominal.

A plant fault reaches a fieldbus through the measuring chain: each case names the channel
that shows it and what that channel does. Faults that freeze something (a stuck valve or
regulator) are provoked by a power step of the governor: the frozen channel holds while
it would move, and moves once the fault is cleared. Each case starts from the steady
nominal point, healthy and untripped.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Literal

import pytest

from hilgw.scenarios.fault_specs import FaultSpec
from hilgw.scenarios.injector import FaultInjector
from hilgw.scenarios.values import BenchValues
from test_channel_faults_endpoints import ENDPOINTS, Live

WAIT_S = 8.0


@dataclass(frozen=True)
class Case:
    """A plant fault, the channel that shows it, and how."""

    spec: dict[str, Any]
    channel: str
    change: Literal["rises", "falls", "holds", "on"]
    by: float = 0.0  # rises/falls: at least this much; holds: at most this much (noise)
    moves: float = 0.0  # holds: how far it moves once the fault is cleared


CASES = [
    Case({"kind": "water_supply_loss"}, "accumulator_air_m3", "rises", 0.2),
    Case({"kind": "cavitation", "severity": 0.9}, "cavitation_alarm", "on"),
    Case({"kind": "load_cell_drift", "rate_per_s": 2.0}, "f_load_cell_kn", "rises", 2.0),
    Case({"kind": "flame_out"}, "n_t_pickup_1_rpm", "falls", 500.0),
    Case({"kind": "compressor_fouling", "severity": 0.1}, "power_kw", "falls", 500.0),
    Case({"kind": "fuel_valve_stuck"}, "a_di_pos_1_deg", "holds", 0.3, moves=2.0),
    Case({"kind": "inlet_valve_stuck"}, "brake_inlet_valve_pos", "holds", 0.02, moves=0.08),
    Case({"kind": "outlet_valve_stuck"}, "brake_outlet_valve_pos", "holds", 0.02, moves=0.08),
]


class Injecting:
    """The scenario layer's injector, driven every cycle as a scenario drives it."""

    def __init__(self, live: Live) -> None:
        gateway = live.gateway
        self.injector = FaultInjector(gateway, BenchValues(gateway).resolve)
        self.t_s = 0.0
        gateway.program = self

    def update(self, t_s: float) -> None:
        self.t_s = t_s
        self.injector.update(t_s, 0.001)


@pytest.fixture(scope="module")
def live() -> Iterator[tuple[Live, Injecting]]:
    gateway = Live()
    injecting = Injecting(gateway)
    gateway.start(sorted({case.channel for case in CASES}))
    try:
        yield gateway, injecting
    finally:
        gateway.stop()


def _healthy_nominal(live: Live, injecting: Injecting) -> None:
    def reset() -> None:
        for fault_id in list(injecting.injector.faults):
            injecting.injector.clear(fault_id, injecting.t_s)
        injecting.injector.faults.clear()
        live.gateway.protection.reset()
        live.gateway.bench.set_steady(speed_rpm=6500, power_kw=12000)

    live.on_cycle(reset)
    time.sleep(1.0)  # past the transient of the reset and the slowest channel's sample


def _power_step(live: Live) -> None:
    live.on_cycle(lambda: live.gateway.bench.governor.set_mode("power", 8000.0))


@pytest.mark.parametrize("case", CASES, ids=lambda case: case.spec["kind"])
def test_every_plant_fault_is_observable_through_each_endpoint(
    live: tuple[Live, Injecting], case: Case
) -> None:
    bench, injecting = live
    _healthy_nominal(bench, injecting)
    carriers = [e for e in ENDPOINTS if e in bench.specs[case.channel].fieldbuses]
    assert carriers == list(ENDPOINTS), carriers
    before = {e: bench.read(e, case.channel).value for e in carriers}
    spec = FaultSpec.model_validate({"id": case.spec["kind"], **case.spec})
    injecting.injector.check(spec, spec.id)
    bench.on_cycle(lambda: injecting.injector.arm(spec, injecting.t_s))
    assert bench.gateway.active_faults.get(spec.id), bench.gateway.active_faults
    if case.change == "holds":
        _power_step(bench)
        time.sleep(3.0)  # the governor and the torque loop have moved their commands
        for endpoint in carriers:
            now = bench.read(endpoint, case.channel).value
            assert abs(now - before[endpoint]) <= case.by, (endpoint, before[endpoint], now)
        bench.on_cycle(lambda: injecting.injector.clear(spec.id, injecting.t_s))
        _wait(bench, carriers, case.channel, lambda e, v: abs(v - before[e]) > case.moves)
        return
    if case.change == "on":
        _wait(bench, carriers, case.channel, lambda _e, v: v == 1.0)
    elif case.change == "rises":
        _wait(bench, carriers, case.channel, lambda e, v: v > before[e] + case.by)
    else:
        _wait(bench, carriers, case.channel, lambda e, v: v < before[e] - case.by)


def _wait(live: Live, endpoints: list[str], channel: str, ok: Any) -> None:
    """Until every endpoint shows ``ok(endpoint, value)`` (bounded)."""
    pending = set(endpoints)
    last: dict[str, float] = {}
    deadline = time.monotonic() + WAIT_S
    while pending and time.monotonic() < deadline:
        for endpoint in sorted(pending):
            last[endpoint] = live.read(endpoint, channel).value
            if ok(endpoint, last[endpoint]):
                pending.discard(endpoint)
        time.sleep(0.05)
    assert not pending, f"{channel}: not seen on {sorted(pending)} within {WAIT_S} s: {last}"
