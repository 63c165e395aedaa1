"""The protocol as one self-contained HTML file: the same model as the PDF, the plots
embedded as PNG ``data:`` URIs, and print CSS for A4 (a browser's "print to PDF" gives
the form on paper). Every text from the run is escaped: a step name is data, not markup.
"""

from __future__ import annotations

import base64
import io
from html import escape
from pathlib import Path
from typing import TYPE_CHECKING

from hilgw.results.protocol_figures import figures, render_style
from hilgw.results.protocol_model import Protocol, Table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: resolution of the embedded plots: sharp on paper, ~150 kB a page
PLOT_DPI = 110

CSS = """
@page { size: A4; margin: 15mm 14mm 18mm 14mm; }
body { font-family: "DejaVu Sans", sans-serif; font-size: 10pt; color: #111; max-width: 182mm;
       margin: 1em auto; }
h1 { font-size: 16pt; margin: 0 0 .2em; } h2 { font-size: 11pt; margin: 1.2em 0 .3em; }
.verdict { font-size: 12pt; font-weight: bold; }
table { border-collapse: collapse; width: 100%; font-size: 8pt; }
th, td { text-align: left; vertical-align: top; padding: 2px 6px 2px 0; }
table.data th { border-top: 1.5px solid #333; border-bottom: 1px solid #333; }
table.data { border-bottom: 1.5px solid #333; }
table.data thead { display: table-header-group; }
table.data tr { break-inside: avoid; }
table.header th { width: 30mm; }
td.FAIL { font-weight: bold; color: #a00; }
p.note { font-style: italic; font-size: 7.5pt; color: #444; margin: .2em 0 0; }
table.signatures td { height: 14mm; vertical-align: bottom; }
table.signatures td.line { border-bottom: 1px solid #333; width: 30%; }
figure { margin: 0; break-before: page; }
figure img { width: 100%; }
@media print { body { margin: 0; max-width: none; } }
"""


def table_html(table: Table) -> str:
    heads = "".join(f"<th>{escape(head)}</th>" for head in table.columns)
    rows = "".join(
        "<tr>"
        + "".join(
            f'<td class="{escape(cell)}">{escape(cell)}</td>'
            if cell == "FAIL"
            else f"<td>{escape(cell)}</td>"
            for cell in row
        )
        + "</tr>"
        for row in table.rows
    )
    note = f'<p class="note">{escape(table.note)}</p>' if table.note else ""
    return (
        f"<h2>{escape(table.title)}</h2>"
        f'<table class="data"><thead><tr>{heads}</tr></thead><tbody>{rows}</tbody></table>{note}'
    )


def signatures_html(protocol: Protocol) -> str:
    operator = protocol.header_value("Operator")
    rows = "".join(
        f"<tr><td>{escape(role)}</td>"
        f'<td class="line">{escape(operator) if k == 0 and operator != "not given" else ""}</td>'
        f'<td class="line"></td><td class="line"></td></tr>'
        for k, role in enumerate(protocol.signatures)
    )
    return (
        '<h2>Signatures</h2><table class="signatures"><thead><tr><th>Role</th><th>Name</th>'
        f"<th>Date</th><th>Signature</th></tr></thead><tbody>{rows}</tbody></table>"
    )


def protocol_html(protocol: Protocol) -> str:
    """The whole document as text."""
    header = "".join(
        f"<tr><th>{escape(key)}</th><td>{escape(value)}</td></tr>" for key, value in protocol.header
    )
    header += f"<tr><th>Protocol issued</th><td>{protocol.issued:%Y-%m-%d %H:%M} UTC</td></tr>"
    parts = [
        f"<h1>{escape(protocol.title)}</h1>",
        f'<p class="verdict">Result: {escape(protocol.verdict)}</p>',
        f'<table class="header">{header}</table>',
        *(table_html(table) for table in protocol.tables),
        signatures_html(protocol),
    ]
    with render_style():
        plots = [(caption, _png(fig)) for caption, fig in figures(protocol)]
    for caption, data in plots:
        parts.append(
            f'<figure><img alt="{escape(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{escape(caption)}</figcaption></figure>"
        )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{escape(protocol.title)}</title><style>{CSS}</style></head><body>"
        + "\n".join(parts)
        + "</body></html>\n"
    )


def _png(fig: Figure) -> str:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=PLOT_DPI)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def write_html(protocol: Protocol, path: Path) -> None:
    """Render ``protocol`` to ``path`` as one HTML file."""
    path.write_text(protocol_html(protocol), encoding="utf-8")
