"""The protocol's plots, drawn from run.csv on A4 pages: the cyclograms with the bands
(paper Figs. 9-10), torque against speed in the test modes (Fig. 11), and the
transients (each step's part before its check starts, or all of a step that is not
judged), as :mod:`hilgw.results.plot` draws ``run.png`` but page by page.

Both renderers put these figures on the page as they are (the PDF) or as PNG (the
HTML). matplotlib is imported inside the functions only, with the Agg backend, and its
own DejaVu fonts, which pdftotext reads back.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING

from hilgw.results.protocol_model import Protocol

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

A4_IN = (8.27, 11.69)
#: transients per page, and at most on the protocol (a long program has dozens)
TRANSIENTS_PER_PAGE = 4
MAX_TRANSIENTS = 12
#: a transient shorter than this is no plot worth a row
MIN_TRANSIENT_S = 0.5


def render_style() -> AbstractContextManager[None]:
    """matplotlib settings of every protocol page: TrueType fonts (42, not Type 3), so a
    PDF reader's search and pdftotext find the words; DejaVu Sans; and no mathtext, since
    a step name or an event with two ``$`` in it is text, not a formula."""
    import matplotlib

    matplotlib.use("Agg")
    return matplotlib.rc_context(
        {"pdf.fonttype": 42, "font.family": "DejaVu Sans", "text.parse_math": False}
    )


def transients(protocol: Protocol) -> list[tuple[str, float, float]]:
    """(step name, from s, to s) of every transient the plots show."""
    found = []
    for window in protocol.windows:
        judged = window.speed_band_rpm is not None or window.torque_band_knm is not None
        stop = window.checked_from_s if judged else window.end_s
        if stop - window.start_s >= MIN_TRANSIENT_S:
            found.append((window.name, window.start_s, stop))
    return found[:MAX_TRANSIENTS]


def figures(protocol: Protocol) -> Iterator[tuple[str, Figure]]:
    """(caption, A4 figure) of every plot page; the caller closes each figure."""
    yield "Cyclogram and torque against speed (paper Figs. 9-11)", cyclogram_page(protocol)
    shown = transients(protocol)
    for first in range(0, len(shown), TRANSIENTS_PER_PAGE):
        yield "Transients", transient_page(protocol, shown[first : first + TRANSIENTS_PER_PAGE])


def _new_figure(rows: int, cols: int = 1) -> tuple[Figure, list[Axes]]:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=A4_IN)
    axes = fig.subplots(rows, cols, squeeze=False)
    fig.subplots_adjust(left=0.11, right=0.95, top=0.9, bottom=0.1, hspace=0.45, wspace=0.3)
    return fig, [ax for row in axes for ax in row]


def cyclogram_page(protocol: Protocol) -> Figure:
    """Speed and torque over time with each mode's band shaded; torque against speed
    with each mode's band as a box."""
    from matplotlib.patches import Rectangle

    columns = protocol.run.columns
    time_s = columns["time_s"]
    long_run = time_s.size > 0 and float(time_s[-1]) > 600.0
    per_unit, unit = (60.0, "min") if long_run else (1.0, "s")
    x = time_s / per_unit
    fig, (ax_speed, ax_torque, ax_map) = _new_figure(3)
    for name, label, style in (
        ("n_fr_rpm", "n_FR (free turbine)", "-"),
        ("n_fr_set_rpm", "speed setpoint", "--"),
    ):
        if name in columns:
            ax_speed.plot(x, columns[name], style, lw=1.0, label=label)
    if "torque_knm" in columns:
        ax_torque.plot(x, columns["torque_knm"], lw=1.0, color="tab:red", label="torque")
    if "torque_knm" in columns and "n_fr_rpm" in columns:
        ax_map.plot(
            columns["n_fr_rpm"], columns["torque_knm"], lw=0.6, color="0.6", label="trajectory"
        )
    boxes: dict[tuple[tuple[float, float], tuple[float, float]], list[str]] = {}
    for window in protocol.windows:
        span = (window.checked_from_s / per_unit, window.end_s / per_unit)
        for ax, band in ((ax_speed, window.speed_band_rpm), (ax_torque, window.torque_band_knm)):
            if band is not None:
                ax.fill_between(span, *band, color="tab:green", alpha=0.18, lw=0)
        if window.speed_band_rpm and window.torque_band_knm:
            box = (window.speed_band_rpm, window.torque_band_knm)
            boxes.setdefault(box, []).append(window.name)
    for ((lo_n, hi_n), (lo_m, hi_m)), names in boxes.items():
        # modes of one band (Table 2's minimum modes) share one box and one label
        ax_map.add_patch(
            Rectangle((lo_n, lo_m), hi_n - lo_n, hi_m - lo_m, fill=False, ec="tab:green")
        )
        ax_map.annotate(", ".join(names), (lo_n, hi_m), fontsize=6, va="bottom")
    ax_speed.set(ylabel="speed, rpm", title="Fig. 9: free-turbine speed over time (bands: green)")
    ax_torque.set(ylabel="torque, kN·m", xlabel=f"time, {unit}", title="Fig. 10: torque over time")
    ax_map.set(
        xlabel="free-turbine speed, rpm",
        ylabel="torque, kN·m",
        title="Fig. 11: torque against speed in the test modes",
    )
    for ax in (ax_speed, ax_torque, ax_map):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    fig.suptitle(f"{protocol.title}: cyclogram", fontsize=11)
    return fig


def transient_page(protocol: Protocol, shown: list[tuple[str, float, float]]) -> Figure:
    """One row per transient: speeds with the setpoint (left), torque (right)."""
    columns = protocol.run.columns
    time_s = columns["time_s"]
    fig, axes = _new_figure(TRANSIENTS_PER_PAGE, 2)
    for k, ax in enumerate(axes):
        if k // 2 >= len(shown):
            ax.set_visible(False)
            continue
        name, start, stop = shown[k // 2]
        inside = (time_s >= start) & (time_s <= stop)
        wanted = ("n_fr_rpm", "n_fr_set_rpm") if k % 2 == 0 else ("torque_knm",)
        for column in wanted:
            if column in columns:
                ax.plot(time_s[inside], columns[column][inside], lw=1.0, label=column)
        ax.set(
            title=f"{name}" if k % 2 == 0 else f"{name}: torque",
            xlabel="time, s",
            ylabel="speed, rpm" if k % 2 == 0 else "torque, kN·m",
        )
        ax.title.set_fontsize(8)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=6)
    fig.suptitle(f"{protocol.title}: transients", fontsize=11)
    return fig
