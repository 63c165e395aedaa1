"""Engineering values <-> Modbus register words, per the register map (pure).

Each table's entries get compact *slots* in address order (a float32 takes two), and an
address index maps every protocol address to its slot or -1 (unmapped). Measurements are
packed by :class:`MeasurementPacker` (the gateway, every cycle); commands are decoded and
range-checked by :func:`decode_command` (the server, on every write).

float32: IEEE single in two registers, high word first for word order ``big`` (ABCD),
low word first for ``little`` (CDAB); each word big-endian on the wire. Scaled integers:
value = code x scale + offset, one register (int16/uint16) or two for codes wider than 16
bits (int32/uint32, in the float word order); a reading with no value (NaN) is the lowest
code (-32768, 0 ...), the sentinel the register map states.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hilgw.channels.command_check import check_command
from hilgw.endpoints.modbus.image import RegisterImage
from hilgw.endpoints.modbus.pdu import ILLEGAL_DATA_VALUE, ModbusExceptionError, Table
from hilgw.endpoints.modbus.register_map import RegisterEntry, RegisterMap
from hilgw.errors import CommandRejectedError

ADDRESSES = 0x10000
FLOAT_TOLERANCE = 1e-6  # relative: a float32 rounding of a range limit still passes


@dataclass(slots=True)
class TableIndex:
    """One table: its entries in address order, their first slots, and address -> slot."""

    entries: list[RegisterEntry]
    first_slot: list[int]
    slot_of: NDArray[np.int32]  # per protocol address: slot, or -1
    entry_of_slot: list[int]  # per slot: index into ``entries``
    size: int


def index_table(register_map: RegisterMap, table: Table) -> TableIndex:
    entries = sorted(register_map.table(table), key=lambda e: e.address)
    slot_of = np.full(ADDRESSES, -1, dtype=np.int32)
    first_slot: list[int] = []
    entry_of_slot: list[int] = []
    slot = 0
    for k, entry in enumerate(entries):
        first_slot.append(slot)
        for w in range(entry.words):
            if entry.address + w < ADDRESSES:
                slot_of[entry.address + w] = slot
            entry_of_slot.append(k)
            slot += 1
    return TableIndex(entries, first_slot, slot_of, entry_of_slot, slot)


def float_words(value: float, word_order: str) -> tuple[int, int]:
    """The two registers of a float32, in the map's word order."""
    high, low = struct.unpack(">HH", struct.pack(">f", value))
    return (high, low) if word_order == "big" else (low, high)


def words_float(words: tuple[int, int] | list[int], word_order: str) -> float:
    first, second = int(words[0]), int(words[1])
    high, low = (first, second) if word_order == "big" else (second, first)
    value: float = struct.unpack(">f", struct.pack(">HH", high, low))[0]
    return value


class MeasurementPacker:
    """Packs the SCP and discrete readings into a register image's words and bits."""

    def __init__(self, register_map: RegisterMap) -> None:
        big = register_map.params.word_order == "big"
        words = index_table(register_map, "input_register")
        float_src, float_hi, float_lo = [], [], []
        int_src: list[int] = []
        int_lo: list[int] = []
        int_scale: list[float] = []
        int_offset: list[float] = []
        int_min: list[int] = []
        int_max: list[int] = []
        wide: list[int] = []
        wide_hi: list[int] = []
        for entry, slot in zip(words.entries, words.first_slot, strict=True):
            if entry.data_type == "float32":
                float_src.append(entry.channel.index)
                float_hi.append(slot if big else slot + 1)
                float_lo.append(slot + 1 if big else slot)
                continue
            conv = entry.channel.conversion
            width = 16 * entry.words
            signed = entry.data_type.startswith("int")
            int_src.append(entry.channel.index)
            if entry.words == 2:  # int32/uint32: the high word where the word order says
                wide.append(len(int_lo))
                wide_hi.append(slot if big else slot + 1)
                int_lo.append(slot + 1 if big else slot)
            else:
                int_lo.append(slot)
            int_scale.append(conv.scale)
            int_offset.append(conv.offset)
            int_min.append(-(1 << (width - 1)) if signed else 0)
            int_max.append((1 << (width - 1)) - 1 if signed else (1 << width) - 1)
        self._float_src = np.array(float_src, dtype=np.intp)
        self._float_hi = np.array(float_hi, dtype=np.intp)
        self._float_lo = np.array(float_lo, dtype=np.intp)
        self._int_src = np.array(int_src, dtype=np.intp)
        self._int_lo = np.array(int_lo, dtype=np.intp)
        self._wide = np.array(wide, dtype=np.intp)
        self._wide_hi = np.array(wide_hi, dtype=np.intp)
        self._int_scale = np.array(int_scale)
        self._int_offset = np.array(int_offset)
        self._int_min = np.array(int_min, dtype=np.float64)
        self._int_max = np.array(int_max, dtype=np.float64)
        discrete = index_table(register_map, "discrete_input")
        self._bit_src = np.array([e.channel.index for e in discrete.entries], dtype=np.intp)

    def pack(self, readings: list[float], image: RegisterImage) -> None:
        """One cycle's refresh of the image, under its sequence lock."""
        values = np.asarray(readings, dtype=np.float64)
        image.begin_write()
        try:
            if self._float_src.size:
                raw = values[self._float_src].astype(np.float32).view(np.uint32)
                image.words[self._float_hi] = raw >> 16
                image.words[self._float_lo] = raw & 0xFFFF
            if self._int_src.size:
                v = values[self._int_src]
                codes = np.where(
                    np.isnan(v), self._int_min, np.rint((v - self._int_offset) / self._int_scale)
                )
                codes = np.clip(codes, self._int_min, self._int_max).astype(np.int64)
                image.words[self._int_lo] = codes & 0xFFFF  # two's complement low words
                if self._wide.size:
                    image.words[self._wide_hi] = (codes[self._wide] >> 16) & 0xFFFF
            if self._bit_src.size:
                image.bits[:] = values[self._bit_src] >= 0.5
        finally:
            image.end_write()


def encode_command(entry: RegisterEntry, value: float, word_order: str) -> list[int]:
    """The register words (or the bit) that hold a command value."""
    if entry.data_type == "bool":
        return [1 if value >= 0.5 else 0]
    if entry.data_type == "float32":
        return list(float_words(value, word_order))
    return [entry.channel.conversion.to_raw(value) & 0xFFFF]


def decode_command(entry: RegisterEntry, words: list[int], word_order: str, function: int) -> float:
    """A command's value from its words, or exception 03 when it is outside its range."""
    spec = entry.channel
    if entry.data_type == "bool":
        return float(words[0])
    if entry.data_type == "float32":
        value = words_float(words, word_order)
        slack = FLOAT_TOLERANCE * max(abs(spec.low), abs(spec.high), 1.0)
    else:
        code = words[0] - 0x10000 if entry.data_type == "int16" and words[0] & 0x8000 else words[0]
        value = spec.conversion.to_value(code)
        slack = 1e-9 * max(abs(spec.low), abs(spec.high), 1.0)
    try:
        return check_command(spec, value, slack)
    except CommandRejectedError as rejected:  # at the Modbus edge: exception 03
        raise ModbusExceptionError(function, ILLEGAL_DATA_VALUE, rejected.detail) from None
