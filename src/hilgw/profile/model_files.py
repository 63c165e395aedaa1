"""The paper's file formats (§4.3): plant-model parameters as ``.xml``, the load model as
``.csv``. Both are plain documents that round-trip exactly.

Model XML (``<gtuModel>``)::

    <gtuModel format="hilgw-gtu-model" version="1" model="bench|field">
      <coefficients>
        <coefficient name="T_DI" unit="s">0.2</coefficient>      gas regulator
        <coefficient name="T_GF" unit="s">0.1</coefficient>      fuel flow
        <coefficient name="T_NT" unit="s">1.5</coefficient>      gas-generator rotor
        <coefficient name="A_DI_MAX" unit="deg">60</coefficient> regulator stroke
        bench (eq. 7): T_NFR [W*s/rpm^2] = J_total*(pi/30)^2 (free turbine plus loading
          device), K_N [rpm^2/W], T_N [s], N_FLOOR [rpm], N_KNEE [rpm], N_RUNAWAY [rpm]
        field (eq. 8): T_NFR [s/rpm], J [kg*m^2], N_FLOOR [rpm]
      </coefficients>
      <characteristics>
        <characteristic name="f1" input="A_DI" input_unit="deg" output="G_FS" output_unit="kg/s">
          <point x="0" y="0"/> ...
        </characteristic>   f2 (G_F -> n_TS), f3 (n_T -> N_E), and f4 (N_E -> n_FRZ) for eq. 8
      </characteristics>
    </gtuModel>

Numbers are written with ``repr`` so a file read back gives the same floats.

Load model CSV: ``parameter,value,unit`` rows, one per parameter of the loading device,
nested parameters with dotted names (``accumulator.volume_m3``), tables as
space-separated numbers; the first row is ``kind``.
"""

from __future__ import annotations

import csv
import io
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter, ValidationError

from hilgw.errors import ConfigError
from hilgw.files import MAX_CONFIG_BYTES, read_text_file
from hilgw.plant.gas_turbine import RPM_TO_RAD_S
from hilgw.plant.gas_turbine_params import GasTurbineParams
from hilgw.plant.params import TableParams
from hilgw.profile.loader import validate
from hilgw.profile.schema import LoadingDeviceParams, Profile

FORMAT = "hilgw-gtu-model"
CHARACTERISTICS = {
    "f1": ("A_DI", "deg", "G_FS", "kg/s"),
    "f2": ("G_F", "kg/s", "n_TS", "rpm"),
    "f3": ("n_T", "rpm", "N_E", "kW"),
    "f4": ("N_E", "kW", "n_FRZ", "rpm"),
}


def _device_inertia(profile: Profile) -> float:
    from hilgw.plant.loads import build_device

    if profile.loading_device is None:
        return 0.0
    return build_device(profile.loading_device).inertia_kg_m2


def model_xml(profile: Profile) -> str:
    """The profile's engine as a model XML document."""
    engine = profile.engine
    gg = engine.gas_generator
    root = ET.Element("gtuModel", format=FORMAT, version="1", model=engine.model)
    coefficients = ET.SubElement(root, "coefficients")

    def coefficient(name: str, unit: str, value: float) -> None:
        ET.SubElement(coefficients, "coefficient", name=name, unit=unit).text = repr(value)

    coefficient("T_DI", "s", gg.t_di_s)
    coefficient("T_GF", "s", gg.t_gf_s)
    coefficient("T_NT", "s", gg.t_nt_s)
    coefficient("A_DI_MAX", "deg", gg.a_di_max_deg)
    tables = {"f1": gg.f1_fuel_flow, "f2": gg.f2_gas_generator_speed, "f3": gg.f3_available_power}
    if engine.free_turbine is not None:
        ft = engine.free_turbine
        j_total = ft.inertia_kg_m2 + _device_inertia(profile)
        coefficient("T_NFR", "W*s/rpm^2", j_total * RPM_TO_RAD_S**2)
        coefficient("K_N", "rpm^2/W", ft.k_n)
        coefficient("T_N", "s", ft.t_n_s)
        coefficient("N_FLOOR", "rpm", ft.n_floor_rpm)
        coefficient("N_KNEE", "rpm", ft.power_knee_rpm)
        coefficient("N_RUNAWAY", "rpm", ft.runaway_rpm)
    if engine.field_unit is not None:
        fu = engine.field_unit
        coefficient("T_NFR_FIELD", "s/rpm", fu.t_nfr_s_per_rpm)
        coefficient("J_FIELD", "kg*m^2", fu.inertia_kg_m2)
        coefficient("N_FLOOR_FIELD", "rpm", fu.n_floor_rpm)
        tables["f4"] = fu.f4_speed
    characteristics = ET.SubElement(root, "characteristics")
    for name, table in tables.items():
        x_name, x_unit, y_name, y_unit = CHARACTERISTICS[name]
        node = ET.SubElement(
            characteristics,
            "characteristic",
            name=name,
            input=x_name,
            input_unit=x_unit,
            output=y_name,
            output_unit=y_unit,
        )
        for x, y in zip(table.x, table.y, strict=True):
            ET.SubElement(node, "point", x=repr(x), y=repr(y))
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _number(text: str | None, source: str, where: str) -> float:
    try:
        value = float(text or "")
    except ValueError:
        raise ConfigError(f"'{text}' is not a number", source=source, field=where) from None
    if not math.isfinite(value):
        raise ConfigError(f"'{text}' is not finite", source=source, field=where)
    return value


def read_model_xml(path: Path, profile: Profile) -> GasTurbineParams:
    """The engine parameters of a model XML file, on top of ``profile``'s engine."""
    source = str(path)
    text = read_text_file(path, "model XML", MAX_CONFIG_BYTES)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ConfigError(f"not a readable XML file: {exc}", source=source) from exc
    if root.tag != "gtuModel" or root.get("format") != FORMAT:
        raise ConfigError(f'root must be <gtuModel format="{FORMAT}">', source=source)
    c: dict[str, float] = {}
    for node in root.iterfind("coefficients/coefficient"):
        name = node.get("name") or ""
        c[name] = _number(node.text, source, f"coefficient {name}")
    tables: dict[str, TableParams] = {}
    for node in root.iterfind("characteristics/characteristic"):
        name = node.get("name") or ""
        points = node.findall("point")
        xs = [_number(p.get("x"), source, f"characteristic {name}") for p in points]
        ys = [_number(p.get("y"), source, f"characteristic {name}") for p in points]
        tables[name] = TableParams(x=xs, y=ys)

    def need(name: str) -> float:
        if name not in c:
            raise ConfigError("missing", source=source, field=f"coefficient {name}")
        return c[name]

    def table(name: str) -> dict[str, list[float]]:
        if name not in tables:
            raise ConfigError("missing", source=source, field=f"characteristic {name}")
        return {"x": tables[name].x, "y": tables[name].y}

    model = root.get("model", "bench")
    data: dict[str, Any] = {
        "model": model,
        "gas_generator": {
            "t_di_s": need("T_DI"),
            "t_gf_s": need("T_GF"),
            "t_nt_s": need("T_NT"),
            "a_di_max_deg": need("A_DI_MAX"),
            "f1_fuel_flow": table("f1"),
            "f2_gas_generator_speed": table("f2"),
            "f3_available_power": table("f3"),
        },
    }
    if model == "bench":
        # T_NFR carries J through (pi/30)^2: 12 significant digits undo the float noise
        inertia = float(f"{need('T_NFR') / RPM_TO_RAD_S**2 - _device_inertia(profile):.12g}")
        data["free_turbine"] = {
            "inertia_kg_m2": inertia,
            "k_n": need("K_N"),
            "t_n_s": need("T_N"),
            "n_floor_rpm": need("N_FLOOR"),
            "power_knee_rpm": need("N_KNEE"),
            "runaway_rpm": need("N_RUNAWAY"),
        }
    else:
        data["field_unit"] = {
            "f4_speed": table("f4"),
            "t_nfr_s_per_rpm": need("T_NFR_FIELD"),
            "inertia_kg_m2": need("J_FIELD"),
            "n_floor_rpm": need("N_FLOOR_FIELD"),
        }
    return validate(GasTurbineParams, data, source)


def _flatten(data: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    rows: list[tuple[str, Any]] = []
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and set(value) != {"x", "y"}:
            rows += _flatten(value, f"{name}.")
        else:
            rows.append((name, value))
    return rows


def _unit(name: str) -> str:
    suffixes = {
        "_s": "s",
        "_kg_m2": "kg*m^2",
        "_kpa": "kPa",
        "_kw": "kW",
        "_knm": "kN*m",
        "_rpm": "rpm",
        "_m3": "m3",
        "_m3_s": "m3/s",
        "_c": "degC",
        "_m": "m",
        "_nm": "N*m",
        "_ohm": "ohm",
        "_v": "V",
        "_h": "H",
        "_nm_per_rpm2": "N*m/rpm^2",
    }
    matching = [suffix for suffix in suffixes if name.endswith(suffix)]
    return suffixes[max(matching, key=len)] if matching else ""


def load_csv(profile: Profile) -> str:
    """The loading device's parameters as ``parameter,value,unit`` rows."""
    if profile.loading_device is None:
        raise ConfigError("this profile has no loading device", field="loading_device")
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["parameter", "value", "unit"])
    for name, value in _flatten(profile.loading_device.model_dump(mode="json")):
        if isinstance(value, dict):  # a table
            text = (
                " ".join(repr(float(v)) for v in value["x"])
                + " | "
                + " ".join(repr(float(v)) for v in value["y"])
            )
        elif isinstance(value, float):
            text = repr(value)
        else:
            text = str(value)
        writer.writerow([name, text, _unit(name.rsplit(".", 1)[-1])])
    return out.getvalue()


def read_load_csv(path: Path) -> LoadingDeviceParams:
    """Loading-device parameters from a load-model CSV file."""
    source = str(path)
    rows = list(csv.DictReader(read_text_file(path, "load CSV", MAX_CONFIG_BYTES).splitlines()))
    data: dict[str, Any] = {}
    for line, row in enumerate(rows, start=2):
        name, text = (row.get("parameter") or "").strip(), (row.get("value") or "").strip()
        if not name:
            raise ConfigError("empty parameter name", source=source, field=f"line {line}")
        value: Any = text
        if "|" in text:
            try:
                xs, ys = text.split("|")
                value = {"x": [float(v) for v in xs.split()], "y": [float(v) for v in ys.split()]}
            except ValueError:
                raise ConfigError(
                    f"line {line}: '{text}' is not 'x values | y values'", source=source, field=name
                ) from None
        elif text in ("True", "False"):
            value = text == "True"
        node = data
        *parents, leaf = name.split(".")
        for key in parents:
            node = node.setdefault(key, {})
        node[leaf] = value
    adapter: TypeAdapter[LoadingDeviceParams] = TypeAdapter(LoadingDeviceParams)
    try:
        return adapter.validate_python(data)
    except ValidationError as exc:
        problems = [(".".join(str(p) for p in e["loc"]), e["msg"]) for e in exc.errors()]
        raise ConfigError(
            problems[0][1], source=source, field=problems[0][0], problems=problems
        ) from exc
