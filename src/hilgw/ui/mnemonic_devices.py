"""The loading devices of the mnemonic diagram: one drawing function per device kind.

The engine (:mod:`hilgw.ui.mnemonic_layout`) ends at its output shaft, ``DEVICE_X``; what
it drives is drawn from there by the function :data:`DEVICE_DRAWERS` holds for the
profile's loading-device kind, so a new device kind is one more entry there, not another
branch elsewhere. Each drawing offers the sensor locations (:class:`Anchor`) its channels
go to (:data:`hilgw.ui.mnemonic.LOCATION_RULES`); a location a bench lacks sends its
channels to "other measurements", so a drawing need not know every channel.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType

from hilgw.channels.registry import ChannelRegistry
from hilgw.profile.schema import Profile
from hilgw.ui.mnemonic_layout import (
    DEVICE_X,
    METAL,
    SHAFT_Y,
    STROKE,
    WATER,
    Anchor,
    AttrValue,
    Drawing,
    actuator,
    box,
    label,
    line_path,
    num,
    polygon,
    position_channel,
    tag,
    valve,
)

MAX_SECTIONS_DRAWN = 24  # a larger resistor star is drawn as 24 sections and labelled
MAX_PUMPS_DRAWN = 6  # the same for a larger pump set (the schema allows 8)
MACHINE_FILL = "#cfe3d4"
PUMP_FILL = "#d6e6f2"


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


def _reducer(d: Drawing) -> None:
    """The speed reducer on the output shaft: the electric machines' and the pumps'."""
    x0, y, p = DEVICE_X, SHAFT_Y, d.parts
    p.append(box(x0, y - 35, 50, 70, "component", METAL, id="reducer"))
    p.append(label(x0 + 25, y + 50, "reducer", size=9, text_anchor="middle"))
    d.anchors["reducer"] = Anchor(x0 + 25, y + 35, "bottom")


def _generator(
    d: Drawing, registry: ChannelRegistry, machine_id: str, symbol: str, exciter: bool = True
) -> None:
    """Reducer, electric machine and its exciter: what the generator kinds share. A machine
    on a drive has none to draw (``exciter=False``): the drive sets its flux, a brushless
    exciter on the shaft has no command of its own."""
    x0, y, p = DEVICE_X, SHAFT_Y, d.parts
    p.append(line_path(f"M{num(x0 + 50)},{num(y)} H{num(x0 + 80)}", "shaft", "#555555", 7.0))
    _reducer(d)
    circle: dict[str, AttrValue] = {"cx": x0 + 120, "cy": y, "r": 42, "id": machine_id}
    circle.update({"class": "component", "fill": MACHINE_FILL, "stroke": STROKE})
    circle["stroke-width"] = 1.5
    p.append(tag("circle", circle))
    p.append(label(x0 + 120, y + 6, symbol, size=16, text_anchor="middle"))
    if exciter:
        body = box(x0 + 100, 45, 40, 26, "component", "#ffffff")
        body += label(x0 + 120, 62, "exc.", size=9, text_anchor="middle")
        body += line_path(f"M{num(x0 + 120)},71 V{num(y - 42)}", "wire", STROKE, 1.5)
        p.append(actuator("excitation", position_channel(registry, "excitation_voltage_v"), body))
    d.anchors["generator"] = Anchor(x0 + 150, y - 30, "top")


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


def _converter(
    d: Drawing, registry: ChannelRegistry, name: str, enabled: str, kinds: tuple[str, str, str]
) -> None:
    """The power converter beside the machine, as IEC 60617 draws one: a square with a
    diagonal, the input's kind top left and the output's bottom right (``kinds``: those
    two and its caption), fed from the machine's terminals: two wires from a DC armature
    ("="), one line of three phases from a stator. It is the actuator of its enable
    (``enabled``: the quantity that reads 1 while it is released and its network breaker
    closed), so the front end colours it green while it regenerates."""
    x0, y = DEVICE_X, SHAFT_Y
    left, top, side = x0 + 190, y - 30, 60.0
    if kinds[0] == "=":
        feed = f"M{num(x0 + 162)},{num(y - 10)} H{num(left)}"
        feed += f" M{num(x0 + 162)},{num(y + 10)} H{num(left)}"
    else:
        feed = f"M{num(x0 + 162)},{num(y)} H{num(left)}"
        feed += "".join(f" M{num(x0 + 170 + 5 * k)},{num(y + 5)} l6,-10" for k in range(3))
    d.parts.append(line_path(feed, "wire", STROKE, 1.5))
    corners = [(left, top), (left + side, top), (left + side, top + side), (left, top + side)]
    body = polygon(corners, "converter-body", "")
    diagonal = f"M{num(left)},{num(top + side)} L{num(left + side)},{num(top)}"
    body += line_path(diagonal, "converter-diagonal", STROKE, 1.5)
    body += label(left + 14, top + 20, kinds[0], size=12, text_anchor="middle")
    body += label(left + side - 15, top + side - 9, kinds[1], size=12, text_anchor="middle")
    p = d.parts
    p.append(tag("g", {"id": name}, actuator(name, position_channel(registry, enabled), body)))
    p.append(label(left, top - 6, kinds[2], size=9))
    d.anchors["converter"] = Anchor(left + side - 5, top, "top")


def _network(d: Drawing, profile: Profile) -> None:
    """The plant's three-phase supply network the converter returns the power to: the
    converter's transformer down to the network's busbar, labelled with its voltage."""
    x0, y, p = DEVICE_X, SHAFT_Y, d.parts
    volts = float(getattr(profile.loading_device, "network_voltage_v", 0.0))
    cx, bus_y = x0 + 220, 262.0
    feeder = f"M{num(cx)},{num(y + 30)} V191 M{num(cx)},229 V{num(bus_y)}"
    parts = [line_path(feeder, "wire", STROKE, 1.5)]
    for cy in (202.0, 218.0):
        ring: dict[str, AttrValue] = {"cx": cx, "cy": cy, "r": 11, "fill": "none"}
        ring.update({"class": "transformer", "stroke": STROKE, "stroke-width": 1.5})
        parts.append(tag("circle", ring))
    bus = f"M{num(x0 + 150)},{num(bus_y)} H{num(x0 + 295)}"
    parts.append(line_path(bus, "busbar", STROKE, 4.0))
    text = (f"{num(volts / 1000.0)} kV " if volts > 0 else "") + "network 3~"
    parts.append(label(x0 + 150, bus_y + 16, text, size=9))
    p.append(tag("g", {"id": "network"}, "".join(parts)))
    d.anchors["network"] = Anchor(x0 + 280, bus_y, "bottom")


def draw_dc_generator_inverter(profile: Profile, registry: ChannelRegistry) -> Drawing:
    """Fig. 2: the DC generator behind its reducer, its armature on a controlled inverter
    (DC to three-phase) that returns the power to the supply network."""
    d = Drawing()
    _generator(d, registry, "dc-generator", "G =")
    _converter(d, registry, "inverter", "inverter_enabled", ("=", "3~", "inverter"))
    _network(d, profile)
    return d


def draw_synchronous_drive(profile: Profile, registry: ChannelRegistry) -> Drawing:
    """Fig. 4: the synchronous machine behind its reducer, its stator on the electric power
    drive (a frequency converter) that returns the power to the 6 or 10 kV network."""
    d = Drawing()
    _generator(d, registry, "sync-machine", "G 3~", exciter=False)
    _converter(d, registry, "drive", "drive_enabled", ("~", "~", "power drive"))
    _network(d, profile)
    return d


def _pump(x: float, y: float, k: int) -> str:
    """One centrifugal pump (ISO 14617: a circle, the triangle's tip at the discharge)."""
    ring: dict[str, AttrValue] = {"cx": x, "cy": y, "r": 11, "id": f"pump-{k + 1}"}
    ring.update({"class": "component", "fill": PUMP_FILL, "stroke": STROKE})
    ring["stroke-width"] = 1.5
    tip = polygon([(x - 7, y + 6), (x + 7, y + 6), (x, y - 11)], "pump-impeller", "#ffffff")
    return tag("circle", ring) + tip


def draw_water_pumps(profile: Profile, registry: ChannelRegistry) -> Drawing:
    """Fig. 5: the reducer drives the pumps in parallel between a suction and a discharge
    header; the discharge goes through the control valve (its minimum-flow bypass beside
    it) back over the cooling tower into the basin the suction draws from, the recycled
    water supply."""
    d = Drawing()
    x0, y, p = DEVICE_X, SHAFT_Y, d.parts
    total = int(getattr(profile.loading_device, "pump_count", 1))  # drawn for its kind
    drawn = max(1, min(total, MAX_PUMPS_DRAWN))
    xs = [x0 + 88 + 30 * k for k in range(drawn)]
    mid, discharge_y, suction_y, riser = (xs[0] + xs[-1]) / 2, 108.0, 192.0, x0 + 290
    basin = box(x0 + 30, 298, 265, 36, "component", "#ffffff")
    basin += tag("rect", {"x": x0 + 32, "y": 308, "width": 261, "height": 24, "fill": WATER})
    basin += label(x0 + 140, 326, "basin (recycled water)", size=9, text_anchor="middle")
    p.append(tag("g", {"id": "basin", "class": "vessel"}, basin))
    tower = [(238, 236), (282, 236), (276, 262), (290, 298), (230, 298), (244, 262)]
    shell = [(x0 + tx, float(ty)) for tx, ty in tower]
    p.append(polygon(shell, "component", "#eef2f5", id="cooling-tower"))
    p.append(label(x0 + 226, 268, "cooling tower", size=9, text_anchor="end"))
    p.append(line_path(f"M{num(x0 + 50)},{num(y)} H{num(xs[-1])}", "shaft", "#555555", 5.0))
    _reducer(d)
    suction = f"M{num(x0 + 70)},318 V{num(suction_y)} H{num(xs[-1])}"
    suction += "".join(f" M{num(x)},{num(suction_y)} V{num(y + 11)}" for x in xs)
    p.append(tag("g", {"id": "suction-header"}, line_path(suction, "pipe water", WATER, 4)))
    discharge = "".join(f"M{num(x)},{num(y - 11)} V{num(discharge_y)} " for x in xs)
    discharge += f"M{num(xs[0])},{num(discharge_y)} H{num(riser)} V226 H{num(x0 + 260)} V246"
    p.append(tag("g", {"id": "discharge-header"}, line_path(discharge, "pipe water", WATER, 4)))
    bypass: dict[str, AttrValue] = {"class": "pipe water bypass", "fill": "none"}
    bypass["d"] = f"M{num(x0 + 246)},{num(discharge_y)} v14 h32 v-14"
    bypass.update({"stroke": WATER, "stroke-width": 2, "stroke-dasharray": "4 3"})
    p.append(tag("path", bypass))
    p.append(label(x0 + 262, discharge_y + 25, "bypass", size=7, text_anchor="middle"))
    p.append(label(x0 + 286, 190, "return", size=9, text_anchor="end"))
    pumps = "".join(_pump(x, y, k) for k, x in enumerate(xs))
    text = f"{total} pumps in parallel" + ("" if drawn == total else f" ({drawn} drawn)")
    pumps += label(mid, suction_y + 16, text, size=9, text_anchor="middle")
    p.append(tag("g", {"id": "pumps", "class": "pump-set"}, pumps))
    vx = x0 + 262
    body = valve(vx, discharge_y) + line_path(
        f"M{num(vx)},{num(discharge_y)} v-20", "stem", STROKE, 2
    )
    body += box(vx - 12, discharge_y - 32, 24, 12, "valve-drive", "#ffffff")
    body += label(vx, discharge_y - 38, "control valve", size=9, text_anchor="middle")
    valve_group = actuator("pump_valve", position_channel(registry, "pump_valve_pos"), body)
    p.append(tag("g", {"id": "control-valve"}, valve_group))
    d.anchors.update(
        pumps=Anchor(mid, discharge_y, "top"),
        pump_valve=Anchor(vx + 12, discharge_y - 26, "top"),
        basin=Anchor(x0 + 140, 334, "bottom"),
    )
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
        "dc_generator_inverter": draw_dc_generator_inverter,
        "synchronous_drive": draw_synchronous_drive,
        "water_pump": draw_water_pumps,
        "field_compressor": draw_driven_compressor,
    }
)


def device_kind(profile: Profile) -> str:
    """The key of :data:`DEVICE_DRAWERS` for a profile ("" for a bare shaft end)."""
    if profile.loading_device is not None:
        return profile.loading_device.kind
    return "field_compressor" if profile.engine.model == "field" else ""
