"""The reference controller's Modbus link: the exported register map and pymodbus, only
(plus the register word codec every Modbus side shares).

It reads the register-map CSV (``hilgw profile export-modbus-map``) as a third party
would: measurements from input registers / discrete inputs in as few reads as possible,
commands into holding registers as ONE write-multiple-registers request per period over
the span of the commands it sends (the other commands in that span keep the values read
back at connect), so the gateway applies them together at one cycle boundary.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from typing import Any

from hilgw.endpoints.modbus.encoding import float_words, words_float

MAX_READ = 125


@dataclass(frozen=True, slots=True)
class MapRow:
    """One row of the published register map."""

    name: str
    table: str
    address: int
    words: int
    data_type: str
    scale: float
    offset: float
    word_order: str

    @property
    def order(self) -> str:
        """The map's word order as the codec names it (CDAB: low word first)."""
        return "little" if self.word_order == "CDAB" else "big"

    def decode(self, words: list[int]) -> float:
        if self.data_type == "float32":
            return words_float(words[:2], self.order)
        if self.words == 2:
            first, second = words[0], words[1]
            high, low = (first, second) if self.order == "big" else (second, first)
            code = (high << 16) | low
            if self.data_type == "int32" and code & 0x80000000:
                code -= 1 << 32
        else:
            code = words[0]
            if self.data_type == "int16" and code & 0x8000:
                code -= 0x10000
        return code * self.scale + self.offset

    def encode(self, value: float) -> list[int]:
        if self.data_type == "float32":
            return list(float_words(value, self.order))
        return [round((value - self.offset) / self.scale) & 0xFFFF]


def read_register_map(text: str) -> dict[str, MapRow]:
    """The register map CSV -> rows by channel name."""
    rows: dict[str, MapRow] = {}
    for row in csv.DictReader(io.StringIO(text)):
        rows[row["name"]] = MapRow(
            row["name"],
            row["table"],
            int(row["address"]),
            int(row["words"]),
            row["type"],
            float(row["scale"]),
            float(row["offset"]),
            row.get("word_order", "") or "ABCD",
        )
    return rows


def _spans(rows: list[MapRow]) -> list[tuple[int, int]]:
    """(start, count) reads covering ``rows``, each at most MAX_READ registers long."""
    spans: list[tuple[int, int]] = []
    for row in sorted(rows, key=lambda r: r.address):
        end = row.address + row.words
        if spans and end - spans[-1][0] <= MAX_READ:
            start, count = spans[-1]
            spans[-1] = (start, max(count, end - start))
        else:
            spans.append((row.address, row.words))
    return spans


class ModbusLink:
    """Measurements and commands through a Modbus TCP server."""

    name = "modbus"

    def __init__(
        self, rows: dict[str, MapRow], client: Any, measured: tuple[str, ...], device_id: int
    ) -> None:
        self.rows = rows
        self.client = client
        self.device_id = device_id
        self.inputs = [rows[n] for n in measured if n in rows and rows[n].table == "input_register"]
        self.bits = [rows[n] for n in measured if n in rows and rows[n].table == "discrete_input"]
        self.carries = frozenset(n for n, r in rows.items() if r.table == "holding_register")
        self.latest: dict[str, float] = {}
        self.errors = 0
        self.sent = 0
        self._holding: dict[int, int] | None = None

    def receive(self, timeout_s: float = 0.0) -> dict[str, float]:
        """Read every measured channel (a failed read keeps the last values)."""
        for start, count in _spans(self.inputs):
            response = self.client.read_input_registers(
                start, count=count, device_id=self.device_id
            )
            if response.isError():
                self.errors += 1
                continue
            words = response.registers
            for row in self.inputs:
                if start <= row.address < start + count:
                    offset = row.address - start
                    self.latest[row.name] = row.decode(words[offset : offset + row.words])
        for start, count in _spans(self.bits):
            response = self.client.read_discrete_inputs(
                start, count=count, device_id=self.device_id
            )
            if response.isError():
                self.errors += 1
                continue
            for row in self.bits:
                if start <= row.address < start + count:
                    self.latest[row.name] = float(bool(response.bits[row.address - start]))
        return self.latest

    def send(self, values: dict[str, float]) -> None:
        """One write over the span of the holding registers that ``values`` set."""
        rows = [self.rows[n] for n in values if n in self.carries]
        if not rows:
            return
        start = min(r.address for r in rows)
        end = max(r.address + r.words for r in rows)
        holding = self._read_back(start, end)
        for row in rows:
            for k, word in enumerate(row.encode(values[row.name])):
                holding[row.address + k] = word
        words = [holding[a] for a in range(start, end)]
        response = self.client.write_registers(start, words, device_id=self.device_id)
        if response.isError():
            self.errors += 1
            self._holding = None  # read back again next time
        else:
            self.sent += 1

    def _read_back(self, start: int, end: int) -> dict[int, int]:
        """The holding registers in [start, end) as the gateway has them (read once)."""
        if self._holding is None or any(a not in self._holding for a in range(start, end)):
            response = self.client.read_holding_registers(
                start, count=end - start, device_id=self.device_id
            )
            if response.isError():
                raise ConnectionError(f"cannot read holding registers {start}..{end - 1}")
            self._holding = dict(zip(range(start, end), response.registers, strict=True))
        return self._holding

    def close(self) -> None:
        self.client.close()
