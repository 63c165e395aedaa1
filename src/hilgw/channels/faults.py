"""Sensor and channel faults: what a fault-injection scenario does to a measuring channel.

A fault is a small object that a chain applies at one stage of its measuring chain
(paper Fig. 7), so the ADC counts and the status bits stay consistent with the value the
DAQ reports: a stuck-at value still goes through the ADC, an open current loop shows the
NE43 fault bit. Stages, in chain order:

1. ``on_value`` - the sensor's reading in engineering units, referred to its input
   (after the lag and the channel's own offset, drift and noise; a speed pickup: rpm
   before the pulse counter; a discrete channel: its contact state, 0 or 1):
   :class:`StuckAt`, :class:`Offset`, :class:`Drift`, :class:`Noise`, :class:`Spikes`;
2. ``on_signal`` - the sensor's electrical output (mA, mV): :class:`OpenCircuit`;
3. ``on_code`` - the ADC's counts: :class:`Saturation`;
4. ``on_output`` - what the DAQ reports: :class:`Dropout`.

RCP channels (``RcpSystem.inject``) have block hooks instead: ``on_block`` before the
24-bit converter (StuckAt, Offset, Saturation), ``on_block_output`` after it (Dropout).

Faults of one stage apply in the order they were injected (StuckAt then Offset reads the
stuck value plus the offset; Offset then StuckAt reads the stuck value); a later stage
acts on what the earlier ones made (Dropout hides them all). A fault object is a
description: ``inject`` starts a fresh copy per channel (:meth:`ChannelFault.start`), so
one object may be injected on several channels under one fault id, each with its own
state (its captured value, its noise generator seeded from the seed and the channel's
name).

Which channel kinds a fault applies to (``kinds``; ``contact`` is a discrete channel,
``vibration``/``pulsation``/``strain`` are RCP channels); any other pairing is a
ConfigError naming the channel and its kind:

=============  =================================================================
StuckAt        every kind (a discrete channel: forced 0 or 1; RCP: a constant block)
Offset         every analog kind (thermocouple ... computed, speed_pickup) and RCP
Drift          every analog kind
Noise, Spikes  every analog kind
Dropout        every kind (RCP: NaN blocks, or the last sample held)
OpenCircuit    current_loop (0 mA: NE43 fault-low, a value below the range) and
               thermocouple (upscale burnout: the ADC at its top code, fault-high)
Saturation     the kinds with an ADC: thermocouple, current_loop, voltage, bridge; RCP
=============  =================================================================

A disagreement in a redundant group (the three speed pickups of a shaft, say) is an
:class:`Offset` (or :class:`StuckAt`) on one instance of the group, e.g.
``scp.inject("n_fr_pickup_2_rpm", "pickup-2-off", Offset(150.0))``; the scenario layer
maps its "disagreement" onto that.
"""

from __future__ import annotations

import copy
import difflib
import math
import random
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from hilgw.channels.status import (
    STATUS_FAULT_HIGH,
    STATUS_OK,
    STATUS_SATURATED,
    STATUS_STALE,
)
from hilgw.errors import ConfigError

Reading = tuple[float, int, int]  # (engineering value, ADC counts, status bits)

CONTACT = "contact"  # the kind of a discrete channel (its registry sensor name)
ANALOG_KINDS = frozenset(
    {"thermocouple", "current_loop", "voltage", "bridge", "computed", "speed_pickup"}
)
ADC_KINDS = frozenset({"thermocouple", "current_loop", "voltage", "bridge"})
RCP_KINDS = frozenset({"vibration", "pulsation", "strain"})  # dynamic (RCP) channels
ALL_KINDS = ANALOG_KINDS | {CONTACT}


def _identity(value: float) -> float:
    return value


@dataclass(frozen=True, slots=True)
class FaultTarget:
    """The channel a fault starts on, as the fault needs to see it."""

    name: str
    kind: str  # the sensor kind, or ``contact`` for a discrete channel
    reading: Reading  # the channel's latest reading when the fault starts
    #: the input-referred value the DAQ reads as a given engineering value (its inverse)
    input_of: Callable[[float], float] = _identity
    #: a sensor signal beyond the ADC's top (an amplifier driven to its positive rail)
    rail_signal: float = math.nan
    #: the converter's full scale in engineering units (RCP channels: +-full_scale)
    full_scale: float = math.nan


class ChannelFault:
    """Base class: every stage passes through unchanged.

    Subclasses override the hook of their stage and say which channel ``kinds`` they
    apply to; ``status`` holds extra status bits the fault sets on every reading.
    """

    __slots__ = ()

    kinds: ClassVar[frozenset[str]] = ALL_KINDS

    @property
    def status(self) -> int:
        return STATUS_OK

    def start(self, target: FaultTarget) -> ChannelFault:
        """A fresh copy of this fault, bound to ``target`` (ConfigError if it does not apply)."""
        if target.kind not in self.kinds:
            raise ConfigError(
                f"{type(self).__name__} does not apply to '{target.name}', a {target.kind} "
                f"channel (it applies to: {', '.join(sorted(self.kinds))})"
            )
        started = copy.copy(self)
        started._begin(target)
        return started

    def _begin(self, target: FaultTarget) -> None:
        """Set up the per-channel state of a started copy."""

    def on_value(self, x: float, t_s: float) -> float:
        """Stage 1: the input-referred reading in engineering units."""
        return x

    def on_signal(self, signal: float) -> float:
        """Stage 2: the sensor's electrical output."""
        return signal

    def on_code(self, counts: int, max_code: int) -> int:
        """Stage 3: the ADC's counts."""
        return counts

    def on_output(self, reading: Reading) -> Reading:
        """Stage 4: what the DAQ reports."""
        return reading

    def on_block(self, samples: NDArray[np.float32]) -> None:
        """RCP: one channel's samples of a block before the converter, changed in place."""

    def on_block_output(self, samples: NDArray[np.float32]) -> None:
        """RCP: one channel's converted samples of a block, changed in place."""


def _finite(name: str, value: float) -> float:
    if not math.isfinite(value):
        raise ConfigError(f"must be a finite number, got {value!r}", field=name)
    return float(value)


def _fault_rng(seed: int, channel: str) -> random.Random:
    """A generator per (seed, channel): the same seed, the same sequence on each channel,
    and different channels under one fault id do not move in lockstep."""
    return random.Random(f"{seed}/{channel}")


@dataclass(slots=True)
class StuckAt(ChannelFault):
    """The reading freezes at ``value`` (engineering units), or where it was when the fault
    started (``None``). It still goes through the sensor and the ADC: counts and status
    follow (a current-loop transmitter clips at 3.8/20.5 mA as it would). A discrete
    channel is forced to ``value`` 0 or 1; an RCP channel's block is constant."""

    kinds: ClassVar[frozenset[str]] = ALL_KINDS | RCP_KINDS
    value: float | None = None
    _input: float | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.value is not None:
            self.value = _finite("StuckAt.value", self.value)

    def _begin(self, target: FaultTarget) -> None:
        if self.value is None:
            now = target.reading[0]  # not sampled yet (NaN): the first sample's value
            self._input = target.input_of(now) if math.isfinite(now) else None
            return
        if target.kind == CONTACT and self.value not in (0.0, 1.0):
            raise ConfigError(
                f"StuckAt on the discrete channel '{target.name}' needs 0 or 1, got {self.value:g}"
            )
        self._input = target.input_of(self.value)

    def on_value(self, x: float, t_s: float) -> float:
        if self._input is None:
            self._input = x
        return self._input

    def on_block(self, samples: NDArray[np.float32]) -> None:
        if self._input is None and samples.size:
            self._input = float(samples[0])
        if self._input is not None:
            samples[:] = self._input


@dataclass(slots=True)
class Offset(ChannelFault):
    """A constant error ``delta`` in engineering units (a zero shift, a mis-calibration)."""

    kinds: ClassVar[frozenset[str]] = ANALOG_KINDS | RCP_KINDS
    delta: float

    def __post_init__(self) -> None:
        self.delta = _finite("Offset.delta", self.delta)

    def on_value(self, x: float, t_s: float) -> float:
        return x + self.delta

    def on_block(self, samples: NDArray[np.float32]) -> None:
        samples += np.float32(self.delta)


@dataclass(slots=True)
class Drift(ChannelFault):
    """An offset growing at ``rate_per_s`` (engineering units per second) from bench time
    ``start_s`` (``None``: from the first sample after injection)."""

    kinds: ClassVar[frozenset[str]] = ANALOG_KINDS
    rate_per_s: float
    start_s: float | None = None
    _from_s: float | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.rate_per_s = _finite("Drift.rate_per_s", self.rate_per_s)
        if self.start_s is not None:
            self.start_s = _finite("Drift.start_s", self.start_s)

    def _begin(self, target: FaultTarget) -> None:
        self._from_s = self.start_s

    def on_value(self, x: float, t_s: float) -> float:
        if self._from_s is None:
            self._from_s = t_s
        elapsed_s = t_s - self._from_s
        return x + self.rate_per_s * elapsed_s if elapsed_s > 0.0 else x


@dataclass(slots=True)
class Noise(ChannelFault):
    """Extra Gaussian noise of standard deviation ``sigma`` (engineering units), seeded."""

    kinds: ClassVar[frozenset[str]] = ANALOG_KINDS
    sigma: float
    seed: int = 0
    _rng: random.Random | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sigma) and self.sigma >= 0.0):
            raise ConfigError(f"must be >= 0, got {self.sigma!r}", field="Noise.sigma")

    def _begin(self, target: FaultTarget) -> None:
        self._rng = _fault_rng(self.seed, target.name)

    def on_value(self, x: float, t_s: float) -> float:
        rng = self._rng
        return x + rng.gauss(0.0, self.sigma) if rng is not None else x


@dataclass(slots=True)
class Spikes(ChannelFault):
    """Each sample is hit with ``probability`` by a spike of +``amplitude`` or
    -``amplitude`` (equally likely), seeded: EMI on a long cable, a loose contact."""

    kinds: ClassVar[frozenset[str]] = ANALOG_KINDS
    amplitude: float
    probability: float
    seed: int = 0
    _rng: random.Random | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.amplitude = _finite("Spikes.amplitude", self.amplitude)
        if not 0.0 <= self.probability <= 1.0:
            raise ConfigError(
                f"must be in [0, 1], got {self.probability!r}", field="Spikes.probability"
            )

    def _begin(self, target: FaultTarget) -> None:
        self._rng = _fault_rng(self.seed, target.name)

    def on_value(self, x: float, t_s: float) -> float:
        rng = self._rng
        if rng is None or rng.random() >= self.probability:
            return x
        return x + self.amplitude if rng.random() < 0.5 else x - self.amplitude


@dataclass(slots=True)
class OpenCircuit(ChannelFault):
    """A broken wire. A 4-20 mA loop carries 0 mA: the NE43 fault-low bit and the value the
    DAQ computes from 0 mA (a quarter span below the range). An open thermocouple reads
    upscale burnout: the burnout current drives the amplifier to its rail, the ADC sits
    at its top code (saturated) and the reading carries the fault-high bit."""

    kinds: ClassVar[frozenset[str]] = frozenset({"current_loop", "thermocouple"})
    _signal: float = field(default=0.0, init=False, repr=False)
    _status: int = field(default=STATUS_OK, init=False, repr=False)

    def _begin(self, target: FaultTarget) -> None:
        if target.kind == "thermocouple":
            self._signal, self._status = target.rail_signal, STATUS_FAULT_HIGH
        else:
            self._signal, self._status = 0.0, STATUS_OK  # the sensor flags < 3.6 mA itself

    @property
    def status(self) -> int:
        return self._status

    def on_signal(self, signal: float) -> float:
        return self._signal


@dataclass(slots=True)
class Saturation(ChannelFault):
    """The ADC pinned at its top code (``high``) or its bottom code, STATUS_SATURATED set:
    an amplifier at its rail, an over-range input the conditioning cannot follow."""

    kinds: ClassVar[frozenset[str]] = ADC_KINDS | RCP_KINDS
    high: bool = True
    _full_scale: float = field(default=math.nan, init=False, repr=False)

    def _begin(self, target: FaultTarget) -> None:
        self._full_scale = target.full_scale if self.high else -target.full_scale

    @property
    def status(self) -> int:
        return STATUS_SATURATED

    def on_code(self, counts: int, max_code: int) -> int:
        return max_code if self.high else 0

    def on_block(self, samples: NDArray[np.float32]) -> None:
        samples[:] = self._full_scale


@dataclass(slots=True)
class Dropout(ChannelFault):
    """No new samples: the DAQ reports NaN (counts 0) or, with ``hold_last``, the reading
    it had when the fault started; STATUS_STALE either way. An RCP channel's blocks are
    NaN (or its last sample, held)."""

    kinds: ClassVar[frozenset[str]] = ALL_KINDS | RCP_KINDS
    hold_last: bool = False
    _held: Reading = field(default=(math.nan, 0, STATUS_STALE), init=False, repr=False)

    def _begin(self, target: FaultTarget) -> None:
        if self.hold_last:
            value, counts, status = target.reading
            self._held = (value, counts, status | STATUS_STALE)
        else:
            self._held = (math.nan, 0, STATUS_STALE)

    def on_output(self, reading: Reading) -> Reading:
        return self._held

    def on_block_output(self, samples: NDArray[np.float32]) -> None:
        samples[:] = self._held[0]


class FaultStack:
    """The started faults of one channel, in injection order, split by stage (what a
    chain's faulted sampling path reads)."""

    __slots__ = ("block", "block_output", "code", "faults", "output", "signal", "status", "value")

    def __init__(self, faults: Sequence[ChannelFault]) -> None:
        self.faults = tuple(faults)
        self.value = _using(self.faults, "on_value")
        self.signal = _using(self.faults, "on_signal")
        self.code = _using(self.faults, "on_code")
        self.output = _using(self.faults, "on_output")
        self.block = _using(self.faults, "on_block")
        self.block_output = _using(self.faults, "on_block_output")
        status = STATUS_OK
        for f in self.faults:
            status |= f.status
        self.status = status


def _using(faults: tuple[ChannelFault, ...], hook: str) -> tuple[ChannelFault, ...]:
    """The faults whose class overrides ``hook`` (the chain calls only those)."""
    base = getattr(ChannelFault, hook)
    return tuple(f for f in faults if getattr(type(f), hook) is not base)


def unknown_channel(name: str, known: Collection[str], what: str, hint: str = "") -> ConfigError:
    """The error for a fault on a channel that does not exist, with close matches."""
    close = difflib.get_close_matches(name, list(known), n=5, cutoff=0.6)
    matches = f"; close matches: {', '.join(close)}" if close else ""
    return ConfigError(f"no {what} named '{name}'{matches}{hint}")


def channels_by_fault(
    faults: dict[int, list[tuple[str, ChannelFault]]], names: Sequence[str]
) -> dict[str, list[str]]:
    """Fault id -> the names of the channels it is active on, from a channel system's
    faults by channel index (SCP and RCP keep them alike)."""
    out: dict[str, list[str]] = {}
    for k, active in faults.items():
        for fault_id, _ in active:
            owners = out.setdefault(fault_id, [])
            if names[k] not in owners:
                owners.append(names[k])
    return out
