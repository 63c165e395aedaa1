"""Drawing of the bench for the mnemonic diagram: SVG primitives, the engine, the devices.

Everything here is plain geometry in the drawing's own frame (the shaft centre line at
``SHAFT_Y``); :mod:`hilgw.ui.mnemonic` places the drawing on the canvas, puts the channel
panels around it and joins each panel to its sensor location (an :class:`Anchor`). The
loading device is drawn by the function :data:`DEVICE_DRAWERS` holds for its kind, so a
new device kind is one more entry there, not another branch elsewhere.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal
from xml.sax.saxutils import escape, quoteattr

from hilgw.channels.registry import ChannelRegistry
from hilgw.profile.schema import Profile

Band = Literal["top", "bottom", "side"]  # side: the right column (system-wide, no leader)
AttrValue = str | float | int
SHAFT_Y = 150.0
DRAWING_HEIGHT = 345.0  # the drawing's extent below y = 0 (water pipes included)
DEVICE_X = 700.0  # where the output shaft meets the loading device
DRAWING_WIDTH = 1000.0
MAX_SECTIONS_DRAWN = 24  # a larger resistor star is drawn as 24 sections and labelled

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


def draw_hydraulic_brake(profile: Profile, registry: ChannelRegistry) -> Drawing:
    """Water brake with its fill, inlet/outlet valves, hydroaccumulator and water supply."""
    d = Drawing()
    x0, p = DEVICE_X, d.parts
    p.append(box(x0, 90, 130, 120, "component", METAL, id="hydraulic-brake"))
    fill_attrs: dict[str, AttrValue] = {"x": x0 + 8, "y": 202, "width": 114, "height": 0}
    fill_attrs.update({"class": "fill", "data-fill": "brake_fill", "fill": WATER})
    fill_attrs.update({"data-base-y": 98, "data-full-height": 104})  # full: y 98, height 104
    fill_channel = position_channel(registry, "brake_fill", analog_only=True)
    if fill_channel:
        fill_attrs["data-channel"] = fill_channel
    p.append(tag("rect", fill_attrs))
    p.append(label(x0 + 65, 155, "hydraulic brake", text_anchor="middle"))
    p.append(line_path(f"M{num(x0 + 130)},110 H{num(x0 + 165)} V85", "torque-arm", STROKE, 3))
    p.append(box(x0 + 157, 63, 16, 22, "component", "#ffffff", id="load-cell"))
    p.append(label(x0 + 180, 78, "load cell", size=9))
    acc = box(x0 - 90, 238, 50, 92, "component", "#ffffff")
    acc += tag("rect", {"x": x0 - 89, "y": 290, "width": 48, "height": 39, "fill": WATER})
    acc += label(x0 - 65, 268, "air", size=9, text_anchor="middle")
    p.append(tag("g", {"id": "hydroaccumulator", "class": "vessel"}, acc))
    p.append(label(x0 - 65, 232, "hydroaccumulator", size=9, text_anchor="middle"))
    p.append(line_path(f"M{num(x0 - 200)},318 H{num(x0 - 90)}", "pipe water", WATER, 4))
    p.append(tag("g", {"id": "water-supply"}, label(x0 - 200, 312, "water supply", size=9)))
    p.append(line_path(f"M{num(x0 - 40)},300 H{num(x0 + 30)} V210", "pipe water", WATER, 4))
    p.append(
        actuator("brake_inlet_valve", position_channel(registry, "inlet_valve_pos"), valve(x0, 300))
    )
    p.append(line_path(f"M{num(x0 + 100)},210 V300 H{num(x0 + 200)}", "pipe water", WATER, 4))
    outlet = valve(x0 + 100, 255, vertical=True)
    p.append(actuator("brake_outlet_valve", position_channel(registry, "outlet_valve_pos"), outlet))
    p.append(label(x0 + 200, 292, "drain", size=9, text_anchor="end"))
    d.anchors.update(
        brake=Anchor(x0 + 65, 90, "top"),
        accumulator=Anchor(x0 - 65, 330, "bottom"),
        brake_inlet_valve=Anchor(x0, 310, "bottom"),
        brake_inlet=Anchor(x0 + 30, 300, "bottom"),
        brake_outlet_valve=Anchor(x0 + 110, 255, "bottom"),
        brake_outlet=Anchor(x0 + 170, 300, "bottom"),
    )
    return d


def _generator(d: Drawing, registry: ChannelRegistry, machine_id: str, symbol: str) -> None:
    """Reducer, generator and its exciter: what both generator kinds share."""
    x0, y, p = DEVICE_X, SHAFT_Y, d.parts
    p.append(line_path(f"M{num(x0 + 50)},{num(y)} H{num(x0 + 80)}", "shaft", "#555555", 7.0))
    p.append(box(x0, y - 35, 50, 70, "component", METAL, id="reducer"))
    p.append(label(x0 + 25, y + 50, "reducer", size=9, text_anchor="middle"))
    circle: dict[str, AttrValue] = {"cx": x0 + 120, "cy": y, "r": 42, "id": machine_id}
    circle.update({"class": "component", "fill": "#cfe3d4", "stroke": STROKE, "stroke-width": 1.5})
    p.append(tag("circle", circle))
    p.append(label(x0 + 120, y + 6, symbol, size=16, text_anchor="middle"))
    exciter = box(x0 + 100, 45, 40, 26, "component", "#ffffff")
    exciter += label(x0 + 120, 62, "exc.", size=9, text_anchor="middle")
    exciter += line_path(f"M{num(x0 + 120)},71 V{num(y - 42)}", "wire", STROKE, 1.5)
    p.append(actuator("excitation", position_channel(registry, "excitation_voltage_v"), exciter))
    d.anchors.update(
        generator=Anchor(x0 + 150, y - 30, "top"),
        reducer=Anchor(x0 + 25, y + 35, "bottom"),
    )


def _zigzag(x: float, y: float, h: float) -> str:
    """A resistor symbol, vertical, from (x, y) down by h."""
    step = h / 8
    pts = " ".join(f"l{5 if k % 2 else -5},{num(step)}" for k in range(8))
    return line_path(f"M{num(x)},{num(y)} {pts}", "resistor", STROKE, 1.5)


def draw_dc_generator(profile: Profile, registry: ChannelRegistry) -> Drawing:
    """DC generator behind a reducer, feeding its load resistor."""
    d = Drawing()
    _generator(d, registry, "dc-generator", "G =")
    x0, y = DEVICE_X, SHAFT_Y
    wires = f"M{num(x0 + 162)},{num(y - 10)} H{num(x0 + 230)} V{num(y - 40)}"
    wires += f" M{num(x0 + 162)},{num(y + 10)} H{num(x0 + 230)} V{num(y + 120)}"
    d.parts.append(line_path(wires, "wire", STROKE, 1.5))
    res = box(x0 + 218, y - 40, 24, 160, "component", "#f3e6c4") + _zigzag(x0 + 230, y - 30, 140)
    res += label(x0 + 230, y + 145, "load resistor", size=9, text_anchor="middle")
    d.parts.append(tag("g", {"id": "load-resistor", "class": "resistor-bank"}, res))
    d.anchors["resistor"] = Anchor(x0 + 230, y + 120, "bottom")
    return d


def draw_synchronous_generator(profile: Profile, registry: ChannelRegistry) -> Drawing:
    """Synchronous generator behind a reducer, feeding a switched star of resistor sections."""
    d = Drawing()
    _generator(d, registry, "sync-generator", "G 3~")
    total = int(getattr(profile.loading_device, "sections_total", 1))  # drawn for its kind
    drawn = min(total, MAX_SECTIONS_DRAWN)
    x0, y = DEVICE_X, SHAFT_Y
    d.parts.append(line_path(f"M{num(x0 + 162)},{num(y)} H{num(x0 + 200)}", "wire", STROKE, 1.5))
    cols, rows = 4, -(-drawn // 4)
    bus = f"M{num(x0 + 200)},{num(y - 60)} V{num(y - 60 + (rows - 1) * 32)}"
    for row in range(rows):
        ry = y - 60 + row * 32
        bus += f" M{num(x0 + 200)},{num(ry)} H{num(x0 + 213 + (cols - 1) * 22)}"
        bus += f" M{num(x0 + 213)},{num(ry + 24)} H{num(x0 + 213 + (cols - 1) * 22)}"
    sections = [line_path(bus, "wire", STROKE, 1.5)]
    for k in range(drawn):
        sx, sy = x0 + 213 + (k % cols) * 22, y - 60 + (k // cols) * 32
        sections.append(actuator(f"resistor_section_{k + 1}", "", _zigzag(sx, sy, 24)))
    text = f"{total} resistor sections" + ("" if drawn == total else f" ({drawn} drawn)")
    ty = y - 60 + rows * 32 + 6
    bank = "".join(sections) + label(x0 + 245, ty, text, size=9, text_anchor="middle")
    attrs: dict[str, AttrValue] = {"id": "resistor-banks", "class": "resistor-bank"}
    attrs["data-actuator"] = "resistor_sections"
    connected = position_channel(registry, "sections_connected")
    if connected:
        attrs["data-channel"] = connected
    d.parts.append(tag("g", attrs, bank))
    d.anchors["resistor"] = Anchor(x0 + 245, ty - 10, "bottom")
    return d


def draw_driven_compressor(profile: Profile, registry: ChannelRegistry) -> Drawing:
    """Eq. 8's field unit: the free turbine drives the station's gas compressor."""
    d = Drawing()
    x0, y, p = DEVICE_X, SHAFT_Y, d.parts
    pts = [(x0, y - 40), (x0 + 110, y - 75), (x0 + 110, y + 75), (x0, y + 40)]
    p.append(polygon(pts, "component", "#d8e6cf", id="driven-compressor"))
    p.append(label(x0 + 55, y + 100, "gas compressor (eq. 8)", text_anchor="middle"))
    gas = f"M{num(x0 - 40)},{num(y + 130)} H{num(x0 + 20)} V{num(y + 35)}"
    gas += f" M{num(x0 + 110)},{num(y - 50)} H{num(x0 + 190)} V{num(y - 110)}"
    p.append(line_path(gas, "pipe gas", "#7a9a5a", 4))
    p.append(label(x0 - 40, y + 122, "suction", size=9))
    p.append(label(x0 + 195, y - 100, "discharge", size=9))
    d.anchors["driven_compressor"] = Anchor(x0 + 55, y - 58, "top")
    return d


DeviceDrawer = Callable[[Profile, ChannelRegistry], Drawing]

#: The loading device's drawing by its kind (the pydantic discriminator; "field_compressor"
#: for the field model of eq. 8, which has no loading device of its own).
DEVICE_DRAWERS: Mapping[str, DeviceDrawer] = MappingProxyType(
    {
        "hydraulic_brake": draw_hydraulic_brake,
        "dc_generator": draw_dc_generator,
        "synchronous_generator": draw_synchronous_generator,
        "field_compressor": draw_driven_compressor,
    }
)


def device_kind(profile: Profile) -> str:
    """The key of :data:`DEVICE_DRAWERS` for a profile ("" for a bare shaft end)."""
    if profile.loading_device is not None:
        return profile.loading_device.kind
    return "field_compressor" if profile.engine.model == "field" else ""
