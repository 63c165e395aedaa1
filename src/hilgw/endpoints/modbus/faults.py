"""Bus faults on the Modbus endpoint: what crosses to the server process and how it applies.

Request faults (``exception``, ``delay``, ``no_response``) act in the server process, on
every request that touches a target channel's registers (any function that reads or
writes them; every request, even one that cannot be parsed, when a fault names no
target). The gateway sends the active set over its pipe as :class:`FaultSpec` plain data;
the server rebuilds each fault, and so its random generator, from the seed. ``stale``
acts on the gateway side: the target measurements are left out of the image's refresh.

Per request, every active fault that affects it draws once (so a fault's draws depend
only on the requests it affects): a hit ``no_response`` wins (no answer, nothing
executed), then ``exception`` (answered with its code, nothing executed); the delays of
the ``delay`` faults that hit add up and hold back whatever answer there is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.endpoints.modbus.pdu import (
    ModbusExceptionError,
    ReadRequest,
    ReadWriteRequest,
    Request,
    WriteRequest,
    parse_request,
)
from hilgw.endpoints.modbus.register_map import RegisterMap

#: exception codes the Modbus Application Protocol v1.1b3 defines (§7)
EXCEPTION_CODES = frozenset({0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x08, 0x0A, 0x0B})
#: the kinds that act in the server process (``stale`` acts on the gateway side)
REQUEST_FAULT_KINDS: frozenset[BusFaultKind] = frozenset({"exception", "delay", "no_response"})
MEASUREMENT_TABLES = ("input_register", "discrete_input")
Span = tuple[str, int, int]  # table, first address, one past the last


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """A :class:`BusFault` as plain, picklable data (no generator: rebuilt from ``seed``)."""

    kind: BusFaultKind
    targets: frozenset[str]
    probability: float
    delay_s: float
    exception_code: int
    seed: int

    @classmethod
    def of(cls, fault: BusFault) -> FaultSpec:
        return cls(
            fault.kind,
            frozenset(fault.targets),
            fault.probability,
            fault.delay_s,
            fault.exception_code,
            fault.seed,
        )

    def fault(self) -> BusFault:
        """A fresh fault, its generator at the start of the seed's sequence."""
        return BusFault(
            self.kind,
            self.targets,
            probability=self.probability,
            delay_s=self.delay_s,
            exception_code=self.exception_code,
            seed=self.seed,
        )


def fault_problem(fault: BusFault, register_map: RegisterMap) -> str | None:
    """Why the Modbus endpoint cannot apply ``fault`` as given (None when it can)."""
    if not 0.0 <= fault.probability <= 1.0:
        return f"probability {fault.probability} is not 0..1"
    if fault.kind == "delay" and not (math.isfinite(fault.delay_s) and fault.delay_s >= 0.0):
        return f"delay_s {fault.delay_s} is not a finite number of seconds >= 0"
    if fault.kind == "exception" and fault.exception_code not in EXCEPTION_CODES:
        known = ", ".join(f"0x{code:02X}" for code in sorted(EXCEPTION_CODES))
        return f"exception code {fault.exception_code} is not one Modbus defines ({known})"
    tables = {e.channel.name: e.table for e in register_map.entries}
    unknown = sorted(fault.targets - tables.keys())
    if unknown:
        return f"not in the register map: {', '.join(unknown)}"
    if fault.kind == "stale":
        commands = sorted(t for t in fault.targets if tables[t] not in MEASUREMENT_TABLES)
        if commands:
            return f"stale applies to measurements; these are commands: {', '.join(commands)}"
    return None


@dataclass(frozen=True, slots=True)
class Verdict:
    """What the active faults do to one request."""

    drop: bool = False
    exception_code: int | None = None
    delay_s: float = 0.0


PASS = Verdict()


def _spans(request: Request | None) -> list[Span]:
    """The (table, start, end) address ranges a parsed request reads or writes."""
    if isinstance(request, ReadRequest):
        return [(request.table, request.address, request.address + request.count)]
    if isinstance(request, WriteRequest):
        return [(request.table, request.address, request.address + len(request.values))]
    if isinstance(request, ReadWriteRequest):
        return _spans(request.write) + _spans(request.read)
    return []  # device identification (or a malformed request) touches no register


class RequestFaults:
    """The server's active request faults: the verdict for each request PDU.

    Truthy while any is active, so the request path costs one check without faults.
    """

    def __init__(self, register_map: RegisterMap) -> None:
        self._where: dict[str, Span] = {
            e.channel.name: (e.table, e.address, e.address + e.words) for e in register_map.entries
        }
        self._specs: dict[str, FaultSpec] = {}
        #: per fault id: the fault and its targets' address ranges (None: every request)
        self._active: dict[str, tuple[BusFault, list[Span] | None]] = {}

    def __bool__(self) -> bool:
        return bool(self._active)

    def update(self, specs: dict[str, FaultSpec]) -> None:
        """Take the gateway's new fault set; an unchanged fault keeps its generator state."""
        specs = {fid: spec for fid, spec in specs.items() if spec.kind in REQUEST_FAULT_KINDS}
        active: dict[str, tuple[BusFault, list[Span] | None]] = {}
        for fid, spec in specs.items():
            if self._specs.get(fid) == spec:
                active[fid] = self._active[fid]
                continue
            spans = None
            if spec.targets:
                spans = [self._where[name] for name in sorted(spec.targets) if name in self._where]
            active[fid] = (spec.fault(), spans)
        self._specs, self._active = specs, active

    def verdict(self, pdu: bytes) -> Verdict:
        """Draw every affecting fault once and combine them (see the module docstring)."""
        request: Request | None
        try:
            request = parse_request(pdu)
        except ModbusExceptionError:
            request = None
        touched = _spans(request)
        drop = False
        code: int | None = None
        delay_s = 0.0
        for fault, spans in self._active.values():
            if spans is not None and not any(
                table == t and start < end_t and start_t < end
                for table, start, end in touched
                for t, start_t, end_t in spans
            ):
                continue
            if not fault.hits():
                continue
            if fault.kind == "no_response":
                drop = True
            elif fault.kind == "exception":
                code = fault.exception_code if code is None else code
            else:
                delay_s += fault.delay_s
        if not (drop or code is not None or delay_s > 0.0):
            return PASS
        return Verdict(drop, code, delay_s)
