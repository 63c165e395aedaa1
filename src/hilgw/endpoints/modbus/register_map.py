"""The Modbus register map, generated from the channel registry (pure: no server).

Tables (Modbus data model): analog measurements in input registers, discrete channels in
discrete inputs, analog/enum/counter commands in holding registers, discrete commands in
coils. Addresses are 0-based protocol addresses allocated in registry order from each
table's base; ``register`` is the conventional 1-based number (30001 + address for input
registers, 40001 + for holding registers, 10001 + for discrete inputs, 1 + for coils).
float32 takes two registers in the profile's word order (big: high word first, ABCD);
int16 is the value's scaled code (value = code * scale + offset); a code wider than 16 bits
(a cycle counter) is int32/uint32 in two registers, in the same word order.

The CSV (:func:`register_map_csv`) is what mbpoll / Modbus Poll users load: one row per
register or coil with the 0-based protocol ``address``, the conventional ``register``
number (Modicon), the 1-based reference ``ref`` (mbpoll's ``-r``, Modbus Poll's address
with PLC addressing), the ``table`` and its read / write function codes, the data type and
word order, scale, offset, unit, range, access, rate, the names of enumerated values
(``values``: ``0=off;1=angle``), a description (the counters' wrap included) and the
``mbpoll`` arguments that read the entry. The reference controller reads the same CSV.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from typing import Literal

from hilgw.channels.registry import ChannelRegistry, ChannelSpec
from hilgw.channels.schema import CommandParams
from hilgw.endpoints.modbus.params import ModbusParams

Table = Literal["input_register", "discrete_input", "holding_register", "coil"]
REGISTER_OFFSET = {
    "input_register": 30001,
    "discrete_input": 10001,
    "holding_register": 40001,
    "coil": 1,
}
MAX_ADDRESS = 65535


@dataclass(frozen=True, slots=True)
class RegisterEntry:
    """One channel in the register map."""

    channel: ChannelSpec
    table: Table
    address: int
    words: int
    data_type: str  # float32, int16, uint16, bool

    @property
    def register(self) -> int:
        return REGISTER_OFFSET[self.table] + self.address

    @property
    def writable(self) -> bool:
        return self.table in ("holding_register", "coil")


@dataclass(slots=True)
class RegisterMap:
    """Every entry, and the problems found while allocating them."""

    params: ModbusParams
    entries: list[RegisterEntry]
    problems: list[tuple[str, str]]

    def table(self, table: Table) -> list[RegisterEntry]:
        return [e for e in self.entries if e.table == table]


def _table_and_type(spec: ChannelSpec, params: ModbusParams) -> tuple[Table, str, int]:
    if spec.group == "discrete":
        return "discrete_input", "bool", 1
    if spec.group == "command":
        kind = spec.params.kind if isinstance(spec.params, CommandParams) else "analog"
        if kind == "discrete":
            return "coil", "bool", 1
        if kind == "analog":
            return "holding_register", "float32", 2
        return "holding_register", "uint16", 1
    if params.analog_format == "int16":
        signed = spec.conversion.signed
        if spec.conversion.bits > 16:  # a wide code (a counter) takes two registers
            return "input_register", "int32" if signed else "uint32", 2
        return "input_register", "int16" if signed else "uint16", 1
    return "input_register", "float32", 2


def build_register_map(registry: ChannelRegistry, params: ModbusParams) -> RegisterMap:
    """Allocate every SCP, discrete and command channel; collect overlaps."""
    bases = {
        "input_register": params.input_register_base,
        "discrete_input": params.discrete_input_base,
        "holding_register": params.holding_register_base,
        "coil": params.coil_base,
    }
    entries: list[RegisterEntry] = []
    problems: list[tuple[str, str]] = []
    taken: dict[tuple[str, int], str] = {}
    pending: list[tuple[ChannelSpec, Table, str, int]] = []
    for spec in registry.on("modbus", "scp", "discrete", "command"):
        table, data_type, words = _table_and_type(spec, params)
        if spec.modbus is None:
            pending.append((spec, table, data_type, words))
            continue
        entries.append(RegisterEntry(spec, table, spec.modbus.address, words, data_type))
    for spec, table, data_type, words in pending:  # explicit ones first, then fill around
        address = bases[table]
        while any(
            (table, address + w) in taken or _claimed(entries, table, address + w)
            for w in range(words)
        ):
            address += 1
        entries.append(RegisterEntry(spec, table, address, words, data_type))
        for w in range(words):
            taken[(table, address + w)] = spec.name
    owner: dict[tuple[str, int], RegisterEntry] = {}
    for entry in entries:
        for w in range(entry.words):
            key = (entry.table, entry.address + w)
            if entry.address + w > MAX_ADDRESS:
                problems.append(
                    (
                        entry.channel.field,
                        f"{entry.channel.name}: address "
                        f"{entry.address + w} is beyond {MAX_ADDRESS}",
                    )
                )
            if key in owner and owner[key] is not entry:
                problems.append(
                    (
                        f"{entry.channel.field}.modbus",
                        f"{entry.table} {entry.address + w}: {entry.channel.name} "
                        f"overlaps {owner[key].channel.name}",
                    )
                )
            owner.setdefault(key, entry)
    entries.sort(key=lambda e: (list(REGISTER_OFFSET).index(e.table), e.address))
    return RegisterMap(params, entries, problems)


def _claimed(entries: list[RegisterEntry], table: str, address: int) -> bool:
    return any(e.table == table and e.address <= address < e.address + e.words for e in entries)


COLUMNS = (
    "address",
    "register",
    "table",
    "rw",
    "words",
    "type",
    "unit",
    "scale",
    "offset",
    "min",
    "max",
    "name",
    "description",
    "word_order",
    "ref",
    "read_fc",
    "write_fc",
    "rate_hz",
    "values",
    "mbpoll",
)
#: Modbus function codes: (read, write single / write multiple) per table
FUNCTION_CODES = {
    "input_register": ("04", ""),
    "discrete_input": ("02", ""),
    "holding_register": ("03", "06/16"),
    "coil": ("01", "05/15"),
}
#: mbpoll's -t per (table, data type)
MBPOLL_TYPES = {"input_register": "3", "discrete_input": "1", "holding_register": "4", "coil": "0"}
MBPOLL_FORMATS = {"float32": ":float", "int16": ":int16", "int32": ":int", "uint32": ":int"}


def mbpoll_arguments(entry: RegisterEntry, params: ModbusParams) -> str:
    """mbpoll's arguments reading ``entry`` (1-based reference, mbpoll's default; add
    ``-m tcp -p PORT HOST``). uint32 shows as mbpoll's signed 32-bit ``int``."""
    kind = MBPOLL_TYPES[entry.table] + MBPOLL_FORMATS.get(entry.data_type, "")
    order = " -B" if entry.words == 2 and params.word_order == "big" else ""
    return f"-a {params.device_id} -t {kind}{order} -r {entry.address + 1} -c 1"


def _row(entry: RegisterEntry, params: ModbusParams) -> list[str]:
    from hilgw.channels.value_tables import value_table, wrap_note  # as the DBC's

    spec = entry.channel
    conv = spec.conversion
    scaled = entry.data_type in ("int16", "uint16", "int32", "uint32")
    word_order = params.word_order
    note = wrap_note(spec)
    description = f"{spec.description.rstrip('.')}. {note}" if note else spec.description
    read_fc, write_fc = FUNCTION_CODES[entry.table]
    if entry.table == "holding_register" and entry.words == 2:
        write_fc = "16"  # two registers: write multiple only
    return [
        str(entry.address),
        str(entry.register),
        entry.table,
        "RW" if entry.writable else "R",
        str(entry.words),
        entry.data_type,
        spec.unit,
        f"{conv.scale:g}" if scaled else "1",
        f"{conv.offset:g}" if scaled else "0",
        f"{spec.low:.12g}",
        f"{spec.high:.12g}",
        spec.name,
        description,
        ("ABCD" if word_order == "big" else "CDAB") if entry.words == 2 else "",
        str(entry.address + 1),
        read_fc,
        write_fc,
        f"{spec.rate_hz:g}" if spec.rate_hz else "",
        ";".join(f"{k}={v}" for k, v in value_table(spec).items()),
        mbpoll_arguments(entry, params),
    ]


def register_map_csv(register_map: RegisterMap) -> str:
    """The map as CSV, one row per channel."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    for entry in register_map.entries:
        writer.writerow(_row(entry, register_map.params))
    return out.getvalue()


def register_map_markdown(register_map: RegisterMap, title: str) -> str:
    """The map as a Markdown table, with the conventions stated above it."""
    p = register_map.params
    order = "high word first (ABCD)" if p.word_order == "big" else "low word first (CDAB)"
    lines = [
        f"# Modbus register map: {title}",
        "",
        f"Device id {p.device_id}. Addresses are 0-based protocol addresses; `register` is "
        "the conventional number (Modicon), `ref` the 1-based reference (mbpoll's `-r`). "
        f"float32 values take two registers, {order}, each word big-endian. Scaled "
        "integers: value = code x scale + offset. Counters wrap (their description says "
        "at what); `values` names an enumerated entry's codes.",
        "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "|".join("---" for _ in COLUMNS) + "|",
    ]
    lines += [
        "| " + " | ".join(cell.replace("|", "/") for cell in _row(entry, p)) + " |"
        for entry in register_map.entries
    ]
    return "\n".join(lines) + "\n"
