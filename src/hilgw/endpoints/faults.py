"""Bus faults: what a fault-injection scenario does to an endpoint's traffic.

A :class:`BusFault` is plain data. Each endpoint kind says which kinds it can apply
(``Endpoint.fault_kinds``); the scenario layer only decides when a fault starts and ends.
Who applies them: the message faults (``drop``, ``delay``, ``duplicate``, ``corrupt``,
``stop``) on CAN and Zenoh are one pipeline (:mod:`hilgw.endpoints.fault_pipeline`), run
by the endpoint base class around the kind's messages; ``error_frames`` and ``bus_off``
act on the whole CAN node, in the CAN endpoint; the Modbus faults act in the Modbus server
process, on its request/response traffic (:mod:`hilgw.endpoints.modbus.faults`). Kinds:

* ``drop`` - messages are not sent (or, ``direction: rx``, received commands are lost);
* ``delay`` - messages leave ``delay_s`` late (Modbus: the answer is delayed);
* ``duplicate`` - every affected message goes out twice;
* ``corrupt`` - a payload bit is flipped after encoding (checksums then fail);
* ``stop`` - transmission of the affected messages stops altogether;
* ``error_frames`` - the endpoint puts CAN error frames on the bus;
* ``bus_off`` - the CAN node goes bus-off: error frames, then silence both ways;
* ``exception`` - Modbus requests on the affected registers get ``exception_code``;
* ``no_response`` - Modbus requests get no answer at all (the client times out);
* ``stale`` - Modbus registers stop being refreshed (they keep their last values).

``targets`` names what is affected (CAN: DBC message names; Modbus and Zenoh: channel
names); empty means all traffic of that endpoint. ``probability`` applies the fault to a
random share of the affected messages, drawn from a generator seeded with ``seed``.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Literal

BusFaultKind = Literal[
    "drop",
    "delay",
    "duplicate",
    "corrupt",
    "stop",
    "error_frames",
    "bus_off",
    "exception",
    "no_response",
    "stale",
]
Direction = Literal["tx", "rx"]


@dataclass(slots=True)
class BusFault:
    """One fault on one endpoint's traffic while it is active."""

    kind: BusFaultKind
    targets: frozenset[str] = frozenset()
    direction: Direction = "tx"
    probability: float = 1.0
    delay_s: float = 0.0
    exception_code: int = 4
    seed: int = 0
    rng: random.Random = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)

    def affects(self, name: str) -> bool:
        """True when message ``name`` is a target (every message when none are named)."""
        return not self.targets or name in self.targets

    def hits(self) -> bool:
        """Draw whether this message is affected (always at probability 1)."""
        return self.probability >= 1.0 or self.rng.random() < self.probability
