"""A controller that knows the bench only through its DBC and python-can.

It plays the bench's upper level and the engine's fuel governor (paper §4.1): for each
test mode it hands the speed to hold to the loading-system (dynamometer) controller
(``loading_mode = speed``, ``speed_setpoint_rpm``) and governs the engine itself: an outer
PI on the measured shaft power (power modes) or a fixed gas-generator speed (n_T modes)
sets an n_T reference, an inner PI on the measured n_T sets A_DIZ (``governor_mode =
angle``). Every command frame carries its rolling counter and CRC-8/SAE-J1850, as the
DBC's comments specify; the heartbeat counts up once per period.

In lockstep the controller also owns the bench clock: after each period's commands it
sends ``SYNC`` granting that many runtime cycles and waits until the gateway's cycle
counter shows they ran, so a run is reproducible bit for bit.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hilgw.control.pi import PiController, RateLimiter
from hilgw.endpoints.can.codec import crc8_sae_j1850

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


class ReferenceController:
    """The controller's state and one period of its work."""

    def __init__(
        self,
        db: Any,
        bus: Any,
        schedule: Sequence[ScheduleEntry],
        *,
        period_s: float = 0.01,
        lockstep_cycles: int = 0,
        sync_timeout_s: float = 5.0,
    ) -> None:
        self.db = db
        self.bus = bus
        self.schedule = list(schedule)
        self.period_s = period_s
        self.lockstep_cycles = lockstep_cycles
        self.sync_timeout_s = sync_timeout_s
        self.rx = {m.frame_id: m for m in db.messages if m.senders != ["CONTROLLER"]}
        self.tx = [m for m in db.messages if m.senders == ["CONTROLLER"] and m.name != "SYNC"]
        self.sync = next((m for m in db.messages if m.name == "SYNC"), None)
        self.counters = {m.frame_id: 0 for m in self.tx}
        self.latest: dict[str, float] = {}
        self.heartbeat = 0
        self.time_s = 0.0
        self.power_pi = PiController(0.05, 4.0, 6000.0, 10900.0)
        self.n_t_pi = PiController(0.02, 1.5, 0.0, 60.0)
        self.n_t_ref = RateLimiter(40.0)
        self.started = False
        self.frames_sent = 0

    def mode(self) -> tuple[str, tuple[float, str, float]]:
        current = self.schedule[0].mode
        for entry in self.schedule:
            if self.time_s + 1e-9 >= entry.at_s:
                current = entry.mode
        return current, TEST_MODES[current]

    def receive(self, timeout_s: float = 0.0) -> None:
        """Decode every measurement frame waiting on the bus."""
        message = self.bus.recv(timeout=timeout_s)
        while message is not None:
            spec = self.rx.get(message.arbitration_id)
            if spec is not None and not message.is_error_frame and len(message.data) == spec.length:
                values = spec.decode(message.data, decode_choices=False)
                for name in MEASURED:
                    if name in values:
                        self.latest[name] = float(values[name])
            message = self.bus.recv(timeout=0.0)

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
        """Every command frame, with counter and CRC."""
        import can

        for message in self.tx:
            signals: dict[str, float] = {}
            for signal in message.signals:
                if signal.name.endswith("_Counter"):
                    signals[signal.name] = self.counters[message.frame_id]
                elif signal.name.endswith("_CRC"):
                    signals[signal.name] = 0
                else:
                    signals[signal.name] = values.get(signal.name, 0.0)
            data = bytearray(message.encode(signals, scaling=True, strict=False))
            if any(s.name.endswith("_CRC") for s in message.signals):
                data[7] = crc8_sae_j1850(data[:7])
            self.counters[message.frame_id] = (self.counters[message.frame_id] + 1) % 16
            self.bus.send(
                can.Message(
                    arbitration_id=message.frame_id,
                    data=bytes(data),
                    is_extended_id=message.is_extended_frame,
                )
            )
            self.frames_sent += 1

    def step(self) -> None:
        """One period: read, compute, send (and in lockstep, advance the bench).

        Until the first measurements arrive nothing is commanded (in lockstep the bench is
        only advanced), so the controller takes over bumplessly from what the bench does.
        """
        self.receive()
        if all(name in self.latest for name in MEASURED[:4]):
            self.send(self.commands())
        if self.lockstep_cycles and self.sync is not None:
            self._advance(self.latest.get("gateway_cycle", 0.0) + self.lockstep_cycles)
        self.time_s += self.period_s

    def _advance(self, target: float) -> None:
        """Grant the bench its cycles with SYNC and wait until its counter shows them.

        A SYNC lost before the gateway listened is sent again (three tries)."""
        import can

        sync = self.sync
        if sync is None:
            return
        data = sync.encode({"sync_cycles": self.lockstep_cycles})
        frame = can.Message(
            arbitration_id=sync.frame_id,
            data=data,
            is_extended_id=sync.is_extended_frame,
        )
        for _ in range(3):
            self.bus.send(frame)
            deadline = time.monotonic() + self.sync_timeout_s
            while self.latest.get("gateway_cycle", -1.0) < target:
                if time.monotonic() > deadline:
                    break
                self.receive(timeout_s=0.05)
            else:
                return
        raise TimeoutError(f"gateway did not reach cycle {target:.0f}")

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
