"""Drawing of the bench for the mnemonic diagram: SVG primitives and the engine.

Everything here is plain geometry in the drawing's own frame (the shaft centre line at
``SHAFT_Y``); :mod:`hilgw.ui.mnemonic` places the drawing on the canvas, puts the channel
panels around it and joins each panel to its sensor location (an :class:`Anchor`). The
engine ends at ``DEVICE_X``, where the loading device's drawing
(:mod:`hilgw.ui.mnemonic_devices`, one function per device kind) takes over.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal
from xml.sax.saxutils import escape, quoteattr

from hilgw.channels.registry import ChannelRegistry

Band = Literal["top", "bottom", "side"]  # side: the right column (system-wide, no leader)
AttrValue = str | float | int
SHAFT_Y = 150.0
DRAWING_HEIGHT = 345.0  # the drawing's extent below y = 0 (water pipes included)
DEVICE_X = 700.0  # where the output shaft meets the loading device
DRAWING_WIDTH = 1000.0

STROKE = "#333333"
METAL = "#d9dee3"
WATER = "#7fb3e0"
FUEL = "#b8860b"


def num(value: float) -> str:
    """A coordinate or range bound as short, exact-enough text (no exponent for 2**32)."""
    return format(value, ".12g")


def tag(name: str, attrs: Mapping[str, AttrValue], content: str | None = None) -> str:
    """One element; attribute values are quoted with ``quoteattr`` (so escaped)."""
    parts = "".join(
        f" {key}={quoteattr(num(v) if isinstance(v, (int, float)) else v)}"
        for key, v in attrs.items()
    )
    return f"<{name}{parts}/>" if content is None else f"<{name}{parts}>{content}</{name}>"


def label(
    x: float, y: float, text: str, css: str = "label", size: float = 11.0, **extra: str
) -> str:
    """A static text (component names); ``extra`` adds e.g. ``text-anchor``."""
    attrs: dict[str, AttrValue] = {"x": x, "y": y, "class": css, "font-size": size}
    attrs.update({"fill": STROKE, "font-family": "sans-serif"})
    attrs.update({key.replace("_", "-"): value for key, value in extra.items()})
    return tag("text", attrs, escape(text))


def polygon(points: list[tuple[float, float]], css: str, fill: str, **extra: str) -> str:
    """A closed outline (compressor, turbines, valve halves)."""
    coords = " ".join(f"{num(x)},{num(y)}" for x, y in points)
    attrs: dict[str, AttrValue] = {"points": coords, "class": css}
    if fill:  # none: inherited, so a class on the group (open/closed) colours it
        attrs["fill"] = fill
    attrs.update({"stroke": STROKE, "stroke-width": 1.5})
    attrs.update({key.replace("_", "-"): value for key, value in extra.items()})
    return tag("polygon", attrs)


def line_path(d: str, css: str, stroke: str, width_px: float = 3.0) -> str:
    """A pipe, wire or shaft as an open path."""
    attrs: dict[str, AttrValue] = {"d": d, "class": css, "fill": "none"}
    attrs.update({"stroke": stroke, "stroke-width": width_px})
    return tag("path", attrs)


def box(x: float, y: float, w: float, h: float, css: str, fill: str, **extra: str) -> str:
    """A rounded rectangle (combustor, brake casing, exciter)."""
    attrs: dict[str, AttrValue] = {"x": x, "y": y, "width": w, "height": h, "rx": 6}
    attrs.update({"class": css, "fill": fill, "stroke": STROKE, "stroke-width": 1.5})
    attrs.update({key.replace("_", "-"): value for key, value in extra.items()})
    return tag("rect", attrs)


@dataclass(frozen=True, slots=True)
class Anchor:
    """A sensor location on the drawing and which band its channel panel goes to."""

    x: float
    y: float
    band: Band


@dataclass(slots=True)
class Drawing:
    """SVG fragments in the drawing frame and the sensor locations they offer."""

    parts: list[str] = field(default_factory=list)
    anchors: dict[str, Anchor] = field(default_factory=dict)


def position_channel(registry: ChannelRegistry, quantity: str, analog_only: bool = False) -> str:
    """The channel that reports an actuator's position (analog first), or "" if none."""
    for group in ("scp",) if analog_only else ("scp", "discrete"):
        for spec in registry.group(group):  # type: ignore[arg-type]
            if spec.quantity == quantity:
                return spec.name
    return ""


def actuator(name: str, channel: str, content: str) -> str:
    """A group the front end finds by ``data-actuator`` (and its position channel); its
    default fill is a presentation attribute, so the ``open``/``closed`` CSS classes win."""
    attrs: dict[str, AttrValue] = {"class": "actuator", "data-actuator": name, "fill": "#ffffff"}
    if channel:
        attrs["data-channel"] = channel
    return tag("g", attrs, content)


def valve(x: float, y: float, vertical: bool = False, size: float = 10.0) -> str:
    """A gate-valve symbol: two triangles meeting at (x, y)."""
    s = size
    if vertical:
        a = [(x - s, y - s), (x + s, y - s), (x, y)]
        b = [(x - s, y + s), (x + s, y + s), (x, y)]
    else:
        a = [(x - s, y - s), (x - s, y + s), (x, y)]
        b = [(x + s, y - s), (x + s, y + s), (x, y)]
    return polygon(a, "valve-body", "") + polygon(b, "valve-body", "")


def draw_engine(registry: ChannelRegistry) -> Drawing:
    """Intake, gas generator (compressor, combustor, turbine on one shaft), free turbine on
    its own shaft, exhaust, the fuel line with its shut-off and metering valves, and the
    output shaft up to the loading device."""
    d = Drawing()
    y = SHAFT_Y
    p = d.parts
    p.append(line_path(f"M80,{num(y)} H370", "shaft shaft-gg", "#555555", 7.0))
    p.append(line_path(f"M410,{num(y)} H{num(DEVICE_X)}", "shaft shaft-ft", "#555555", 7.0))
    p.append(polygon([(15, 75), (75, 85), (75, 215), (15, 225)], "intake", "#f4f6f8"))
    p.append(label(45, 70, "air", text_anchor="middle"))
    p.append(
        polygon([(80, 70), (200, 110), (200, 190), (80, 230)], "component", METAL, id="compressor")
    )
    p.append(label(140, 245, "compressor", text_anchor="middle"))
    p.append(line_path("M200,185 L230,205 M290,205 L315,185", "gas-path", "#c0504d", 4.0))
    p.append(box(215, 198, 80, 46, "component", "#f6d5bd", id="combustor"))
    p.append(label(255, 225, "combustor", size=10, text_anchor="middle"))
    p.append(
        polygon(
            [(310, 110), (370, 88), (370, 212), (310, 190)], "component", METAL, id="gg-turbine"
        )
    )
    p.append(label(340, 80, "GG turbine", size=10, text_anchor="middle"))
    p.append(label(255, 140, "n_T", size=10, text_anchor="middle"))
    p.append(polygon([(370, 88), (410, 78), (410, 222), (370, 212)], "duct", "#efe3d6"))
    p.append(
        polygon(
            [(410, 78), (490, 58), (490, 242), (410, 222)],
            "component",
            "#cfd8e6",
            id="free-turbine",
        )
    )
    p.append(label(450, 260, "free turbine", text_anchor="middle"))
    p.append(
        polygon(
            [(490, 60), (490, 120), (550, 95), (565, 5), (510, 5)],
            "exhaust",
            "#e8e0d8",
            id="exhaust",
        )
    )
    p.append(label(530, 60, "exhaust", size=10, text_anchor="middle"))
    p.append(box(600, y - 14, 14, 28, "coupling", "#bbbbbb", id="coupling"))
    p.append(label(640, y - 12, "output shaft", size=10, text_anchor="middle"))
    fy = 300.0
    p.append(line_path(f"M20,{num(fy)} H255 V244", "pipe fuel", FUEL, 3.0))
    p.append(label(20, fy - 8, "fuel", size=10))
    shutoff = valve(95, fy) + label(95, fy + 22, "shut-off", size=9, text_anchor="middle")
    p.append(actuator("fuel_shutoff", position_channel(registry, "fuel_shutoff_open"), shutoff))
    metering = valve(175, fy) + line_path(f"M175,{num(fy)} V{num(fy - 20)}", "stem", STROKE, 2)
    metering += box(163, fy - 32, 24, 12, "valve-drive", "#ffffff")
    metering += label(175, fy + 22, "A_DI", size=9, text_anchor="middle")
    p.append(actuator("metering_valve", position_channel(registry, "a_di_deg"), metering))
    d.anchors.update(
        ambient=Anchor(30, 78, "top"),
        compressor_outlet=Anchor(195, 110, "top"),
        gg_shaft=Anchor(255, y - 4, "top"),
        ft_inlet=Anchor(390, 84, "top"),
        exhaust=Anchor(537, 5, "top"),
        output_shaft=Anchor(640, y - 4, "top"),
        fuel_line=Anchor(40, fy, "bottom"),
        fuel_shutoff=Anchor(95, fy + 10, "bottom"),
        metering_valve=Anchor(175, fy + 10, "bottom"),
        combustor=Anchor(295, 225, "bottom"),
        oil=Anchor(390, 217, "side"),
        ft_shaft=Anchor(470, 237, "bottom"),
    )
    return d
