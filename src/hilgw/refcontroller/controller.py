"""A controller that knows the bench only through what the gateway publishes.

It plays the bench's upper level and the engine's fuel governor (paper §4.1): for each
test mode it hands the speed to hold to the loading-system (dynamometer) controller
(``loading_mode = speed``, ``speed_setpoint_rpm``) and governs the engine itself: an outer
PI on the measured shaft power (power modes) or a fixed gas-generator speed (n_T modes)
sets an n_T reference, an inner PI on the measured n_T sets A_DIZ (``governor_mode =
angle``). The heartbeat counts up once per period.

It talks through one or more links (:mod:`can_link`: the DBC and python-can;
:mod:`modbus_link`: the register map and pymodbus). Measurements are merged from every
link; each command goes out on the first link that carries it, the heartbeat on every
link, so a profile may put the governor on CAN and the dynamometer on Modbus.

In lockstep the controller also owns the bench clock: after each period's commands the
CAN link sends ``SYNC`` granting that many runtime cycles and waits until the gateway's
cycle counter shows they ran, so a run is reproducible bit for bit.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from hilgw.control.pi import PiController, RateLimiter
from hilgw.refcontroller.can_link import CanLink

#: test modes of the paper's Table 2 at +15 °C: (free-turbine speed, governor, setpoint)
TEST_MODES: dict[str, tuple[float, str, float]] = {
    "minimum": (4500.0, "power", 3790.0),
    "mode-10000": (5100.0, "n_t", 10000.0),
    "mode-10250": (5700.0, "n_t", 10250.0),
    "mode-10500": (6200.0, "n_t", 10500.0),
    "nominal": (6500.0, "power", 12000.0),
    "maximum": (6730.0, "power", 13332.0),
}
MEASURED = (
    "n_t_pickup_1_rpm",
    "n_fr_pickup_1_rpm",
    "power_kw",
    "a_di_pos_1_deg",
    "gateway_cycle",
    "gateway_watchdog_fired",
)


@dataclass(frozen=True, slots=True)
class ScheduleEntry:
    at_s: float
    mode: str


def parse_schedule(text: str) -> list[ScheduleEntry]:
    """``"0:minimum,30:nominal"`` -> mode changes at controller times (seconds)."""
    entries = []
    for part in text.split(","):
        at, _, mode = part.partition(":")
        if mode not in TEST_MODES:
            raise ValueError(f"unknown test mode '{mode}' (known: {', '.join(TEST_MODES)})")
        entries.append(ScheduleEntry(float(at), mode))
    return sorted(entries, key=lambda e: e.at_s)


class Link(Protocol):
    """What the controller needs of a fieldbus."""

    name: str
    carries: frozenset[str]

    def receive(self, timeout_s: float = 0.0) -> dict[str, float]: ...

    def send(self, values: dict[str, float]) -> None: ...

    def close(self) -> None: ...


class ReferenceController:
    """The controller's state and one period of its work."""

    def __init__(
        self,
        links: Sequence[Link],
        schedule: Sequence[ScheduleEntry],
        *,
        period_s: float = 0.01,
        lockstep_cycles: int = 0,
        sync_timeout_s: float = 5.0,
    ) -> None:
        if not links:
            raise ValueError("the controller needs at least one link")
        self.links = list(links)
        self.schedule = list(schedule)
        self.period_s = period_s
        self.lockstep_cycles = lockstep_cycles
        self.sync_timeout_s = sync_timeout_s
        self.clock_link = next((k for k in self.links if isinstance(k, CanLink)), None)
        if lockstep_cycles and self.clock_link is None:
            raise ValueError("lockstep needs the CAN link (the SYNC frame grants the cycles)")
        self.latest: dict[str, float] = {}
        self.heartbeat = 0
        self.time_s = 0.0
        self.power_pi = PiController(0.05, 4.0, 6000.0, 10900.0)
        self.n_t_pi = PiController(0.02, 1.5, 0.0, 60.0)
        self.n_t_ref = RateLimiter(40.0)
        self.started = False
        self.periods_commanded = 0

    def mode(self) -> tuple[str, tuple[float, str, float]]:
        current = self.schedule[0].mode
        for entry in self.schedule:
            if self.time_s + 1e-9 >= entry.at_s:
                current = entry.mode
        return current, TEST_MODES[current]

    def receive(self, timeout_s: float = 0.0) -> None:
        """The newest measurements from every link."""
        for link in self.links:
            self.latest.update(link.receive(timeout_s))

    def commands(self) -> dict[str, float]:
        """This period's command values."""
        _, (speed_rpm, governor, setpoint) = self.mode()
        n_t = self.latest.get("n_t_pickup_1_rpm", 0.0)
        if not self.started:  # bumpless: start from what the bench is doing
            self.n_t_ref.value = n_t
            self.power_pi.preset(max(n_t, 6000.0))
            self.n_t_pi.preset(self.latest.get("a_di_pos_1_deg", 0.0))
            self.started = True
        if governor == "power":
            target = self.power_pi.update(
                setpoint - self.latest.get("power_kw", 0.0), self.period_s
            )
        else:
            target = setpoint
            self.power_pi.preset(setpoint)
        n_ref = self.n_t_ref.update(target, self.period_s)
        a_diz = self.n_t_pi.update(n_ref - n_t, self.period_s)
        self.heartbeat = (self.heartbeat + 1) % 256
        return {
            "heartbeat": self.heartbeat,
            "governor_mode": 1,
            "a_diz_deg": a_diz,
            "loading_mode": 1,
            "speed_setpoint_rpm": speed_rpm,
        }

    def send(self, values: dict[str, float]) -> None:
        """Each command on the first link that carries it; the heartbeat on all of them."""
        routed: dict[str, dict[str, float]] = {link.name: {} for link in self.links}
        for name, value in values.items():
            carriers = [link for link in self.links if name in link.carries]
            if name == "heartbeat":
                for link in carriers:
                    routed[link.name][name] = value
            elif carriers:
                routed[carriers[0].name][name] = value
        for link in self.links:
            if routed[link.name]:
                link.send(routed[link.name])

    def step(self) -> None:
        """One period: read, compute, send (and in lockstep, advance the bench).

        Until the first measurements arrive nothing is commanded (in lockstep the bench is
        only advanced), so the controller takes over bumplessly from what the bench does.
        """
        self.receive()
        if all(name in self.latest for name in MEASURED[:4]):
            self.send(self.commands())
            self.periods_commanded += 1
        if self.lockstep_cycles and self.clock_link is not None:
            target = self.latest.get("gateway_cycle", 0.0) + self.lockstep_cycles
            self.clock_link.advance(self.lockstep_cycles, target, self.sync_timeout_s)
            self.latest.update(self.clock_link.receive())
        self.time_s += self.period_s

    def run(self, duration_s: float, realtime: bool = True) -> None:
        """Run for ``duration_s`` of controller time."""
        start = time.monotonic()
        periods = round(duration_s / self.period_s)
        for k in range(periods):
            self.step()
            if realtime and not self.lockstep_cycles:
                delay = start + (k + 1) * self.period_s - time.monotonic()
                if delay > 0:
                    time.sleep(delay)

    def close(self) -> None:
        for link in self.links:
            link.close()
