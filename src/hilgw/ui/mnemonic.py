"""The mnemonic diagram: a device profile drawn as an SVG plant picture with live values.

The operator station's front end fills the values in by ``data-channel``; this module only
decides where each measurement sits. A channel's location comes from what it measures
(:data:`LOCATION_RULES`, matched against its name, then its quantity, then its
description), so a new profile needs no drawing code; a channel whose location cannot be
told, or whose location this bench does not have, goes to the "other measurements"
column: no channel is ever dropped. Pure: no I/O, standard library and hilgw only.

Conventions the front end relies on (kept in step with the operator station's script):

* ``<text class="value" data-channel= data-unit= data-low= data-high= data-group=>``
  holds a ``<title>`` (description and range) and ``<tspan class="reading">`` (initially
  an em dash) then ``<tspan class="unit">`` (the profile's unit as shown: ``°C``); the
  front end writes the reading only. ``data-alarm-low``/``data-alarm-high`` and
  ``data-trip-low``/``data-trip-high`` (where the profile sets them, :func:`channel_limits`)
  are the limits the front end colours against: CSS classes ``alarm`` (amber), ``trip``
  (red), ``fault`` (NE43: the reading is not the quantity) and ``limit-low``/``limit-high``
  (outside the sensor's range) on the text.
* ``<g data-actuator= data-channel=>`` for valves, excitation and resistor sections
  (``open``/``closed`` classes); ``<rect data-fill="brake_fill" data-base-y=
  data-full-height=>`` is the brake's water level (full: ``y`` = data-base-y, ``height`` =
  data-full-height), initially empty.
* ``<g id="trip-banner" class="hidden">`` with ``<text id="trip-banner-text">``.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from xml.sax.saxutils import escape

from hilgw.channels.registry import ChannelRegistry, ChannelSpec
from hilgw.channels.schema import DiscreteChannelParams
from hilgw.profile.schema import Profile
from hilgw.ui.mnemonic_devices import DEVICE_DRAWERS, device_kind
from hilgw.ui.mnemonic_layout import (
    DRAWING_HEIGHT,
    DRAWING_WIDTH,
    STROKE,
    Anchor,
    AttrValue,
    Drawing,
    draw_engine,
    label,
    num,
    tag,
)

OTHER = "other"

#: (location, tokens): the first rule with a token among a channel's words wins; words are
#: the name (then quantity, then description) split at anything not a letter or digit.
#: Order matters: the specific before the general (``fuel_shutoff`` before ``fuel``, the
#: pumps' ``pump_suction`` before the field unit's gas compressor's ``suction``, the
#: converter's ``armature_ref`` before the generator's ``armature``).
LOCATION_RULES: tuple[tuple[str, tuple[str, ...]], ...] = (
    (OTHER, ("gateway", "watchdog", "protection", "enclosure", "door", "fire", "filter")),
    (OTHER, ("gas_detected", "emergency_stop", "ventilation")),
    ("pump_valve", ("pump_valve", "control_valve")),
    ("basin", ("basin", "tower", "cooling_tower", "recycled", "supply_water", "return_water")),
    ("basin", ("pump_supply", "pump_return")),
    ("oil", ("oil_pump", "lube_pump")),  # the engine's, not the load's
    ("pumps", ("pump", "pumps", "npsh", "cavitation_margin", "hydraulic_power")),
    ("network", ("network", "regenerated", "grid", "mains")),
    ("converter", ("converter", "inverter", "drive", "armature_ref", "current_reference")),
    ("converter", ("torque_ref", "torque_reference")),
    ("brake_inlet_valve", ("brake_inlet_valve", "inlet_valve")),
    ("brake_outlet_valve", ("brake_outlet_valve", "outlet_valve")),
    ("brake_inlet", ("brake_inlet", "brake_water_in", "inlet_water", "inlet_pressure")),
    ("brake_inlet", ("inlet_flow",)),
    ("brake_outlet", ("brake_outlet", "brake_water_out", "brake_water", "outlet_water")),
    ("brake_outlet", ("water_flow",)),
    ("accumulator", ("accumulator", "hydroaccumulator")),
    ("brake", ("brake", "cavitation", "brake_fill")),
    ("fuel_shutoff", ("fuel_shutoff", "shutoff", "shut_off")),
    ("metering_valve", ("a_di", "a_diz", "gas_regulator", "metering")),
    ("fuel_line", ("fuel", "g_f")),
    ("combustor", ("flame", "igniter", "pulse_cc", "combustor", "combustion")),
    ("compressor_outlet", ("compressor_out", "compressor_discharge", "t2", "p2")),
    ("ft_inlet", ("ft_inlet", "free_turbine_inlet", "t45", "p45")),
    ("exhaust", ("exhaust", "t4", "egt")),
    ("ambient", ("ambient", "inlet_air", "dp_inlet", "inlet_depression")),
    ("reducer", ("reducer_oil", "reducer_bearing")),
    ("oil", ("oil", "bearing", "lube")),
    ("gg_shaft", ("n_t", "gg", "gas_generator", "turbocompressor", "starter")),
    ("resistor", ("resistor", "resistance", "sections")),
    ("generator", ("generator", "armature", "excitation", "exciter", "flux", "phase")),
    ("generator", ("frequency", "electrical", "stator")),
    ("generator", ("i_field", "field_current", "winding", "airgap", "reactive", "line_voltage")),
    ("reducer", ("reducer", "gearbox")),
    ("driven_compressor", ("suction", "discharge", "gas_compressor", "surge", "pipeline")),
    ("ft_shaft", ("n_fr", "ft", "free_turbine", "strain_shaft")),
    ("output_shaft", ("torque", "power", "load_cell", "torque_arm", "shaft")),
)

#: Panel headings by location.
LOCATION_TITLES: Mapping[str, str] = MappingProxyType(
    {
        "ambient": "Ambient / intake",
        "compressor_outlet": "Compressor out (T2, P2)",
        "combustor": "Combustion chamber",
        "gg_shaft": "Gas generator (n_T)",
        "ft_inlet": "Free-turbine inlet (T45, P45)",
        "exhaust": "Exhaust (T4)",
        "ft_shaft": "Free turbine (n_FR)",
        "output_shaft": "Output shaft (M, N)",
        "fuel_line": "Fuel line",
        "fuel_shutoff": "Fuel shut-off valve",
        "metering_valve": "Metering valve (A_DI)",
        "oil": "Lube oil and bearings",
        "brake": "Hydraulic brake",
        "brake_inlet": "Brake inlet water",
        "brake_inlet_valve": "Inlet valve",
        "brake_outlet": "Brake outlet water",
        "brake_outlet_valve": "Outlet valve",
        "accumulator": "Hydroaccumulator",
        "generator": "Generator",
        "resistor": "Load resistor",
        "reducer": "Reducer",
        "converter": "Converter",
        "network": "Supply network",
        "pumps": "Pumps",
        "pump_valve": "Control valve",
        "basin": "Basin and cooling tower",
        "driven_compressor": "Gas compressor",
        OTHER: "Other measurements",
    }
)

#: A discrete channel is an alarm switch (not a status such as ``gg_running``) when its name
#: has one of these words: ``exhaust_temp_high``, ``vibration_alarm_gg``,
#: ``ft_overspeed_switch``, ``brake_inlet_pressure_low``.
ALARM_SWITCH_TOKENS = ("high", "low", "alarm", "overspeed")


@dataclass(frozen=True, slots=True)
class Limits:
    """Where a channel's reading becomes an alarm (amber) or a trip (red); None: no limit.

    Alarm limits come from the profile's discrete alarm switches (``exhaust_temp_high``:
    quantity t4_c above 520, so every channel measuring t4_c has 520 as its alarm), trip
    limits from the protection's trips on the channel itself. A trip armed only while
    another channel reads something (``hung_start``: below 4,000 rpm once lit) gives no
    limit: the diagram cannot tell when it is armed, and at standstill it would colour a
    healthy reading."""

    alarm_low: float | None = None
    alarm_high: float | None = None
    trip_low: float | None = None
    trip_high: float | None = None

    def tighter(self, other: Limits) -> Limits:
        """Both limits together: the lower high and the higher low of each kind."""

        def pick(a: float | None, b: float | None, high: bool) -> float | None:
            if a is None or b is None:
                return a if b is None else b
            return min(a, b) if high else max(a, b)

        return Limits(
            pick(self.alarm_low, other.alarm_low, False),
            pick(self.alarm_high, other.alarm_high, True),
            pick(self.trip_low, other.trip_low, False),
            pick(self.trip_high, other.trip_high, True),
        )

    def attrs(self) -> dict[str, AttrValue]:
        """The ``data-*`` attributes the front end reads (only the limits that are set)."""
        named = {
            "data-alarm-low": self.alarm_low,
            "data-alarm-high": self.alarm_high,
            "data-trip-low": self.trip_low,
            "data-trip-high": self.trip_high,
        }
        return {key: num(value) for key, value in named.items() if value is not None}

    def text(self, unit: str) -> str:
        """The limits for the tooltip: ``alarm > 520 degC; trip > 700 degC``."""
        parts = []
        for kind, low, high in (
            ("alarm", self.alarm_low, self.alarm_high),
            ("trip", self.trip_low, self.trip_high),
        ):
            bounds = [
                f"< {num(low)}" if low is not None else "",
                f"> {num(high)}" if high is not None else "",
            ]
            if any(bounds):
                parts.append(f"{kind} {' or '.join(b for b in bounds if b)} {unit}".strip())
        return "; ".join(parts)


def _is_alarm_switch(spec: ChannelSpec) -> bool:
    words = set(re.split(r"[^a-z0-9]+", spec.name.lower()))
    return any(token in words for token in ALARM_SWITCH_TOKENS)


def channel_limits(profile: Profile, registry: ChannelRegistry) -> dict[str, Limits]:
    """Every channel's alarm and trip limits from the profile (channels without: absent).

    An alarm switch's own channel is an alarm when it reads 1 (above 0.5); an analog
    channel gets the switches' thresholds on the quantity it measures, where its sensor's
    range can show them."""
    by_quantity: dict[str, Limits] = {}
    limits: dict[str, Limits] = {}
    for spec in registry.group("discrete"):
        params = spec.params
        if not isinstance(params, DiscreteChannelParams) or not _is_alarm_switch(spec):
            continue
        limit = Limits(alarm_low=params.below, alarm_high=params.above)
        by_quantity[params.quantity] = by_quantity.get(params.quantity, Limits()).tighter(limit)
        limits[spec.name] = Limits(alarm_high=0.5)
    for spec in registry.group("scp"):
        found = by_quantity.get(spec.quantity or "")
        if found is not None:
            # a switch on a stand-in quantity (the clean filters' ``ambient_c above 1000``)
            # sets a limit the sensor cannot read: not one to colour against
            seen = [
                v if v is not None and spec.low <= v <= spec.high else None
                for v in (found.alarm_low, found.alarm_high)
            ]
            if any(v is not None for v in seen):
                limits[spec.name] = Limits(alarm_low=seen[0], alarm_high=seen[1])
    protection = profile.protection
    for trip in protection.trips if protection.enabled else ():
        if not trip.enabled or trip.armed_when is not None:
            continue
        limit = Limits(trip_low=trip.below, trip_high=trip.above)
        for name in trip.channels:
            if name in registry:
                limits[name] = limits.get(name, Limits()).tighter(limit)
    return limits


#: How a unit is shown after a value (``data-unit`` keeps the profile's spelling).
UNIT_DISPLAY: Mapping[str, str] = MappingProxyType(
    {"degC": "\u00b0C", "kN*m": "kN\u00b7m", "m3": "m\u00b3", "1": ""}
)

CELL_W = 80.0  # one grid cell: a counted channel's index and value
ROW_H = 15.0
HEAD_H = 13.0
TITLE_H = 17.0
PAD = 5.0
GAP = 8.0
TOP_H = 44.0  # the title line and the trip banner
OTHER_COLS = 3
SVG_NS = "http://www.w3.org/2000/svg"


def channel_location(spec: ChannelSpec) -> str:
    """Where a channel's sensor sits: the first rule matching its name, quantity or text."""
    for text in (spec.name, spec.quantity or "", spec.description):
        words = "_" + re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_") + "_"
        for location, tokens in LOCATION_RULES:
            if any(f"_{token}_" in words for token in tokens):
                return location
    return OTHER


def _families(specs: Sequence[ChannelSpec]) -> Iterator[list[ChannelSpec]]:
    """Consecutive channels of one counted profile entry together, singles alone."""
    run: list[ChannelSpec] = []
    for spec in specs:
        if run and (spec.field != run[0].field or spec.params.count == 1):
            yield run
            run = []
        run.append(spec)
        if spec.params.count == 1:
            yield run
            run = []
    if run:
        yield run


def value_text(
    spec: ChannelSpec,
    x: float,
    y: float,
    anchor: str = "start",
    limits: Limits | None = None,
) -> str:
    """The live value the front end fills in, with its range, limits and description as a
    tooltip."""
    unit = UNIT_DISPLAY.get(spec.unit, spec.unit)
    what = spec.description or spec.name.replace("_", " ")
    limit_text = limits.text(unit) if limits else ""
    bounds = f"{num(spec.low)}..{num(spec.high)} {unit}".strip()
    title = f"{what} [{spec.name}: {bounds}{'; ' + limit_text if limit_text else ''}]"
    attrs: dict[str, AttrValue] = {"x": x, "y": y, "class": "value"}
    attrs.update({"data-channel": spec.name, "data-unit": spec.unit, "data-group": spec.group})
    attrs.update({"data-low": num(spec.low), "data-high": num(spec.high)})
    attrs.update(limits.attrs() if limits else {})
    attrs.update({"text-anchor": anchor, "font-size": 10, "font-family": "monospace"})
    attrs["fill"] = "#003366"
    content = tag("title", {}, escape(title))
    content += tag("tspan", {"class": "reading"}, "\u2014")
    if unit:
        content += " " + tag("tspan", {"class": "unit"}, escape(unit))
    return tag("text", attrs, content)


def _short(name: str, width_px: float, size: float) -> str:
    """A label cut to fit ``width_px`` (the tooltip keeps the full name)."""
    fits = max(4, int(width_px / (size * 0.56)))
    return name if len(name) <= fits else name[: fits - 1] + "\u2026"


def _family_label(specs: list[ChannelSpec]) -> str:
    template = re.sub(r"\{i[^}]*\}", "#", specs[0].params.name)
    text = f"{template} \u00d7{len(specs)}"
    return f"{text}: {specs[0].description}" if specs[0].description else text


@dataclass(slots=True)
class Panel:
    """One location's channels as a boxed grid; ``x``/``y`` are set when it is placed."""

    location: str
    specs: list[ChannelSpec]
    cols: int
    limits: Mapping[str, Limits] = field(default_factory=dict)
    x: float = 0.0
    y: float = 0.0
    row: int = 0  # in its band; row 0 is nearest the drawing

    @property
    def width(self) -> float:
        return self.cols * CELL_W + 2 * PAD

    def _rows(self) -> Iterator[tuple[str, list[ChannelSpec]]]:
        """("head", family) before each counted family, then ("cells", row of channels)."""
        singles: list[ChannelSpec] = []
        per_row = max(1, self.cols // 2)
        for family in _families(self.specs):
            if len(family) == 1:
                singles.append(family[0])
                if len(singles) == per_row:
                    yield "singles", singles
                    singles = []
                continue
            if singles:
                yield "singles", singles
                singles = []
            yield "head", family
            for k in range(0, len(family), self.cols):
                yield "members", family[k : k + self.cols]
        if singles:
            yield "singles", singles

    @property
    def height(self) -> float:
        rows = list(self._rows())
        return TITLE_H + sum(HEAD_H if kind == "head" else ROW_H for kind, _ in rows) + PAD

    def svg(self) -> str:
        """The panel: frame, heading, then a row per family heading, members or singles."""
        inner = self.cols * CELL_W
        frame: dict[str, AttrValue] = {"x": self.x, "y": self.y, "width": self.width}
        frame.update({"height": self.height, "rx": 4, "class": "panel", "fill": "#ffffff"})
        frame.update({"stroke": "#8899aa", "stroke-width": 1})
        parts = [tag("rect", frame)]
        title = _short(LOCATION_TITLES.get(self.location, self.location), inner, 11)
        parts.append(label(self.x + PAD, self.y + 13, title, "panel-title", 11, font_weight="bold"))
        y = self.y + TITLE_H
        left = self.x + PAD
        for kind, specs in self._rows():
            if kind == "head":
                text = _short(_family_label(specs), inner, 9)
                parts.append(label(left, y + 10, text, "family", 9, fill="#556677"))
                y += HEAD_H
                continue
            step = CELL_W if kind == "members" else inner / max(1, self.cols // 2)
            for k, spec in enumerate(specs):
                cx = left + k * step
                if kind == "members":
                    parts.append(label(cx, y + 11, f"{spec.instance + 1}", "index", 7.5))
                    parts.append(
                        value_text(spec, cx + 12, y + 11, limits=self.limits.get(spec.name))
                    )
                else:
                    name = _short(
                        re.sub(r"_(c|kpa|rpm|deg|kg_s|kn|knm|kw|m3|g)$", "", spec.name),
                        step - 62,
                        9,
                    )
                    parts.append(label(cx, y + 11, name, "channel-name", 9))
                    parts.append(
                        value_text(spec, cx + step - 6, y + 11, "end", self.limits.get(spec.name))
                    )
            y += ROW_H
        return tag("g", {"class": f"panel-group location-{self.location}"}, "".join(parts))


def _cols_for(specs: Sequence[ChannelSpec]) -> int:
    """Two cells wide, wider for a big counted family (24 exhaust thermocouples)."""
    largest = max((len(f) for f in _families(specs)), default=1)
    return 4 if largest >= 12 else 3 if largest >= 9 else 2


def _place_band(panels: list[Panel], anchors: Mapping[str, Anchor], right: float) -> list[float]:
    """Place a band's panels near their anchors, left to right, each in the first row (row
    0 nearest the drawing) with room; set each panel's x and return each row's height."""
    rows: list[float] = []
    cursors: list[float] = []
    for panel in sorted(panels, key=lambda p: anchors[p.location].x):
        wanted = min(max(anchors[panel.location].x - panel.width / 2, GAP), right - panel.width)
        fits = (k for k, cursor in enumerate(cursors) if max(wanted, cursor) + panel.width <= right)
        row = next(fits, len(cursors))
        if row == len(cursors):
            rows.append(0.0)
            cursors.append(GAP)
        panel.x, panel.row = max(wanted, cursors[row]), row
        rows[row] = max(rows[row], panel.height)
        cursors[row] = panel.x + panel.width + GAP
    return rows


def _stack(panels: list[Panel], rows: list[float], near_px: float, away: float) -> list[float]:
    """Set each panel's y, rows stacked from ``near_px`` (the drawing's edge) in direction
    ``away`` (-1 up, +1 down), aligned on the drawing's side; return each row's near edge."""
    edges: list[float] = []
    for row_h in rows:
        edges.append(near_px + away * GAP)
        near_px += away * (row_h + GAP)
    for panel in panels:
        panel.y = edges[panel.row] if away > 0 else edges[panel.row] - panel.height
    return edges


def _leader(
    panel: Panel,
    target: tuple[float, float],
    band: list[Panel],
    rows: list[float],
    edges: list[float],
    away: float,
) -> str:
    """A thin line from the panel's edge to its sensor location; from an outer row it runs
    through the gaps between the panels of the rows nearer the drawing."""
    ax, ay = target
    x = min(max(ax, panel.x + 8), panel.x + panel.width - 8)
    points = [(x, edges[panel.row])]
    for row in range(panel.row - 1, -1, -1):
        far_gap = edges[row] + away * (rows[row] + GAP / 2)
        near_gap = edges[row] - away * GAP / 2
        lefts = sorted(p.x for p in band if p.row == row)
        rights = [p.x + p.width for p in band if p.row == row]
        gaps = [left - GAP / 2 for left in lefts] + [max(rights) + GAP / 2]
        gap_x = min(gaps, key=lambda g: abs(g - x))
        points += [(x, far_gap), (gap_x, far_gap), (gap_x, near_gap)]
        x = gap_x
    points.append((ax, ay))
    d = "M" + " L".join(f"{num(px)},{num(py)}" for px, py in points)
    return tag("path", {"d": d, "class": "leader", "fill": "none", "stroke": "#99aabb"})


def mnemonic_svg(profile: Profile, registry: ChannelRegistry) -> str:
    """The bench as an SVG string: engine, loading device, and every SCP and discrete
    channel at its sensor location (or in the "other measurements" column)."""
    drawing = draw_engine(registry)
    drawer = DEVICE_DRAWERS.get(device_kind(profile))
    device = drawer(profile, registry) if drawer else Drawing()
    anchors = {**drawing.anchors, **device.anchors}

    by_location: dict[str, list[ChannelSpec]] = {}
    for spec in registry.group("scp", "discrete"):
        location = channel_location(spec)
        by_location.setdefault(location if location in anchors else OTHER, []).append(spec)
    others = by_location.pop(OTHER, [])
    limits = channel_limits(profile, registry)
    panels = [Panel(loc, specs, _cols_for(specs), limits) for loc, specs in by_location.items()]
    top = [p for p in panels if anchors[p.location].band == "top"]
    bottom = [p for p in panels if anchors[p.location].band == "bottom"]
    side = [
        Panel(p.location, p.specs, OTHER_COLS, limits)
        for p in panels
        if anchors[p.location].band == "side"
    ]
    side += [Panel(OTHER, others, OTHER_COLS, limits)] if others else []
    column_y = TOP_H
    for panel in side:
        panel.x, panel.y = DRAWING_WIDTH + GAP, column_y
        column_y += panel.height + GAP
    width = DRAWING_WIDTH + GAP + OTHER_COLS * CELL_W + 2 * PAD + GAP
    top_rows = _place_band(top, anchors, DRAWING_WIDTH)
    dy = TOP_H + sum(top_rows) + GAP * len(top_rows)  # the drawing's top on the canvas
    below = dy + DRAWING_HEIGHT
    free = column_y <= below  # room under the right column
    bottom_rows = _place_band(bottom, anchors, width if free else DRAWING_WIDTH)
    top_edges = _stack(top, top_rows, dy, -1.0)
    bottom_edges = _stack(bottom, bottom_rows, below, 1.0)
    height = below + sum(bottom_rows) + GAP * (len(bottom_rows) + 1)
    height = max(height, column_y)

    body = [
        tag(
            "rect",
            {
                "x": 0,
                "y": 0,
                "width": width,
                "height": height,
                "fill": "#fbfcfd",
                "class": "background",
            },
        )
    ]
    bench = profile.bench
    body.append(label(GAP, 26, f"{bench.name} ({bench.id})", "bench-title", 18, font_weight="bold"))
    for band, rows, edges, away in (
        (top, top_rows, top_edges, -1.0),
        (bottom, bottom_rows, bottom_edges, 1.0),
    ):
        for p in band:
            target = (anchors[p.location].x, anchors[p.location].y + dy)
            body.append(_leader(p, target, band, rows, edges, away))
    plant = "".join(drawing.parts + device.parts)
    body.append(tag("g", {"class": "plant", "transform": f"translate(0,{num(dy)})"}, plant))
    body += [
        tag("circle", {"cx": a.x, "cy": a.y + dy, "r": 3, "fill": "#3366aa", "class": "sensor"})
        for a in (anchors[p.location] for p in (*top, *bottom))
    ]
    body += [p.svg() for p in (*top, *bottom, *side)]
    body.append(_trip_banner(width))
    svg = tag(
        "svg",
        {
            "xmlns": SVG_NS,
            "viewBox": f"0 0 {num(width)} {num(height)}",
            "class": "mnemonic",
            "data-bench": bench.id,
            "data-device": device_kind(profile) or "none",
        },
        tag("title", {}, escape(f"{bench.name} ({bench.id})"))
        + tag("style", {}, "#trip-banner.hidden{display:none}")
        + "".join(body),
    )
    # ASCII only: anything else (degree signs, dashes, a bench's name) as character refs
    return svg.encode("ascii", "xmlcharrefreplace").decode("ascii")


def _trip_banner(width: float) -> str:
    """The placeholder the front end shows (removes ``hidden``) when the bench trips."""
    w = min(520.0, width * 0.4)
    x = width - w - GAP
    rect = tag(
        "rect",
        {
            "x": x,
            "y": 6,
            "width": w,
            "height": 30,
            "rx": 4,
            "fill": "#c62828",
            "stroke": STROKE,
            "class": "trip-banner-box",
        },
    )
    text = label(
        x + w / 2,
        27,
        "TRIP",
        "trip-banner-text",
        16,
        text_anchor="middle",
        fill="#ffffff",
        font_weight="bold",
        id="trip-banner-text",
    )
    return tag("g", {"id": "trip-banner", "class": "hidden"}, rect + text)
