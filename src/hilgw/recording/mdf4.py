"""One ASAM MDF 4.10 file of a recording, written as an unfinalized MDF and appended to
every second, finalized when the part closes.

Why this way: asammdf builds a file in memory (or a temporary file) and writes it with
``save``; saving a growing file every second costs what the file holds (the default
bench writes 4.4 MB of MDF4 per second, 16 GB an hour), so the cost grows with uptime.
Rotating one-second part files would scatter a run over thousands of files. Instead the
whole block structure (ID, HD, FH, one DG with the channel groups, their CN, TX and SI
blocks) is written once when the part opens, with the identification ``UnFinMF`` and
the standard unfinalized flags "cycle counters of the CG blocks" and "length of the
last DT block" to update. The one DT block comes last; every batch appends its records
to it (a few ``os.write`` calls of whole records, the GIL yielded between them) and the
writer fsyncs, so a SIGKILL leaves a file that holds everything up to the last second.
asammdf (4.10+, ``MDF4._finalize``) finalizes such a file when it opens it (a copy):
the DT's length from the file's end, the cycle counters by sorting the records; a
write cut by the kill leaves a torn last record, which its sorter drops. ``close``
finalizes in place: the cycle counters, the DT's length and the identification ``MDF``
are rewritten (a few hundred bytes), so a closed part is an ordinary MDF4 file. A batch
costs encoding its records (numpy structured arrays, no per-sample Python) and writing
them: nothing grows with the file. Measured (``benchmarks/recording.py --mdf4-only``, a
shared 2-core machine, four runs): the writer sustains 160-290 MB/s with an fsync per
second, 1.4-2.2x asammdf's own append/extend + save of the same data and 36-66x the
default bench's 4.4 MB/s; the recorder keeps up in real time at 409.6k S/s x 24 RCP.
(The finalizer finds the DT's end at the next block id ``##XX`` on an 8-byte boundary
after it; sample bytes that spell one there would cut the DT short, a chance under
2^-64 per 8 bytes.)

The data group is unsorted (asammdf sorts it when it opens the file): every record starts
with a one-byte record id naming its channel group, as a bus logger writes them:

* ``SCP`` (id 1): ``time`` (bench s, the master) and every SCP/discrete channel, float64,
  a record per SCP row (as the TDMS ``SCP`` group).
* ``RCP`` (id 2): ``time`` and every RCP channel, float32 as the acquisition produces
  them, a record per sample. The master is explicit, so a gap (samples skipped or shed)
  is simply absent samples, not NaN.
* ``CAN_DataFrame`` (id 3, when the run has a CAN endpoint): the ASAM bus-logging group
  (CG flags bus event and plain bus event, SI bus type CAN): ``time`` and the structure
  ``CAN_DataFrame`` with ``.BusChannel`` (1), ``.ID``, ``.IDE``, ``.DLC``,
  ``.DataLength``, ``.DataBytes`` (8 bytes: the bench's CAN is classical CAN), ``.Dir``
  (0 received, 1 sent by the gateway), ``.RTR``; asammdf's ``extract_bus_logging``
  decodes it with the profile's DBC (``hilgw profile export-dbc``). Error frames are
  not logged here (the candump log has them).
* ``commands`` (id 4): ``time`` and every command, a record when one changed.

Every channel carries its unit, its range as the CN limits and a comment (description,
sensor, rate, and the fieldbus code conversion ``value = offset + scale x code`` of the
registry, the one source of truth). The values are stored as physical values (float) as
the TDMS file stores them, so their CN needs no linear CC block; an enum command (its
``choices``) has a value-to-text CC, so a reader shows its name. Events are in the
TDMS file and events.csv, not here.
"""

from __future__ import annotations

import os
from datetime import UTC, datetime
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hilgw.channels.registry import ChannelSpec
from hilgw.recording.batch import Batch, Frame, RcpBlock, yield_gil
from hilgw.recording.layout import Properties, RecordingLayout

SCP_ID, RCP_ID, CAN_ID, COMMANDS_ID = 1, 2, 3, 4
#: the bench's CAN channel number in ``CAN_DataFrame.BusChannel``
BUS_CHANNEL = 1
DT_HEADER_BYTES = 24
#: records encoded and written at a time (each well under a millisecond to encode)
PIECE_ROWS = 256
PIECE_SAMPLES = 8192
#: unfinalized flags: update the CG cycle counters and the last DT block's length
UNFINALIZED_FLAGS = 0x1 | 0x4

#: one CAN_DataFrame record after the record id: time, then the structure's fields
CAN_DTYPE = np.dtype(
    [
        ("rid", "u1"),
        ("time", "<f8"),
        ("bus", "u1"),
        ("can_id", "<u4"),
        ("ide", "u1"),
        ("dlc", "u1"),
        ("length", "u1"),
        ("data", "u1", (8,)),
        ("dir", "u1"),
        ("rtr", "u1"),
    ]
)
#: (name, byte offset in the record after the id, bit count, data type) of each field
CAN_FIELDS = (
    ("BusChannel", 8, 8, 0),
    ("ID", 9, 29, 0),
    ("IDE", 13, 1, 0),
    ("DLC", 14, 4, 0),
    ("DataLength", 15, 8, 0),
    ("DataBytes", 16, 64, 10),
    ("Dir", 24, 1, 0),
    ("RTR", 25, 1, 0),
)


def record_dtype(channels: int, value_type: str) -> np.dtype[Any]:
    """A record of a value group: the id, the time, one value per channel (packed)."""
    return np.dtype([("rid", "u1"), ("time", "<f8"), ("values", value_type, (channels,))])


def channel_comment(spec: ChannelSpec) -> str:
    """The CN comment: what a reader needs besides name and unit."""
    c = spec.conversion
    parts = [spec.description or spec.name]
    if spec.sensor:
        parts.append(f"sensor: {spec.sensor}")
    parts.append(f"range {spec.low:g}..{spec.high:g} {spec.unit}, sampled at {spec.rate_hz:g} Hz")
    if spec.group != "rcp":
        sign = "signed" if c.signed else "unsigned"
        parts.append(
            f"fieldbus code: value = {c.offset:g} + {c.scale:g} x code ({c.bits}-bit {sign})"
        )
    return "; ".join(parts)


def value_texts(spec: ChannelSpec) -> Any:
    """An enum command's value-to-text conversion (its ``choices``), else None."""
    from asammdf.blocks.conversion_utils import from_dict

    choices = getattr(spec.params, "choices", None)
    if not choices:
        return None
    table: dict[str, object] = {"default": b""}
    for k, (value, text) in enumerate(sorted(choices.items())):
        table[f"val_{k}"] = float(value)
        table[f"text_{k}"] = str(text).encode("utf-8")
    return from_dict(table)


class Mdf4Part:
    """An open, unfinalized MDF4 file: the blocks at open, records appended per batch."""

    def __init__(
        self,
        path: Path,
        layout: RecordingLayout,
        root: Properties,
        *,
        can_log: bool,
        start_epoch_s: float,
    ) -> None:
        self.path = path
        self.layout = layout
        self.can_log = can_log
        self._scp_dtype = record_dtype(len(layout.scp), "<f8")
        self._rcp_dtype = record_dtype(len(layout.rcp), "<f4")
        self._cmd_dtype = record_dtype(len(layout.commands), "<f8")
        self.cycles = {SCP_ID: 0, RCP_ID: 0, CAN_ID: 0, COMMANDS_ID: 0}
        self._groups: dict[int, Any] = {}
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        # (no O_APPEND: Linux's pwrite appends with it, and close rewrites the header)
        self._identification: Any = None
        self._dt_address = 0
        self.bytes_written = 0
        self._closed = False
        self._append(self._structure(root, start_epoch_s))
        os.fsync(self._fd)

    # -- the blocks, once --

    def _structure(self, root: Properties, start_epoch_s: float) -> bytes:
        from asammdf.blocks import v4_blocks as b
        from asammdf.blocks import v4_constants as c

        ident = b.FileIdentificationBlock(version="4.10")
        ident.file_identification = b"UnFinMF "
        ident.unfinalized_standard_flags = UNFINALIZED_FLAGS
        ident.program_identification = b"hilgw   "
        self._identification = ident
        blocks: list[Any] = []
        texts: dict[Any, int] = {}
        si_map: dict[Any, int] = {}
        address = 64
        header = b.HeaderBlock()
        header.start_time = datetime.fromtimestamp(start_epoch_s, UTC)
        lines = "".join(f"<e name={_attr(k)}>{_xml(v)}</e>" for k, v in root.items())
        header.comment = (
            f"<HDcomment><TX>{_xml(root.get('name', 'hilgw recording'))}</TX>"
            f"<common_properties>{lines}</common_properties></HDcomment>"
        )
        address = header.to_blocks(address, blocks)
        history = b.FileHistory()
        history.comment = (
            "<FHcomment><TX>recorded by hilgw</TX><tool_id>hilgw</tool_id>"
            f"<tool_vendor>hilgw</tool_vendor><tool_version>{_xml(root.get('software', ''))}"
            "</tool_version></FHcomment>"
        )
        address = history.to_blocks(address, blocks, texts)
        group = b.DataGroup(record_id_len=1)
        address = group.to_blocks(address, blocks, texts)
        header.first_dg_addr = group.address
        header.file_history_addr = history.address

        layout = self.layout
        specs: list[tuple[int, str, str, list[ChannelSpec], int]] = [
            (SCP_ID, "SCP", "slow channels: a record per SCP row", list(layout.scp), 8),
            (RCP_ID, "RCP", "fast channels: a record per sample", list(layout.rcp), 4),
            (COMMANDS_ID, "commands", "a record when a command changed", list(layout.commands), 8),
        ]
        groups: list[Any] = []
        for record_id, name, comment, channels, width in specs:
            cg = b.ChannelGroup(record_id=record_id, samples_byte_nr=8 + width * len(channels))
            cg.acq_name, cg.comment = name, comment
            address = cg.to_blocks(address, blocks, texts, si_map)
            master = self._channel(b, c, "time", "s", "bench time", 0, 64, c.DATA_TYPE_REAL_INTEL)
            master.channel_type, master.sync_type = c.CHANNEL_TYPE_MASTER, c.SYNC_TYPE_TIME
            chain = [master]
            for k, spec in enumerate(channels):
                cn = self._channel(
                    b,
                    c,
                    spec.name,
                    spec.unit,
                    channel_comment(spec),
                    8 + width * k,
                    8 * width,
                    c.DATA_TYPE_REAL_INTEL,
                )
                cn.lower_limit, cn.upper_limit = float(spec.low), float(spec.high)
                cn.flags |= c.FLAG_CN_LIMIT_RANGE
                cn.conversion = value_texts(spec)
                chain.append(cn)
            address = self._chain(chain, address, blocks, texts, si_map)
            cg.first_ch_addr = master.address
            groups.append(cg)
            self._groups[record_id] = cg
            yield_gil()  # a few ms of block building per group: let the cycle run
        if self.can_log:
            address = self._can_group(b, c, address, blocks, texts, si_map, groups)
        for cg, following in pairwise(groups):
            cg.next_cg_addr = following.address
        group.first_cg_addr = groups[0].address
        self._dt_address = group.data_block_addr = address
        data = bytearray(bytes(ident))
        for block in blocks:
            data += bytes(block)
        if len(data) != address:  # pragma: no cover - a mistake in the addresses above
            raise RuntimeError(f"MDF4 header is {len(data)} bytes, addresses say {address}")
        data += _dt_header(DT_HEADER_BYTES)
        return bytes(data)

    def _can_group(
        self,
        b: Any,
        c: Any,
        address: int,
        blocks: list[Any],
        texts: dict[Any, int],
        si_map: dict[Any, int],
        groups: list[Any],
    ) -> int:
        """The ASAM bus-logging channel group for classical CAN frames."""
        source = b.SourceInformation(source_type=c.SOURCE_BUS, bus_type=c.BUS_TYPE_CAN)
        source.name, source.path, source.comment = "CAN1", "CAN1", "the bench's CAN bus"
        cg = b.ChannelGroup(record_id=CAN_ID, samples_byte_nr=CAN_DTYPE.itemsize - 1)
        cg.acq_name, cg.comment = "CAN1", "CAN frames sent (Dir 1) and received (Dir 0)"
        cg.acq_source = source
        cg.flags = c.FLAG_CG_BUS_EVENT | c.FLAG_CG_PLAIN_BUS_EVENT
        cg.path_separator = ord(".")
        address = cg.to_blocks(address, blocks, texts, si_map)
        master = self._channel(b, c, "time", "s", "bench time", 0, 64, c.DATA_TYPE_REAL_INTEL)
        master.channel_type, master.sync_type = c.CHANNEL_TYPE_MASTER, c.SYNC_TYPE_TIME
        frame = self._channel(
            b, c, "CAN_DataFrame", "", "a CAN data frame", 8, 8 * 18, c.DATA_TYPE_BYTEARRAY
        )
        frame.flags |= c.FLAG_CN_BUS_EVENT
        frame.source = source
        address = self._chain([master, frame], address, blocks, texts, si_map)
        fields = [
            self._channel(b, c, f"CAN_DataFrame.{name}", "", "", offset, bits, data_type)
            for name, offset, bits, data_type in CAN_FIELDS
        ]
        for field in fields:
            field.flags |= c.FLAG_CN_BUS_EVENT
        address = self._chain(fields, address, blocks, texts, si_map)
        frame.component_addr = fields[0].address
        cg.first_ch_addr = master.address
        groups.append(cg)
        self._groups[CAN_ID] = cg
        return address

    @staticmethod
    def _channel(
        b: Any,
        c: Any,
        name: str,
        unit: str,
        comment: str,
        byte_offset: int,
        bit_count: int,
        data_type: int,
    ) -> Any:
        cn = b.Channel(
            channel_type=c.CHANNEL_TYPE_VALUE,
            data_type=data_type,
            byte_offset=byte_offset,
            bit_count=bit_count,
        )
        cn.name, cn.unit, cn.comment = name, unit, comment
        return cn

    @staticmethod
    def _chain(
        channels: list[Any],
        address: int,
        blocks: list[Any],
        texts: dict[Any, int],
        si_map: dict[Any, int],
    ) -> int:
        """Lay out channels one after another and link each to the next."""
        for cn in channels:
            address = cn.to_blocks(address, blocks, texts, {}, si_map)
        for cn, following in pairwise(channels):
            cn.next_ch_addr = following.address
        return address

    # -- the records, per batch --

    def write(self, batch: Batch) -> None:
        """Append the batch's records (the writer fsyncs after it), a piece of at most
        PIECE_SAMPLES RCP samples or PIECE_ROWS SCP rows at a time with the GIL yielded
        in between, so the cycle thread never waits long for it."""
        if batch.rows:
            t, values, _status = batch.scp_rows
            for first in range(0, batch.rows, PIECE_ROWS):
                rows = slice(first, first + PIECE_ROWS)
                self._append(self._records(SCP_ID, self._scp_dtype, t[rows], values[rows]))
                yield_gil()
        if batch.rcp and self.layout.rcp:
            piece: list[RcpBlock] = []
            samples = 0
            for block in batch.rcp:
                piece.append(block)
                samples += block.samples.shape[1]
                if samples >= PIECE_SAMPLES:
                    self._append(self._rcp(piece))
                    yield_gil()
                    piece, samples = [], 0
            if piece:
                self._append(self._rcp(piece))
                yield_gil()
        if batch.frames and self.can_log:
            self._append(self._frames(batch.frames))
        if batch.commands:
            times = np.array([row[0] for row in batch.commands], dtype=np.float64)
            table = np.array([row[1] for row in batch.commands], dtype=np.float64).reshape(
                len(batch.commands), len(self.layout.commands)
            )
            self._append(self._records(COMMANDS_ID, self._cmd_dtype, times, table))

    def _records(
        self,
        record_id: int,
        dtype: np.dtype[Any],
        t: NDArray[np.float64],
        values: NDArray[Any],
    ) -> bytes:
        records = np.empty(len(t), dtype=dtype)
        records["rid"] = record_id
        records["time"] = t
        records["values"] = values
        self.cycles[record_id] += len(t)
        return records.tobytes()

    def _rcp(self, blocks: list[RcpBlock]) -> bytes:
        """A record per sample: each block's times from its first sample's index."""
        rate = self.layout.rcp_rate_hz
        first = np.concatenate(
            [block.first_sample + np.arange(block.samples.shape[1]) for block in blocks]
        )
        samples = np.concatenate([block.samples for block in blocks], axis=1)
        # the blocks' start_s is first_sample / rate: the times continue across blocks
        offset = blocks[0].start_s - blocks[0].first_sample / rate
        return self._records(RCP_ID, self._rcp_dtype, offset + first / rate, samples.T)

    def _frames(self, frames: list[Frame]) -> bytes:
        kept = [f for f in frames if not f.is_error_frame]
        records = np.zeros(len(kept), dtype=CAN_DTYPE)
        if not kept:
            return b""
        records["rid"] = CAN_ID
        records["time"] = [f.t_s for f in kept]
        records["bus"] = BUS_CHANNEL
        records["can_id"] = [f.arbitration_id for f in kept]
        records["ide"] = [f.is_extended_id for f in kept]
        lengths = np.array([len(f.data) for f in kept], dtype=np.uint8)
        records["dlc"] = lengths
        records["length"] = lengths
        payload = b"".join(f.data.ljust(8, b"\0")[:8] for f in kept)
        records["data"] = np.frombuffer(payload, dtype=np.uint8).reshape(len(kept), 8)
        records["dir"] = [f.tx for f in kept]
        records["rtr"] = [f.is_remote_frame for f in kept]
        self.cycles[CAN_ID] += len(kept)
        return records.tobytes()

    def _append(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        self.bytes_written += len(data)

    def sync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        """Finalize in place: cycle counters, the DT's length, the identification."""
        if self._closed:
            return
        self._closed = True
        try:
            for record_id, cg in self._groups.items():
                cg.cycles_nr = self.cycles[record_id]
                os.pwrite(self._fd, bytes(cg), cg.address)
            length = self.bytes_written - self._dt_address
            os.pwrite(self._fd, _dt_header(length), self._dt_address)
            ident = self._identification
            ident.file_identification = b"MDF     "
            ident.unfinalized_standard_flags = 0
            os.fsync(self._fd)  # the data and counters before the file says "finalized"
            os.pwrite(self._fd, bytes(ident), 0)
            os.fsync(self._fd)
        finally:
            os.close(self._fd)


def _dt_header(length: int) -> bytes:
    """A DT block's header: id, reserved, block length (header + data), no links."""
    return b"##DT" + bytes(4) + length.to_bytes(8, "little") + bytes(8)


def _xml(value: object) -> str:
    from xml.sax.saxutils import escape

    return escape(str(value))


def _attr(value: object) -> str:
    from xml.sax.saxutils import quoteattr

    return quoteattr(str(value))
