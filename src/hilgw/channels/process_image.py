"""The process image: the newest reading of every SCP channel, in registry order.

Acquisition writes it once per cycle on the cycle thread; every endpoint reads it (and
only reads it) when it publishes. It is the one contract between the measuring chain and
the fieldbuses, as a PLC's process image is between its I/O scan and its program: an
endpoint never reaches into the acquisition for values, and the lists are allocated once
(their length is the registry's), so reading costs no allocation and nothing grows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hilgw.channels.status import STATUS_STALE


@dataclass(slots=True)
class ProcessImage:
    """Values, ADC codes (``counts``: the raw converter output each value came from), status
    bits and sample times of the SCP channels.

    Index ``k`` is the ``k``-th channel of ``ChannelRegistry.group("scp", "discrete")``
    (the order of the channel specs an endpoint's artifact was built from).
    ``last_sampled`` lists the channels the latest cycle sampled, what is new to publish.
    """

    names: tuple[str, ...]
    values: list[float] = field(init=False)
    counts: list[int] = field(init=False)
    status: list[int] = field(init=False)
    sample_time_s: list[float] = field(init=False)
    last_sampled: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = len(self.names)
        self.values = [math.nan] * n
        self.counts = [0] * n
        self.status = [STATUS_STALE] * n
        self.sample_time_s = [math.nan] * n

    def __len__(self) -> int:
        return len(self.names)

    def copy_rows(self) -> tuple[list[float], list[int], list[int], list[float]]:
        """A consistent copy (on the cycle thread) for a reader on another thread or
        process: values, ADC codes, status bits, sample times. Four list copies, bounded by
        the number of channels."""
        return list(self.values), list(self.counts), list(self.status), list(self.sample_time_s)
