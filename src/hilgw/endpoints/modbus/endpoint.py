"""The gateway's Modbus endpoint: a server process fed from the runtime every cycle.

``publish`` packs the SCP and discrete readings into the shared register image (under
its sequence lock); ``poll`` takes what the server reports through the same shared
block. pymodbus is imported only in the server process, so a CAN-only gateway never
loads it.

``poll`` runs on the cycle thread, so its work is bounded whatever the clients send
(a flood of bad requests or of writes must not cost the 1 kHz loop its deadlines):

- accepted writes: at most :data:`~hilgw.endpoints.modbus.writes.MAX_WRITES_PER_POLL`
  records from the server's write queue per poll, each a command update applied whole
  at the next cycle boundary; records left wait for the next polls (``writes_deferred``
  counts the polls that left some), and the server answers 06 when the queue is full;
- refusals: counted by the server, by reason, in the shared block; the poll reads one
  total, and only when it moved and :data:`REJECTION_SYNC_S` passed does it add the
  reasons' increments to ``rejected_<reason>`` and ``rejected`` (so the counters lag
  by at most that much; they are brought up to date at the stop);
- the pipe: at most :data:`MAX_MESSAGES_PER_POLL` messages (start-up, fault sets applied);
- for the audit log: each write record carries its client's ``host:port`` (the
  update's ``peer``), and at most :data:`MAX_REFUSALS_PER_POLL` refusal records (reason,
  peer, detail) are taken from the server's refusal ring per poll and handed to the
  audit (not counted again: the counters above count them); refusals the full ring
  could not take are handed over as a count.

``poll_items_max`` is the most items (write records and pipe messages) one poll took.

Bus faults (:mod:`hilgw.endpoints.modbus.faults`): the request faults go to the server
process as plain data whenever the set changes; ``stale`` holds the target measurements'
slots in the image, drawn once per cycle (``fault_stale_skipped`` counts every channel
refresh so skipped).
"""

from __future__ import annotations

import logging
import subprocess
import time
from collections.abc import Iterable
from multiprocessing.connection import Connection

import numpy as np

from hilgw import __version__
from hilgw.endpoints import server_process
from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.endpoints.modbus.encoding import MeasurementPacker, index_table
from hilgw.endpoints.modbus.faults import REQUEST_FAULT_KINDS, FaultSpec, fault_problem
from hilgw.endpoints.modbus.image import (
    REJECTIONS,
    STAT_INDEX,
    STATS,
    HeldSlots,
    ImageLayout,
    RegisterImage,
)
from hilgw.endpoints.modbus.register_map import RegisterMap
from hilgw.endpoints.modbus.writes import MAX_WRITES_PER_POLL
from hilgw.endpoints.server_process import START_TIMEOUT_S
from hilgw.errors import CommandRejectedError, ConfigError

log = logging.getLogger(__name__)
#: pipe messages one poll takes (the server sends only the start-up report and one
#: answer per fault set the gateway hands it, so more are never waiting in practice)
MAX_MESSAGES_PER_POLL = 4
#: the shortest interval between two readings of the refusals by reason (the counters
#: lag the server's by at most this)
REJECTION_SYNC_S = 0.1
REJECTED = STAT_INDEX["rejected"]
#: refusal records (for the audit log) one poll takes from the server's ring
MAX_REFUSALS_PER_POLL = 8


def device_identity(bench_name: str) -> dict[int, str]:
    """Read Device Identification objects (function 43/14)."""
    return {
        0x00: "hilgw",
        0x01: bench_name,
        0x02: __version__,
        0x03: "https://github.com/hilgw/hilgw",
        0x04: "hilgw gas-turbine bench gateway emulator",
        0x05: bench_name,
    }


class ModbusEndpoint(Endpoint):
    """Modbus TCP (and RTU) for one bench, served from its own process."""

    kind = "modbus"
    fault_kinds: frozenset[BusFaultKind] = frozenset({"exception", "delay", "no_response", "stale"})

    def __init__(self, register_map: RegisterMap, readings: list[float], bench_name: str) -> None:
        super().__init__()
        self.register_map = register_map
        self.readings = readings
        self.bench_name = bench_name
        self.packer = MeasurementPacker(register_map)
        self.layout = ImageLayout.of(register_map)
        self.image: RegisterImage | None = None
        self.process: subprocess.Popen[bytes] | None = None
        self.conn: Connection | None = None
        self.port = register_map.params.port
        self._last_stats = dict.fromkeys(STATS, 0)
        self._slots = self._measurement_slots()
        #: the active stale faults and the slots each holds (empty: every slot refreshed)
        self._stale: list[tuple[BusFault, HeldSlots]] = []
        #: fault sets handed to the server, and the newest one it reported applied
        self.fault_generation = 0
        self.applied_fault_generation = 0
        #: the server's refusal total and reasons as last added to the counters
        self._rejected_seen = 0
        self._rejections_seen = [0] * len(REJECTIONS)
        self._next_sync_s = 0.0
        #: the refusal ring's lost count as last handed to the audit
        self._refusals_lost_seen = 0

    def _measurement_slots(self) -> dict[str, tuple[list[int], list[int]]]:
        """Per measurement channel: its word slots and bit slots in the image."""
        slots: dict[str, tuple[list[int], list[int]]] = {}
        words = index_table(self.register_map, "input_register")
        for entry, first in zip(words.entries, words.first_slot, strict=True):
            slots[entry.channel.name] = (list(range(first, first + entry.words)), [])
        bits = index_table(self.register_map, "discrete_input")
        for entry, first in zip(bits.entries, bits.first_slot, strict=True):
            slots[entry.channel.name] = ([], [first])
        return slots

    def _held(self, names: Iterable[str]) -> HeldSlots:
        chosen = [self._slots[name] for name in sorted(names) if name in self._slots]
        words = [slot for w, _ in chosen for slot in w]
        bits = [slot for _, b in chosen for slot in b]
        return HeldSlots(np.array(words, np.intp), np.array(bits, np.intp), len(chosen))

    # -- bus faults --

    def check_fault(self, fault: BusFault) -> None:
        """ConfigError for a kind, exception code, probability, delay or target this
        endpoint cannot apply (called by ``inject_fault`` and by a scenario's check)."""
        super().check_fault(fault)
        problem = fault_problem(fault, self.register_map)
        if problem is not None:
            raise ConfigError(f"modbus {fault.kind} fault: {problem}")

    def _faults_changed(self) -> None:
        """Hand the request faults to the server process; set up the stale ones here."""
        self._stale = [
            (fault, self._held(fault.targets or self._slots.keys()))
            for fault in self.faults.values()
            if fault.kind == "stale"
        ]
        if not self._stale and self.image is not None:
            self.image.held = None
        self._send_faults()

    def _send_faults(self) -> None:
        specs = {
            fid: FaultSpec.of(fault)
            for fid, fault in self.faults.items()
            if fault.kind in REQUEST_FAULT_KINDS
        }
        if self.conn is None:
            return  # not started: sent once the server is up
        self.fault_generation += 1
        try:
            self.conn.send(("faults", self.fault_generation, specs))
        except OSError as exc:  # the server is gone: poll counts it
            log.warning("cannot hand the bus faults to the Modbus server: %s", exc)

    def _stale_slots(self) -> HeldSlots | None:
        """The slots this cycle's refresh leaves alone: every stale fault draws once."""
        hit = [(fault, held) for fault, held in self._stale if fault.hits()]
        if not hit:
            return None
        held = hit[0][1]
        if len(hit) > 1:  # overlapping targets: each slot and channel once
            names: set[str] = set()
            for fault, _ in hit:
                names.update(fault.targets or self._slots.keys())
            held = self._held(names)
        self.counters["fault_stale_skipped"] += held.channels
        return held

    def _start(self) -> None:
        from hilgw.endpoints.modbus.server import ServerConfig

        params = self.register_map.params
        self.image = RegisterImage.create(self.layout)
        self._rejected_seen, self._rejections_seen = 0, [0] * len(REJECTIONS)
        self._refusals_lost_seen = 0
        try:
            self.packer.pack(self.readings, self.image)
            config = ServerConfig(
                self.register_map, self.image.name, self.layout, device_identity(self.bench_name)
            )
            self.process, self.conn = server_process.spawn("hilgw.endpoints.modbus.serve", config)
            where = f"Modbus server on {params.host}:{params.port}"
            port = server_process.wait_ready(self.conn, self.process, where, START_TIMEOUT_S)
            if self.faults:  # injected before the start
                self._send_faults()
        except BaseException:
            self._stop()
            raise
        self.port = port
        log.info("Modbus TCP server on %s:%d (device id %d)", params.host, port, params.device_id)

    def _stop(self) -> None:
        server_process.end(self.conn, self.process)
        if self.image is not None:
            self._sync_rejections(self.image, force=True)
            self._last_stats = self.server_stats()  # still reported after the stop
            self.image.close()
        self.process, self.conn, self.image = None, None, None

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        """Bounded: write records, then the refusal counters, then the pipe."""
        items: list[CommandUpdate | CommandRejectedError] = []
        image = self.image
        if image is not None:
            writes = image.writes
            items.extend(
                CommandUpdate("modbus", values, peer)
                for values, peer in writes.take_with_peers(MAX_WRITES_PER_POLL)
            )
            if len(items) == MAX_WRITES_PER_POLL and writes.waiting():
                self.counters["writes_deferred"] += 1
            if int(image.stats[REJECTED]) != self._rejected_seen:
                self._sync_rejections(image)
            self._audit_refusals(image)
        taken = len(items) + self._poll_pipe(0.0 if items else timeout_s)
        if taken > self.counters["poll_items_max"]:
            self.counters["poll_items_max"] = taken
        return items

    def _audit_refusals(self, image: RegisterImage) -> None:
        """Hand the server's refusal records to the audit log (bounded per poll; those
        left wait for the next polls): two indices read when there are none."""
        for reason, peer, detail in image.refused.take(MAX_REFUSALS_PER_POLL):
            self._note_refusal(CommandRejectedError(REJECTIONS[reason], detail, peer))
        lost = image.refused.lost
        if lost != self._refusals_lost_seen:
            self._refusals_lost += lost - self._refusals_lost_seen
            self._refusals_lost_seen = lost

    def _poll_pipe(self, timeout_s: float) -> int:
        conn = self.conn
        if conn is None:
            return 0
        taken = 0
        try:
            while taken < MAX_MESSAGES_PER_POLL and conn.poll(timeout_s if not taken else 0.0):
                message = conn.recv()
                taken += 1
                if message[0] == "faults_applied":
                    self.applied_fault_generation = int(message[1])
        except (EOFError, OSError):
            self.counters["server_lost"] += 1
            self.conn = None
        return taken

    def _sync_rejections(self, image: RegisterImage, force: bool = False) -> None:
        """Add the server's refusals since the last time to the counters, by reason (at
        most every REJECTION_SYNC_S unless forced)."""
        now = time.monotonic()
        if not force and now < self._next_sync_s:
            return
        self._next_sync_s = now + REJECTION_SYNC_S
        self._rejected_seen = int(image.stats[REJECTED])  # before the reasons: never ahead
        counts = image.rejections.tolist()
        seen = self._rejections_seen
        counters = self.counters
        added: list[str] = []
        for k, count in enumerate(counts):
            delta = count - seen[k]
            if delta > 0:
                reason = REJECTIONS[k]
                counters[f"rejected_{reason}"] += delta
                counters["rejected"] += delta
                added.append(f"{reason} x{delta}")
                seen[k] = count
        if added:
            self.last_rejection = "modbus refusals: " + ", ".join(added)

    def _publish_internal(self, t_s: float) -> int:
        image = self.image
        if image is not None:
            if self._stale:
                image.held = self._stale_slots()
            self.packer.pack(self.readings, image)
        return 0  # Modbus is polled: nothing is sent unasked

    def stats(self) -> dict[str, int]:
        server = {f"server_{name}": value for name, value in self.server_stats().items()}
        return {**self.counters, **server}

    def server_stats(self) -> dict[str, int]:
        """The server process's counters: requests, exceptions, connections ..."""
        if self.image is None:
            return dict(self._last_stats)
        return {name: int(v) for name, v in zip(STATS, self.image.stats, strict=True)}
