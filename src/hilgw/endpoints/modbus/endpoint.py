"""The gateway's Modbus endpoint: a server process fed from the runtime every cycle.

``publish`` packs the SCP and discrete readings into the shared register image (under
its sequence lock); ``poll`` takes the server's reports: accepted writes become command
updates (applied at the next cycle boundary), refusals are counted by reason. pymodbus
is imported only in the server process, so a CAN-only gateway never loads it.

Bus faults (:mod:`hilgw.endpoints.modbus.faults`): the request faults go to the server
process as plain data whenever the set changes; ``stale`` holds the target measurements'
slots in the image, drawn once per cycle (``fault_stale_skipped`` counts every channel
refresh so skipped).
"""

from __future__ import annotations

import contextlib
import logging
import pickle
import socket
import subprocess
import sys
import time
from collections.abc import Iterable
from multiprocessing.connection import Connection

import numpy as np

from hilgw import __version__
from hilgw.endpoints.base import CommandUpdate, Endpoint
from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.endpoints.modbus.encoding import MeasurementPacker, index_table
from hilgw.endpoints.modbus.faults import REQUEST_FAULT_KINDS, FaultSpec, fault_problem
from hilgw.endpoints.modbus.image import STATS, HeldSlots, ImageLayout, RegisterImage
from hilgw.endpoints.modbus.register_map import RegisterMap
from hilgw.errors import CommandRejectedError, ConfigError, EndpointError

log = logging.getLogger(__name__)
START_TIMEOUT_S = 60.0  # the spawned interpreter imports pymodbus: slow in the VM
MAX_REPORTS_PER_POLL = 2000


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
        try:
            self.packer.pack(self.readings, self.image)
            config = ServerConfig(
                self.register_map, self.image.name, self.layout, device_identity(self.bench_name)
            )
            ours, theirs = socket.socketpair()
            with theirs:
                self.process = subprocess.Popen(
                    [sys.executable, "-m", "hilgw.endpoints.modbus.serve", str(theirs.fileno())],
                    stdin=subprocess.PIPE,
                    pass_fds=(theirs.fileno(),),
                )
            self.conn = Connection(ours.detach())
            stdin = self.process.stdin
            if stdin is not None:
                stdin.write(pickle.dumps(config))
                stdin.close()
            port = self._wait_ready()
            if self.faults:  # injected before the start
                self._send_faults()
        except BaseException:
            self._stop()
            raise
        self.port = port
        log.info("Modbus TCP server on %s:%d (device id %d)", params.host, port, params.device_id)

    def _wait_ready(self) -> int:
        params = self.register_map.params
        where = f"Modbus server on {params.host}:{params.port}"
        conn, process = self.conn, self.process
        deadline = time.monotonic() + START_TIMEOUT_S
        while conn is not None and process is not None and time.monotonic() < deadline:
            if conn.poll(0.05):
                try:
                    message = conn.recv()
                except EOFError:
                    break
                if message[0] == "ready":
                    return int(message[1])
                if message[0] == "error":
                    raise EndpointError(f"{where}: {message[1]}")
            if process.poll() is not None:
                break
        raise EndpointError(f"{where} did not start")

    def _stop(self) -> None:
        if self.conn is not None:
            with contextlib.suppress(OSError):
                self.conn.send(("stop",))
        if self.process is not None:
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                self.process.terminate()
                self.process.wait(5.0)
        if self.conn is not None:
            self.conn.close()
        if self.image is not None:
            self._last_stats = self.server_stats()  # still reported after the stop
            self.image.close()
        self.process, self.conn, self.image = None, None, None

    def _poll_internal(self, timeout_s: float) -> list[CommandUpdate | CommandRejectedError]:
        conn = self.conn
        items: list[CommandUpdate | CommandRejectedError] = []
        if conn is None:
            return items
        try:
            if not conn.poll(timeout_s):
                return items
            for _ in range(MAX_REPORTS_PER_POLL):
                message = conn.recv()
                if message[0] == "command":
                    items.append(CommandUpdate("modbus", message[1]))
                elif message[0] == "rejected":
                    items.append(CommandRejectedError(message[1], message[2]))
                elif message[0] == "faults_applied":
                    self.applied_fault_generation = int(message[1])
                if not conn.poll(0.0):
                    break
        except (EOFError, OSError):
            self.counters["server_lost"] += 1
            self.conn = None
        return items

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
