"""The reference controller's CAN link: the exported DBC and python-can, nothing else.

Every command frame carries its rolling counter and CRC-8/SAE-J1850, as the DBC's
comments specify. In lockstep the link also owns the bench clock: ``advance`` sends
``SYNC`` granting runtime cycles and waits until the gateway's cycle counter shows them.
"""

from __future__ import annotations

import time
from typing import Any

from hilgw.endpoints.can.codec import crc8_sae_j1850


class CanLink:
    """Measurements from the DBC's gateway frames; commands in its controller frames."""

    name = "can"

    def __init__(self, db: Any, bus: Any, measured: tuple[str, ...]) -> None:
        self.db = db
        self.bus = bus
        self.measured = measured
        self.rx = {m.frame_id: m for m in db.messages if m.senders != ["CONTROLLER"]}
        self.tx = [m for m in db.messages if m.senders == ["CONTROLLER"] and m.name != "SYNC"]
        self.sync = next((m for m in db.messages if m.name == "SYNC"), None)
        self.counters = {m.frame_id: 0 for m in self.tx}
        self.carries = frozenset(s.name for m in self.tx for s in m.signals)
        self.latest: dict[str, float] = {}
        self.sent = 0

    def receive(self, timeout_s: float = 0.0) -> dict[str, float]:
        """Decode every measurement frame waiting on the bus; the newest values seen."""
        message = self.bus.recv(timeout=timeout_s)
        while message is not None:
            spec = self.rx.get(message.arbitration_id)
            if spec is not None and not message.is_error_frame and len(message.data) == spec.length:
                values = spec.decode(message.data, decode_choices=False)
                for name in self.measured:
                    if name in values:
                        self.latest[name] = float(values[name])
            message = self.bus.recv(timeout=0.0)
        return self.latest

    def send(self, values: dict[str, float]) -> None:
        """Every command frame that carries one of ``values``, with counter and CRC."""
        import can

        for message in self.tx:
            if not any(s.name in values for s in message.signals):
                continue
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
            self.sent += 1

    def advance(self, cycles: int, target: float, timeout_s: float) -> None:
        """Grant ``cycles`` with SYNC and wait until ``gateway_cycle`` reaches ``target``.

        A SYNC lost before the gateway listened is sent again (three tries)."""
        import can

        sync = self.sync
        if sync is None:
            raise RuntimeError("the DBC has no SYNC frame: lockstep is not possible")
        frame = can.Message(
            arbitration_id=sync.frame_id,
            data=sync.encode({"sync_cycles": cycles}),
            is_extended_id=sync.is_extended_frame,
        )
        for _ in range(3):
            self.bus.send(frame)
            deadline = time.monotonic() + timeout_s
            while self.latest.get("gateway_cycle", -1.0) < target:
                if time.monotonic() > deadline:
                    break
                self.receive(timeout_s=0.05)
            else:
                return
        raise TimeoutError(f"gateway did not reach cycle {target:.0f}")

    def close(self) -> None:
        self.bus.shutdown()
