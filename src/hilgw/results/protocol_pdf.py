"""The protocol as a PDF: A4 pages drawn with matplotlib's PDF backend (PdfPages).

Text is laid out line by line on A4 figures: headings and the header in DejaVu Sans,
tables in DejaVu Sans Mono (a fixed advance, so a column's width in characters is its
width on paper, and long cells wrap inside their column). Fonts are embedded as TrueType
(``pdf.fonttype 42``), so pdftotext and a reader's search find every word. A table that
does not fit continues on the next page under its repeated column heads.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

from hilgw.results.protocol_figures import A4_IN, figures, render_style
from hilgw.results.protocol_model import Protocol, Table

if TYPE_CHECKING:
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

MARGIN_IN = 0.6
TABLE_PT = 7.0
#: DejaVu Sans Mono advances 0.602 em per character
CHAR_IN = 0.602 * TABLE_PT / 72.0
LINE_IN = 1.3 * TABLE_PT / 72.0
TEXT_WIDTH_IN = A4_IN[0] - 2 * MARGIN_IN
TABLE_CHARS = int(TEXT_WIDTH_IN / CHAR_IN)
#: room a signature line needs below its label
SIGNATURE_ROW_IN = 0.55


class PageWriter:
    """Writes text downwards on A4 pages, starting a new page when one is full."""

    def __init__(self, pdf: PdfPages, footer: str) -> None:
        self.pdf = pdf
        self.footer = footer
        self.page = 0
        self.fig: Figure | None = None
        self.y_in = 0.0

    def _xy(self, x_in: float, y_in: float) -> tuple[float, float]:
        return x_in / A4_IN[0], 1.0 - y_in / A4_IN[1]

    def new_page(self) -> None:
        from matplotlib.figure import Figure

        self.finish_page()
        self.fig = Figure(figsize=A4_IN)
        self.y_in = MARGIN_IN

    def finish_page(self) -> None:
        if self.fig is not None:
            self.save(self.fig)
            self.fig = None

    def save(self, fig: Figure) -> None:
        """Add ``fig`` as the next page, with the footer and the page number."""
        self.page += 1
        fig.text(*self._xy(MARGIN_IN, A4_IN[1] - 0.35), self.footer, fontsize=7, color="0.35")
        fig.text(
            *self._xy(A4_IN[0] - MARGIN_IN, A4_IN[1] - 0.35),
            f"page {self.page}",
            fontsize=7,
            color="0.35",
            ha="right",
        )
        self.pdf.savefig(fig)  # type: ignore[no-untyped-call]

    def room(self, height_in: float) -> None:
        """Start a new page unless ``height_in`` more fits on this one."""
        if self.fig is None or self.y_in + height_in > A4_IN[1] - MARGIN_IN - 0.3:
            self.new_page()

    def text(
        self,
        x_in: float,
        text: str,
        *,
        size: float = 9.0,
        weight: str = "normal",
        family: str = "DejaVu Sans",
        style: str = "normal",
        color: str = "black",
    ) -> None:
        """``text`` with its top-left corner at ``x_in`` and the cursor."""
        assert self.fig is not None
        self.fig.text(
            *self._xy(x_in, self.y_in),
            text,
            fontsize=size,
            va="top",
            weight=weight,
            family=family,
            style=style,
            color=color,
        )

    def rule(self, width: float = 0.5) -> None:
        assert self.fig is not None
        x0, y = self._xy(MARGIN_IN, self.y_in)
        x1, _ = self._xy(A4_IN[0] - MARGIN_IN, self.y_in)
        self.fig.add_artist(_line(x0, x1, y, width))

    def heading(self, text: str, size: float = 11.0) -> None:
        self.room(0.8)
        self.y_in += 0.12
        self.text(MARGIN_IN, text, size=size, weight="bold")
        self.y_in += size / 72.0 * 1.5


def _line(x0: float, x1: float, y: float, width: float) -> Line2D:
    from matplotlib.lines import Line2D

    return Line2D([x0, x1], [y, y], lw=width, color="0.3")


def column_widths(table: Table, total: int = TABLE_CHARS) -> list[int]:
    """Characters per column: each its longest cell, the widest cut until all fit."""
    gap = 2
    cells = [table.columns, *table.rows]
    widths = [max(len(row[k]) for row in cells) for k in range(len(table.columns))]
    floor = [max(6, len(head.split()[0]) if head else 6) for head in table.columns]
    while sum(widths) + gap * (len(widths) - 1) > total:
        k = max(range(len(widths)), key=lambda i: widths[i] - floor[i])
        if widths[k] <= floor[k]:
            break
        widths[k] -= 1
    return widths


def _wrapped(row: tuple[str, ...], widths: list[int]) -> list[list[str]]:
    return [textwrap.wrap(cell, width) or [""] for cell, width in zip(row, widths, strict=True)]


def write_table(page: PageWriter, table: Table) -> None:
    """The table under its title; column heads repeat on each page it spans."""
    widths = column_widths(table)
    starts = [MARGIN_IN + CHAR_IN * (sum(widths[:k]) + 2 * k) for k in range(len(widths))]

    def heads() -> None:
        page.rule(0.8)
        page.y_in += 0.04
        for x, lines in zip(starts, _wrapped(table.columns, widths), strict=True):
            for i, line in enumerate(lines):
                page.y_in += i * LINE_IN
                page.text(x, line, size=TABLE_PT, family="DejaVu Sans Mono", weight="bold")
                page.y_in -= i * LINE_IN
        page.y_in += LINE_IN * max(len(c) for c in _wrapped(table.columns, widths)) + 0.03
        page.rule(0.5)
        page.y_in += 0.04

    page.heading(table.title, 10.0)
    heads()
    for row in table.rows:
        cells = _wrapped(row, widths)
        height = LINE_IN * max(len(c) for c in cells) + 0.04
        if page.y_in + height > A4_IN[1] - MARGIN_IN - 0.3:
            page.new_page()
            page.heading(f"{table.title} (continued)", 10.0)
            heads()
        for x, lines in zip(starts, cells, strict=True):
            for i, line in enumerate(lines):
                page.y_in += i * LINE_IN
                weight = "bold" if line == "FAIL" else "normal"
                page.text(x, line, size=TABLE_PT, family="DejaVu Sans Mono", weight=weight)
                page.y_in -= i * LINE_IN
        page.y_in += height
    page.rule(0.8)
    page.y_in += 0.06
    if table.note:
        for line in textwrap.wrap(table.note, TABLE_CHARS):
            page.room(LINE_IN)
            page.text(MARGIN_IN, line, size=TABLE_PT - 0.5, style="italic", color="0.25")
            page.y_in += LINE_IN
    page.y_in += 0.1


def write_header(page: PageWriter, protocol: Protocol) -> None:
    page.new_page()
    page.text(MARGIN_IN, protocol.title, size=15, weight="bold")
    page.y_in += 0.4
    page.text(MARGIN_IN, f"Result: {protocol.verdict}", size=12, weight="bold")
    page.y_in += 0.3
    page.rule(0.8)
    page.y_in += 0.08
    key_in = 1.45
    wrap = int((TEXT_WIDTH_IN - key_in) / (0.55 * 9 / 72))
    for key, value in protocol.header:
        lines = textwrap.wrap(value, wrap) or [""]
        page.room(len(lines) * 0.19)
        page.text(MARGIN_IN, key, size=9, weight="bold")
        for line in lines:
            page.text(MARGIN_IN + key_in, line, size=9)
            page.y_in += 0.19
    page.text(MARGIN_IN, "Protocol issued", size=9, weight="bold")
    page.text(MARGIN_IN + key_in, f"{protocol.issued:%Y-%m-%d %H:%M} UTC", size=9)
    page.y_in += 0.25
    page.rule(0.8)
    page.y_in += 0.1


def write_signatures(page: PageWriter, protocol: Protocol) -> None:
    """Tested by / checked by / approved by, each with name, date and signature lines."""
    page.room(0.6 + SIGNATURE_ROW_IN * len(protocol.signatures))
    page.heading("Signatures", 11.0)
    columns = ((MARGIN_IN, "Role"), (1.9, "Name"), (4.1, "Date"), (5.5, "Signature"))
    for x, head in columns:
        page.text(x, head, size=9, weight="bold")
    page.y_in += 0.2
    assert page.fig is not None
    for k, role in enumerate(protocol.signatures):
        page.y_in += SIGNATURE_ROW_IN - 0.2
        page.text(MARGIN_IN, role, size=9)
        if k == 0 and protocol.header_value("Operator") not in ("", "not given"):
            page.text(1.9, protocol.header_value("Operator"), size=9)
        for x0, x1 in ((1.9, 3.9), (4.1, 5.3), (5.5, A4_IN[0] - MARGIN_IN)):
            a, y = page._xy(x0, page.y_in + 0.17)
            b, _ = page._xy(x1, page.y_in + 0.17)
            page.fig.add_artist(_line(a, b, y, 0.6))
        page.y_in += 0.2


def write_pdf(protocol: Protocol, path: Path) -> None:
    """Render ``protocol`` to ``path`` as an A4 PDF."""
    from matplotlib.backends.backend_pdf import PdfPages

    footer = f"hilgw test protocol · {protocol.title.removeprefix('Test protocol: ')}"
    with render_style(), PdfPages(path, metadata={"Title": protocol.title}) as pdf:
        page = PageWriter(pdf, footer)
        write_header(page, protocol)
        for table in protocol.tables:
            write_table(page, table)
        write_signatures(page, protocol)
        page.finish_page()
        for _, fig in figures(protocol):
            page.save(fig)
