"""The ICD's claims (:mod:`hilgw.profile.icd`) as Markdown or self-contained HTML (pure:
text in, text out; the PDF is the HTML printed by headless Chromium, see
:func:`chromium_pdf_command`).

Both formats render the same sections from the same blocks, so they say the same: every
number in them is a field of a claim.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path

from hilgw.profile.icd import ChannelRow, Icd

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)

STATE_DIAGRAM = r"""
                 first heartbeat                start 0->1 (stop 0)
   +---------+  ---------------->  +------------+  ---------------->  +---------+
   | waiting |                     | controlled |                     | running |
   +---------+                     +------------+  <----------------  +---------+
                                     ^      |          stop 0->1          |
                     trip_reset 0->1 |      | trip / watchdog (trip)      | trip /
                  (condition clear,  |      v                             | watchdog
                   heartbeat back)  +---------+  <------------------------+ (trip)
                                    | tripped |
                                    +---------+
   operator 'command' (Zenoh op): manual control of the internal controllers (take-over)
""".strip("\n")


@dataclass(frozen=True, slots=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


@dataclass(frozen=True, slots=True)
class Section:
    title: str
    paragraphs: tuple[str, ...] = ()
    tables: tuple[Table, ...] = ()
    preformatted: str = ""
    bullets: tuple[str, ...] = ()


def _num(value: float | None) -> str:
    return "" if value is None else f"{value:g}"


def _ms(value_s: float | None) -> str:
    return "" if value_s is None else f"{value_s * 1e3:g} ms"


def _hex(value: int | None) -> str:
    return "" if value is None else f"0x{value:03X}"


def _buses(row: ChannelRow) -> str:
    parts = []
    if row.can_frame is not None:
        parts.append(f"CAN {row.can_frame} ({_hex(row.can_id)})")
    if row.modbus is not None:
        parts.append(f"Modbus {row.modbus}")
    if row.zenoh_key is not None:
        parts.append(f"Zenoh {row.zenoh_key}")
    return "; ".join(parts)


def _values(row: ChannelRow) -> str:
    """An enumerated channel's value table, "0 none, 1 ft_overspeed, ..."."""
    return ", ".join(f"{code} {name}" for code, name in row.values)


def _state_channels(icd: Icd) -> tuple[Table, ...]:
    """The status channels that carry the bench state, the start sequence's state and the
    trip cause to every fieldbus, with their values (empty without such channels)."""
    if not icd.state_channels:
        return ()
    return (
        Table(
            ("status channel", "values", "carried on", "OPC UA node"),
            tuple(
                (r.name, _values(r), _buses(r), r.opcua_node_id or "") for r in icd.state_channels
            ),
        ),
    )


def _modbus_resolution(row: ChannelRow) -> str:
    if row.modbus_resolution is None:
        return ""
    return "float32" if row.modbus_resolution == 0.0 else f"{row.modbus_resolution:g}"


def sections(icd: Icd) -> list[Section]:
    """The document, section by section."""
    out = [
        Section(
            "Scope",
            (
                f"Interface control document of bench {icd.bench_id} ({icd.bench_name}): "
                f"what a controller ({icd.controller} in the DBC) exchanges with the gateway "
                f"({icd.gateway}). Generated from the device profile, like the DBC, the "
                "Modbus register map and the Zenoh keys; every statement is checked against "
                "the running bench by the test suite (tests/test_icd.py).",
            ),
        )
    ]
    out.append(
        Section(
            "Channels",
            (
                "Every command and measurement: unit, range, resolution (CAN: the value of "
                "one code; Modbus: the register's scale, or float32 for the reading as is), "
                "rate, latency and the fieldbuses that carry it. Latency of a measurement on "
                "CAN: one frame period (the newest sample, taken at the start of a cycle from "
                "the plant state of that cycle's step, is at most one period minus one "
                "cycle old when its frame is sent). A command acts at the next cycle "
                "boundary after its frame arrives.",
            ),
            (
                Table(
                    (
                        "channel",
                        "group",
                        "direction",
                        "unit",
                        "range",
                        "CAN resolution",
                        "Modbus resolution",
                        "rate",
                        "latency",
                        "fieldbuses",
                        "OPC UA node",
                    ),
                    tuple(
                        (
                            r.name,
                            r.group,
                            r.direction,
                            r.unit,
                            f"{r.low:g} .. {r.high:g}",
                            _num(r.can_resolution) if r.can_frame else "",
                            _modbus_resolution(r),
                            f"{r.rate_hz:g} Hz",
                            _ms(r.latency_s),
                            _buses(r),
                            r.opcua_node_id or "",
                        )
                        for r in icd.channels
                    ),
                ),
            ),
        )
    )
    out.append(
        Section(
            "State machine",
            (
                "The states a controller drives, and the rules of every transition. The "
                "bench state, the start sequence's state and the first-out trip are status "
                "channels: every fieldbus carries their codes, named by the value tables "
                "below (the DBC's VAL_ tables, the Modbus map's values column).",
            ),
            (
                Table(("state", "meaning"), icd.states),
                *_state_channels(icd),
                Table(
                    ("from", "event", "to", "rule"),
                    tuple((t.source, t.event, t.target, t.rule) for t in icd.transitions),
                ),
            ),
            preformatted=STATE_DIAGRAM,
        )
    )
    w = icd.watchdog
    if w is not None:
        out.append(
            Section(
                "Heartbeat and watchdog",
                (),
                (
                    Table(
                        ("item", "value"),
                        (
                            ("heartbeat command", f"{w.heartbeat} (CAN {w.can_frame})"),
                            ("beat", w.beat_rule),
                            ("timeout", f"{w.timeout_s:g} s"),
                            ("reaction", f"{w.reaction}: {w.reaction_text}"),
                            ("sets", f"{w.sets_channel} = 1 (latched)"),
                            (
                                "sets protection_tripped",
                                "yes" if w.sets_protection_tripped else "no",
                            ),
                            ("time base", w.time_base),
                            ("cleared by", w.clear_rule),
                        ),
                    ),
                ),
            )
        )
    c, k = icd.crc, icd.counter
    out.append(
        Section(
            "E2E protection of command frames",
            (
                "Checked in this order; the first failure rejects the frame whole (nothing "
                "of it applies) and is counted as rejected_<reason>.",
            ),
            (
                Table(
                    ("CRC", "value"),
                    (
                        ("algorithm", c.name),
                        ("width", f"{c.width_bits} bit"),
                        ("poly", f"0x{c.poly:02X}"),
                        ("init", f"0x{c.init:02X}"),
                        ("xorout", f"0x{c.xorout:02X}"),
                        ("reflected in/out", "yes" if c.reflected else "no"),
                        ("covers", f"bytes {c.bytes_covered[0]}-{c.bytes_covered[1]}"),
                        ("in", f"byte {c.crc_byte}"),
                        ("CAN ID included", "yes" if c.can_id_included else "no"),
                        ('check value (CRC of "123456789")', f"0x{c.check_value:02X}"),
                        ("frames", ", ".join(c.frames) if c.enabled else "none (disabled)"),
                    ),
                ),
                Table(
                    ("rolling counter", "value"),
                    (
                        ("width", f"{k.width_bits} bit (bits {k.start_bit}-{k.start_bit + 3})"),
                        ("values", f"0 .. {k.modulus - 1}, +1 per frame, wrapping"),
                        ("largest step accepted", str(k.max_step)),
                        (
                            "resynchronisation",
                            f"after {k.silence_resync_cycles} command cycles "
                            f"({k.silence_resync_s * 1e3:g} ms) of silence",
                        ),
                        ("rule", k.rule),
                    ),
                ),
                Table(("rejection", "when"), icd.rejections),
            ),
        )
    )
    s = icd.lockstep
    out.append(
        Section(
            "Lockstep protocol",
            (),
            (
                Table(
                    ("frame", "ID", "DLC", "content"),
                    (
                        (
                            "SYNC (controller -> gateway)",
                            _hex(s.sync_id),
                            str(s.sync_dlc),
                            s.sync_field,
                        ),
                        (
                            "SYNC_DONE (gateway -> controller)",
                            _hex(s.done_id),
                            str(s.done_dlc),
                            f"sync_done_cycles uint{s.done_cycles_bits} LE bytes 0-1; "
                            f"sync_done_cycle uint{s.done_cycle_bits} LE bytes 2-5 "
                            f"(modulo {s.cycle_modulus})",
                        ),
                    ),
                ),
            ),
            bullets=s.rules,
        )
    )
    t = icd.timing
    out.append(
        Section(
            "Timing",
            (
                f"Runtime cycle {t.cycle_s * 1e3:g} ms. Every gateway frame goes out on its "
                "own grid, stagger + k x period (bench time); frames of one period are "
                "spread over its cycles by the stagger. The controller sends its command "
                f"frames at their period. Bus load {t.bus_load:.1%}.",
                f"Deadline miss: {t.deadline_miss}.",
            ),
            (
                Table(("time mode", "clock"), t.time_modes),
                Table(
                    ("frame", "ID", "direction", "period", "stagger"),
                    tuple(
                        (
                            f.name,
                            _hex(f.frame_id),
                            "gateway -> controller"
                            if f.direction == "tx"
                            else "controller -> gateway",
                            _ms(f.period_s),
                            _ms(f.stagger_s) if f.direction == "tx" else "",
                        )
                        for f in t.frames
                    ),
                ),
            ),
        )
    )
    out.append(
        Section(
            "Protection trips",
            (
                "The trips a controller can cause (by its commands or by not stopping an "
                "excursion), their reaction and how each is cleared. Every trip reacts the "
                f"same: {icd.trips[0].reaction}."
                if icd.trips
                else "No trips.",
            ),
            (
                Table(
                    ("trip", "trip_cause", "condition", "cleared by", "description"),
                    tuple(
                        (
                            r.name,
                            "" if r.cause_code is None else str(r.cause_code),
                            r.condition,
                            r.clear_rule,
                            r.description,
                        )
                        for r in icd.trips
                    ),
                ),
            ),
        )
    )
    out.append(_opcua_section(icd))
    return out


def _opcua_section(icd: Icd) -> Section:
    """Where each channel and command sits in the OPC UA server's address space."""
    return Section(
        "OPC UA",
        (
            f"Server {icd.opcua_url}, namespace {icd.opcua_namespace} (index "
            f"{icd.opcua_namespace_index} on the server): string node ids; browse paths are "
            "browse names under Objects, all in that namespace. Measurements are read "
            "(SCP: Double, discrete: Boolean, RCP: the latest block as a Float array), "
            "commands written by trusted clients; the status record sits under Status.",
        ),
        (
            Table(
                ("channel", "node id", "browse path"),
                tuple(
                    (r.name, r.opcua_node_id or "", r.opcua_browse_path or "") for r in icd.channels
                ),
            ),
            Table(("method", "node id", "does"), icd.opcua_methods),
        ),
    )


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _md_table(table: Table) -> list[str]:
    lines = [
        "| " + " | ".join(table.header) + " |",
        "|" + "|".join("---" for _ in table.header) + "|",
    ]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in table.rows]
    return lines


def render_markdown(icd: Icd) -> str:
    """The ICD as Markdown."""
    lines = [f"# {icd.bench_name} ({icd.bench_id}): interface control document", ""]
    for section in sections(icd):
        lines += [f"## {section.title}", ""]
        for paragraph in section.paragraphs:
            lines += [paragraph, ""]
        if section.preformatted:
            lines += ["```text", section.preformatted, "```", ""]
        for table in section.tables:
            lines += [*_md_table(table), ""]
        if section.bullets:
            lines += [f"- {b}" for b in section.bullets] + [""]
    return "\n".join(lines).rstrip() + "\n"


CSS = """
body { font-family: "DejaVu Sans", Arial, sans-serif; font-size: 10pt; margin: 2em; }
h1 { font-size: 16pt; } h2 { font-size: 13pt; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.6em 0; width: 100%; }
th, td { border: 1px solid #999; padding: 2px 5px; text-align: left; vertical-align: top; }
th { background: #eee; }
pre { font-size: 8.5pt; background: #f6f6f6; padding: 0.6em; }
@media print {
  body { margin: 0; font-size: 8pt; }
  @page { size: A4 landscape; margin: 12mm; }
  h2 { page-break-after: avoid; }
  tr { page-break-inside: avoid; }
  thead { display: table-header-group; }
}
"""


def _html_table(table: Table) -> list[str]:
    esc = html.escape
    out = ["<table>", "<thead><tr>" + "".join(f"<th>{esc(h)}</th>" for h in table.header)]
    out.append("</tr></thead><tbody>")
    for row in table.rows:
        out.append("<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>")
    out.append("</tbody></table>")
    return out


def render_html(icd: Icd) -> str:
    """The ICD as one self-contained HTML page (inline CSS, print rules for the PDF)."""
    esc = html.escape
    title = f"{icd.bench_name} ({icd.bench_id}): interface control document"
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{esc(title)}</title>",
        f"<style>{CSS}</style>",
        "</head><body>",
        f"<h1>{esc(title)}</h1>",
    ]
    for section in sections(icd):
        out.append(f"<h2>{esc(section.title)}</h2>")
        out += [f"<p>{esc(p)}</p>" for p in section.paragraphs]
        if section.preformatted:
            out.append(f"<pre>{esc(section.preformatted)}</pre>")
        for table in section.tables:
            out += _html_table(table)
        if section.bullets:
            out.append("<ul>" + "".join(f"<li>{esc(b)}</li>" for b in section.bullets) + "</ul>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def chromium_pdf_command(html_file: Path, pdf_file: Path, chromium: str = CHROMIUM) -> list[str]:
    """The command line that prints ``html_file`` to ``pdf_file`` with headless Chromium."""
    return [
        chromium,
        *CHROMIUM_FLAGS,
        "--no-pdf-header-footer",
        f"--print-to-pdf={pdf_file}",
        html_file.resolve().as_uri(),
    ]


def format_for(suffix: str) -> str | None:
    """The ICD format of an output file's suffix (md, html, pdf), None for others."""
    return {".md": "md", ".html": "html", ".htm": "html", ".pdf": "pdf"}.get(suffix.lower())
