"""The mnemonic diagram: every channel placed once, each device drawn by its kind, safe SVG."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import pytest

from hilgw.channels.registry import ChannelRegistry
from hilgw.channels.schema import AcquisitionParams
from hilgw.profile.artifacts import build_artifacts, plant_quantities
from hilgw.profile.loader import bundled_dir, load_profile
from hilgw.profile.schema import Profile
from hilgw.ui.mnemonic import SVG_NS, channel_location, mnemonic_svg
from hilgw.ui.mnemonic_devices import device_kind

PROFILES = sorted(path.stem for path in bundled_dir("device_profiles").glob("*.yaml"))
NS = {"svg": SVG_NS}
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "ui"

#: What each device kind draws: actuators and component ids; none of another kind's.
COMPONENTS: dict[str, tuple[set[str], set[str]]] = {
    "hydraulic_brake": (
        {"brake_inlet_valve", "brake_outlet_valve"},
        {"hydraulic-brake", "hydroaccumulator", "water-supply", "load-cell"},
    ),
    "dc_generator": ({"excitation"}, {"dc-generator", "load-resistor", "reducer"}),
    "synchronous_generator": (
        {"excitation", "resistor_sections", "resistor_section_1"},
        {"sync-generator", "resistor-banks", "reducer"},
    ),
    "dc_generator_inverter": (
        {"excitation", "inverter"},
        {"dc-generator", "reducer", "inverter", "network"},
    ),
    "synchronous_drive": ({"drive"}, {"sync-machine", "reducer", "drive", "network"}),
    "water_pump": (
        {"pump_valve"},
        {"reducer", "pumps", "pump-1", "suction-header", "discharge-header", "control-valve"}
        | {"basin", "cooling-tower"},
    ),
    "field_compressor": (set(), {"driven-compressor"}),
}
ENGINE_ACTUATORS = {"fuel_shutoff", "metering_valve"}


def _registry(name: str) -> ChannelRegistry:
    return build_artifacts(load_profile(name)).registry


def _parse(svg: str) -> ET.Element:
    return ET.fromstring(svg)


def _values(root: ET.Element) -> list[ET.Element]:
    return [el for el in root.iter(f"{{{SVG_NS}}}text") if el.get("class") == "value"]


def _actuators(root: ET.Element) -> dict[str, ET.Element]:
    return {el.get("data-actuator", ""): el for el in root.iter() if el.get("data-actuator")}


def _ids(root: ET.Element) -> set[str]:
    return {el.get("id", "") for el in root.iter() if el.get("id")}


def _check_every_channel_once(root: ET.Element, registry: ChannelRegistry) -> None:
    placed = Counter(el.get("data-channel") for el in _values(root))
    wanted = {spec.name for spec in registry.group("scp", "discrete")}
    assert set(placed) == wanted
    assert all(count == 1 for count in placed.values()), placed.most_common(3)


@pytest.mark.parametrize("name", PROFILES)
def test_every_channel_appears_once(name: str) -> None:
    profile = load_profile(name)
    registry = _registry(name)
    svg = mnemonic_svg(profile, registry)
    root = _parse(svg)
    _check_every_channel_once(root, registry)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    (ARTIFACTS / f"mnemonic-{name}.svg").write_text(svg, encoding="ascii")


@pytest.mark.parametrize("name", PROFILES)
def test_foreign_channels_go_to_other_measurements(name: str) -> None:
    """The default bench's ~190 channels on every device: none is dropped, and a channel
    whose location this bench lacks (brake water on a generator) goes to "other"."""
    registry = _registry("gpu12-hydrobrake")
    root = _parse(mnemonic_svg(load_profile(name), registry))
    _check_every_channel_once(root, registry)
    other = [g for g in root.iter() if "location-other" in (g.get("class") or "")]
    in_other = {el.get("data-channel") for g in other for el in _values(g)}
    assert "gateway_cycle" in in_other
    if device_kind(load_profile(name)) != "hydraulic_brake":
        assert {"p_brake_inlet_1_kpa", "brake_inlet_valve_pos"} <= in_other


@pytest.mark.parametrize("name", PROFILES)
def test_device_components_by_kind(name: str) -> None:
    profile = load_profile(name)
    kind = device_kind(profile)
    root = _parse(mnemonic_svg(profile, _registry(name)))
    actuators, ids = set(_actuators(root)), _ids(root)
    own_actuators, own_ids = COMPONENTS[kind]
    assert own_actuators | ENGINE_ACTUATORS <= actuators
    assert own_ids <= ids
    for other_kind, (other_actuators, other_ids) in COMPONENTS.items():
        if other_kind != kind:
            assert not (other_actuators - own_actuators) & actuators, other_kind
            assert not (other_ids - own_ids) & ids, other_kind
    fills = [el for el in root.iter() if el.get("data-fill")]
    assert [el.get("data-fill") for el in fills] == (
        ["brake_fill"] if kind == "hydraulic_brake" else []
    )
    assert root.get("data-device") == kind


def test_actuators_carry_their_position_channels() -> None:
    registry = _registry("gpu12-hydrobrake")
    root = _parse(mnemonic_svg(load_profile(), registry))
    channels = {name: el.get("data-channel") for name, el in _actuators(root).items()}
    assert channels["fuel_shutoff"] == "fuel_shutoff_open_1"
    assert channels["metering_valve"] == "a_di_pos_1_deg"
    assert channels["brake_inlet_valve"] == "brake_inlet_valve_pos"
    assert channels["brake_outlet_valve"] == "brake_outlet_valve_pos"
    (fill,) = (el for el in root.iter() if el.get("data-fill") == "brake_fill")
    analog_fill = [spec.name for spec in registry.group("scp") if spec.quantity == "brake_fill"]
    assert fill.get("data-channel") == (analog_fill[0] if analog_fill else None)
    full, top = float(fill.get("data-full-height", "0")), float(fill.get("data-base-y", "-1"))
    assert full > 0 and top >= 0  # full: y = data-base-y, height = data-full-height
    assert float(fill.get("y", "0")) == top + full and fill.get("height") == "0"  # empty


def test_value_elements_carry_unit_range_and_description() -> None:
    registry = _registry("gpu12-hydrobrake")
    root = _parse(mnemonic_svg(load_profile(), registry))
    by_channel = {el.get("data-channel"): el for el in _values(root)}
    el = by_channel["p_brake_inlet_1_kpa"]
    assert (el.get("data-unit"), el.get("data-low"), el.get("data-high")) == ("kPa", "0", "1000")
    title = el.find("svg:title", NS)
    assert title is not None and "brake inlet water pressure" in (title.text or "")
    reading = el.find("svg:tspan[@class='reading']", NS)
    assert reading is not None and reading.text == "\u2014"
    unit = el.find("svg:tspan[@class='unit']", NS)
    assert unit is not None and unit.text == "kPa"
    assert by_channel["gateway_cycle"].get("data-high") == "4294967295"
    assert by_channel["brake_full"].get("data-group") == "discrete"


def test_channels_are_placed_by_what_they_measure() -> None:
    registry = _registry("gpu12-hydrobrake")
    expected = {
        "n_fr_pickup_1_rpm": "ft_shaft",
        "n_fr_fast_rpm": "ft_shaft",
        "n_t_fast_rpm": "gg_shaft",
        "t_exhaust_01_c": "exhaust",
        "exhaust_temp_high": "exhaust",
        "t_ft_inlet_01_c": "ft_inlet",
        "p_brake_inlet_1_kpa": "brake_inlet",
        "brake_inlet_valve_pos": "brake_inlet_valve",
        "brake_outlet_valve_closed_ls": "brake_outlet_valve",
        "t_brake_water_out_1_c": "brake_outlet",
        "p_accumulator_kpa": "accumulator",
        "t_brake_bearing_1_c": "brake",
        "torque_knm": "output_shaft",
        "g_fuel_kg_s": "fuel_line",
        "fuel_shutoff_open_1": "fuel_shutoff",
        "a_di_pos_1_deg": "metering_valve",
        "p_ambient_kpa": "ambient",
        "t_inlet_air_1_c": "ambient",
        "flame_detected_1": "combustor",
        "t_bearing_metal_01_c": "oil",
        "gateway_cycle": "other",
        "filter_dp_high_1": "other",
        "enclosure_door_closed_1": "other",
    }
    assert {name: channel_location(registry[name]) for name in expected} == expected


def test_generator_channels_sit_at_the_generator_and_resistor() -> None:
    profile = load_profile("gpu12-dcgen")
    acquisition = AcquisitionParams.model_validate(
        {
            "scp": [
                {"name": "i_armature_a", "quantity": "armature_current_a", "unit": "A",
                 "range": [0, 6000]},
                {"name": "u_excitation_v", "quantity": "excitation_voltage_v", "unit": "V",
                 "range": [0, 300]},
                {"name": "r_load_ohm", "quantity": "load_resistance_ohm", "unit": "ohm",
                 "range": [0, 10]},
                {"name": "n_fr_rpm", "quantity": "n_fr_rpm", "unit": "rpm", "range": [0, 9000]},
            ]
        }
    )  # fmt: skip
    registry = ChannelRegistry.build(acquisition, plant_quantities(profile))
    root = _parse(mnemonic_svg(profile, registry))
    _check_every_channel_once(root, registry)
    located = {
        el.get("data-channel"): g.get("class")
        for g in root.iter()
        if "location-" in (g.get("class") or "")
        for el in _values(g)
    }
    assert located == {
        "i_armature_a": "panel-group location-generator",
        "u_excitation_v": "panel-group location-generator",
        "r_load_ohm": "panel-group location-resistor",
        "n_fr_rpm": "panel-group location-ft_shaft",
    }
    assert _actuators(root)["excitation"].get("data-channel") == "u_excitation_v"


@pytest.mark.parametrize("name", PROFILES)
def test_svg_is_self_contained_ascii(name: str) -> None:
    svg = mnemonic_svg(load_profile(name), _registry("gpu12-hydrobrake"))
    assert svg.isascii()
    assert "href" not in svg
    assert "http" not in svg.replace(f'xmlns="{SVG_NS}"', "", 1)
    root = _parse(svg)
    assert root.get("viewBox") and root.get("width") is None and root.get("height") is None
    (banner,) = (el for el in root.iter() if el.get("id") == "trip-banner")
    assert banner.get("class") == "hidden"
    assert root.find("svg:title", NS) is not None


def test_text_is_escaped() -> None:
    profile = load_profile()
    bench = profile.bench.model_copy(update={"name": 'Bench <&> "quoted" \u00b0'})
    odd: Profile = profile.model_copy(update={"bench": bench})
    svg = mnemonic_svg(odd, _registry("gpu12-hydrobrake"))
    root = _parse(svg)
    title = root.find("svg:title", NS)
    assert title is not None and title.text == 'Bench <&> "quoted" \u00b0 (gpu12-hb)'


def test_resistor_sections_carry_the_connected_count() -> None:
    profile = load_profile("gpu12-syncgen")
    acquisition = AcquisitionParams.model_validate(
        {
            "scp": [
                {"name": "sections_on", "quantity": "sections_connected", "unit": "",
                 "range": [0, 12]},
                {"name": "i_phase_a", "quantity": "phase_current_a", "unit": "A",
                 "range": [0, 2000]},
            ]
        }
    )  # fmt: skip
    registry = ChannelRegistry.build(acquisition, plant_quantities(profile))
    root = _parse(mnemonic_svg(profile, registry))
    _check_every_channel_once(root, registry)
    actuators = _actuators(root)
    assert actuators["resistor_sections"].get("data-channel") == "sections_on"
    assert len([name for name in actuators if name.startswith("resistor_section_")]) == 12
    assert channel_location(registry["i_phase_a"]) == "generator"
    assert channel_location(registry["sections_on"]) == "resistor"


def _located(root: ET.Element) -> dict[str | None, str]:
    """Each value's channel and the location of the panel it sits in."""
    return {
        el.get("data-channel"): (g.get("class") or "").split("location-")[1]
        for g in root.iter()
        if "location-" in (g.get("class") or "")
        for el in _values(g)
    }


#: Key channels of the electric and pump benches and where each one's panel sits.
BENCH_LOCATIONS: dict[str, dict[str, str]] = {
    "gpu12-pumps": {
        "p_pump_suction_1_kpa": "pumps",
        "p_pump_discharge_2_kpa": "pumps",
        "npsh_available_m": "pumps",
        "cavitation_margin_m": "pumps",
        "cavitation_margin_low": "pumps",
        "pump_head_m": "pumps",
        "n_pump_rpm": "pumps",
        "q_pump_water_m3_s": "pumps",
        "pump_delivering_1": "pumps",
        "pump_valve_pos": "pump_valve",
        "pump_valve_closed_ls": "pump_valve",
        "t_basin_c": "basin",
        "t_tower_outlet_c": "basin",
        "t_pump_supply_1_c": "basin",
        "t_pump_return_2_c": "basin",
        "oil_pump_running_1": "oil",  # the engine's oil pump, not one of the load's
        "torque_knm": "output_shaft",
    },
    "gpu12-dcinverter": {
        "p_network_kw": "network",
        "i_network_a": "network",
        "regenerated_share": "network",
        "p_converter_loss_kw": "converter",
        "inverter_running": "converter",
        "i_armature_ref_a": "converter",
        "i_armature_a": "generator",
        "i_field_a": "generator",
        "u_excitation_v": "generator",
        "t_reducer_oil_1_c": "reducer",
    },
    "gpu12-syncdrive": {
        "p_network_kw": "network",
        "pf_network": "network",
        "regenerated_share": "network",
        "t_converter_c": "converter",
        "converter_temp_high": "converter",
        "drive_ready": "converter",
        "torque_ref_fb_knm": "converter",
        "i_stator_a": "generator",
        "winding_temp_high": "generator",
        "t_reducer_bearing_c": "reducer",
    },
    "gpu12-dcgen": {"i_field_a": "generator", "r_load_ohm": "resistor"},
    "gpu12-syncgen": {"i_field_a": "generator", "u_line_v": "generator"},
}


@pytest.mark.parametrize("name", sorted(BENCH_LOCATIONS))
def test_device_channels_sit_at_their_own_device(name: str) -> None:
    """The loading device's channels at its own drawing's locations: "other measurements"
    holds only what the bare field unit leaves there too (gateway, enclosure, fire)."""
    root = _parse(mnemonic_svg(load_profile(name), _registry(name)))
    located = _located(root)
    expected = BENCH_LOCATIONS[name]
    assert {channel: located[channel] for channel in expected} == expected
    field = _located(_parse(mnemonic_svg(load_profile("gpu12-field"), _registry("gpu12-field"))))
    engine_other = {channel for channel, where in field.items() if where == "other"}
    assert {channel for channel, where in located.items() if where == "other"} <= engine_other


def test_device_actuators_carry_their_channels() -> None:
    channels = {
        (name, actuator): el.get("data-channel")
        for name in ("gpu12-pumps", "gpu12-dcinverter", "gpu12-syncdrive")
        for actuator, el in _actuators(
            _parse(mnemonic_svg(load_profile(name), _registry(name)))
        ).items()
    }
    assert channels[("gpu12-pumps", "pump_valve")] == "pump_valve_pos"
    assert channels[("gpu12-dcinverter", "inverter")] == "inverter_running"
    assert channels[("gpu12-dcinverter", "excitation")] == "u_excitation_v"
    assert channels[("gpu12-syncdrive", "drive")] == "drive_ready"


@pytest.mark.parametrize(("count", "drawn"), [(1, 1), (4, 4), (8, 6)])
def test_pumps_are_drawn_by_count_and_capped(count: int, drawn: int) -> None:
    profile = load_profile("gpu12-pumps")
    device = profile.loading_device
    assert device is not None
    bench = profile.model_copy(
        update={"loading_device": device.model_copy(update={"pump_count": count})}
    )
    root = _parse(mnemonic_svg(bench, _registry("gpu12-pumps")))
    pumps = {i for i in _ids(root) if i.startswith("pump-")}
    assert pumps == {f"pump-{k + 1}" for k in range(drawn)}
    texts = {"".join(el.itertext()) for el in root.iter(f"{{{SVG_NS}}}text")}
    caption = f"{count} pumps in parallel" + ("" if count == drawn else f" ({drawn} drawn)")
    assert caption in texts


@pytest.mark.parametrize(("name", "kv"), [("gpu12-dcinverter", "6"), ("gpu12-syncdrive", "10")])
def test_network_is_labelled_with_its_voltage(name: str, kv: str) -> None:
    root = _parse(mnemonic_svg(load_profile(name), _registry(name)))
    (network,) = (el for el in root.iter() if el.get("id") == "network")
    assert f"{kv} kV network 3~" in {
        "".join(el.itertext()) for el in network.iter(f"{{{SVG_NS}}}text")
    }


# -- the limits the front end colours against --

STYLE = Path(__file__).resolve().parents[2] / "src" / "hilgw" / "ui" / "static" / "style.css"


def test_values_carry_the_profiles_alarm_and_trip_limits() -> None:
    profile = load_profile("gpu12-hydrobrake")
    registry = _registry("gpu12-hydrobrake")
    root = _parse(mnemonic_svg(profile, registry))
    by_channel = {el.get("data-channel"): el for el in _values(root)}

    def limits(name: str) -> tuple[str | None, ...]:
        el = by_channel[name]
        keys = ("data-alarm-low", "data-alarm-high", "data-trip-low", "data-trip-high")
        return tuple(el.get(key) for key in keys)

    # exhaust_temp_high: t4_c above 520 -> every exhaust thermocouple, no trip of its own
    assert limits("t_exhaust_13_c") == (None, "520", None, None)
    # brake_water_temp_high (65) and the protection's trip at 70 on the outlet channels
    assert limits("t_brake_water_out_1_c") == (None, "65", None, "70")
    # brake_inlet_pressure_low: below 150
    assert limits("p_brake_inlet_2_kpa")[0] == "150"
    # the ft overspeed trip (7250) and its switch (7400) on the fast channel
    assert limits("n_fr_fast_rpm") == (None, "7400", None, "7250")
    # the switch itself is an alarm when it reads 1; a status switch is not an alarm
    assert limits("exhaust_temp_high") == (None, "0.5", None, None)
    assert limits("gg_running") == (None, None, None, None)
    # a trip armed by another channel (hung_start, below 4,000 rpm once lit) sets none
    assert limits("n_t_fast_rpm")[2] is None
    # the clean filters' stand-in (ambient_c above 1000) is beyond the air sensors' range
    assert limits("t_inlet_air_1_c") == (None, None, None, None)
    # the tooltip says them, in the unit as shown
    title = by_channel["t_exhaust_13_c"].find("svg:title", NS)
    assert title is not None and "alarm > 520 \u00b0C" in (title.text or "")
    unit = by_channel["t_exhaust_13_c"].find("svg:tspan[@class='unit']", NS)
    assert unit is not None and unit.text == "\u00b0C"


def test_a_disabled_protection_sets_no_trip_limit() -> None:
    profile = load_profile("gpu12-hydrobrake")
    off = profile.model_copy(
        update={"protection": profile.protection.model_copy(update={"enabled": False})}
    )
    root = _parse(mnemonic_svg(off, _registry("gpu12-hydrobrake")))
    assert not [el for el in _values(root) if el.get("data-trip-high") or el.get("data-trip-low")]
    assert [el for el in _values(root) if el.get("data-alarm-high")]


def test_alarm_trip_fault_and_range_classes_have_distinct_styles() -> None:
    css = STYLE.read_text()
    fills = {
        cls: re.search(rf"\.mnemonic \.{cls} \{{[^}}]*fill: (#[0-9a-f]{{6}})", css)
        for cls in ("alarm", "trip", "fault")
    }
    assert all(fills.values()), fills
    assert len({m.group(1) for m in fills.values() if m}) == 3
    assert re.search(r"\.mnemonic \.limit-high[^{]*\{[^}]*underline", css)
