"""Fault kinds are one discriminated union: the README's fault table lists exactly its kinds
and each kind's parameters, every kind validates and starts from its own class, and a
device fault on a bench whose device lacks the switch is refused before the run."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, get_args

import pytest
from pydantic import ValidationError

from hilgw.endpoints.faults import BusFault, BusFaultKind
from hilgw.errors import ScenarioError
from hilgw.plant.faults import BrakeFaults
from hilgw.plant.loads.hydraulic_brake_params import HydraulicBrakeParams
from hilgw.profile.loader import load_profile
from hilgw.runtime.bench import Bench
from hilgw.scenarios.fault_specs import (
    BUS_KINDS,
    FAULT_KINDS,
    PLANT_KINDS,
    SENSOR_KINDS,
    BusFaultSpec,
    ChannelFaultSpec,
    FaultSpec,
    PlantFaultSpec,
)
from hilgw.scenarios.plant_switch import PlantFaultSwitch

README = Path(__file__).resolve().parents[1] / "README.md"
BACKTICKED = re.compile(r"`([^`]*)`")
IDENTIFIER = re.compile(r"[a-z_][a-z0-9_]*")


def _names(text: str) -> list[str]:
    """The backticked identifiers of ``text``."""
    return [name for name in BACKTICKED.findall(text) if IDENTIFIER.fullmatch(name)]


def _kinds_cell(cell: str) -> dict[str, set[str]]:
    """kind -> its parameters, from a row's kinds cell: a kind is a backticked name outside
    parentheses, its parameters the backticked names in the parentheses that follow it."""
    kinds: dict[str, set[str]] = {}
    depth, last, k = 0, "", 0
    while k < len(cell):
        char = cell[k]
        if char == "(":
            depth += 1
        elif char == ")":
            depth -= 1
        elif char == "`":
            end = cell.index("`", k + 1)
            name = cell[k + 1 : end]
            if IDENTIFIER.fullmatch(name):
                if depth == 0:
                    last = name
                    kinds[name] = set()
                elif last:
                    kinds[last].add(name)
            k = end
        k += 1
    return kinds


def _readme_table() -> dict[str, tuple[set[str], dict[str, set[str]]]]:
    """layer -> (its fields, {kind: parameters}) from the README's fault table."""
    lines = README.read_text(encoding="utf-8").splitlines()
    start = lines.index("| layer | kinds (parameters) |")
    table: dict[str, tuple[set[str], dict[str, set[str]]]] = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        layer_cell, kinds_cell = (cell.strip() for cell in line.strip("|").split("|"))
        table[layer_cell.split()[0]] = (set(_names(layer_cell)), _kinds_cell(kinds_cell))
    return table


LAYERS = {"sensor": ChannelFaultSpec, "bus": BusFaultSpec, "plant": PlantFaultSpec}


def test_the_readme_table_lists_exactly_the_union_kinds() -> None:
    table = _readme_table()
    assert set(table) == set(LAYERS)
    readme_kinds = [kind for _, kinds in table.values() for kind in kinds]
    assert sorted(readme_kinds) == sorted(FAULT_KINDS)
    assert len(readme_kinds) == len(set(readme_kinds))


@pytest.mark.parametrize("layer", sorted(LAYERS))
def test_the_readme_table_names_each_layer_fields(layer: str) -> None:
    fields, kinds = _readme_table()[layer]
    assert fields == set(LAYERS[layer].layer_fields)
    assert all(issubclass(FAULT_KINDS[kind], LAYERS[layer]) for kind in kinds)


@pytest.mark.parametrize("kind", sorted(FAULT_KINDS))
def test_the_readme_table_names_each_kind_parameters(kind: str) -> None:
    documented = {k: p for _, kinds in _readme_table().values() for k, p in kinds.items()}
    assert documented[kind] == set(FAULT_KINDS[kind].parameters()), kind


def test_the_kind_lists_come_from_the_union() -> None:
    assert set(SENSOR_KINDS) | set(BUS_KINDS) | set(PLANT_KINDS) == set(FAULT_KINDS)
    assert set(BUS_KINDS) == set(get_args(BusFaultKind))  # every endpoint kind is specified
    for kinds, layer in ((SENSOR_KINDS, "sensor"), (BUS_KINDS, "bus"), (PLANT_KINDS, "plant")):
        assert {FAULT_KINDS[kind].layer for kind in kinds} == {layer}


def _minimal(kind: str) -> dict[str, Any]:
    """The smallest valid fault of ``kind``: its layer's target and its required parameters."""
    spec = FAULT_KINDS[kind]
    data: dict[str, Any] = {"id": f"f-{kind}", "kind": kind}
    if issubclass(spec, ChannelFaultSpec):
        data["channels"] = ["n_t_pickup_1_rpm"]
    if issubclass(spec, BusFaultSpec):
        data["endpoint"] = "can"
    for name in spec.required_parameters():  # a number, or a name (a device's switch)
        data[name] = "a_switch" if spec.model_fields[name].annotation is str else 0.5
    return data


@pytest.mark.parametrize("kind", sorted(FAULT_KINDS))
def test_a_fault_validates_as_its_kind_class(kind: str) -> None:
    spec = FaultSpec.model_validate(_minimal(kind))
    assert type(spec) is FAULT_KINDS[kind]
    assert spec.kind == kind and spec.layer == FAULT_KINDS[kind].layer


@pytest.mark.parametrize(
    "kind", [k for k in sorted(FAULT_KINDS) if FAULT_KINDS[k].required_parameters()]
)
def test_a_required_parameter_is_required(kind: str) -> None:
    data = _minimal(kind)
    missing = FAULT_KINDS[kind].required_parameters()[0]
    del data[missing]
    with pytest.raises(ValidationError, match=f"needs {missing}"):
        FaultSpec.model_validate(data)


@pytest.mark.parametrize(
    ("kind", "severity", "ok"),
    [
        ("cavitation", 1.0, True),
        ("cavitation", 1.01, False),
        ("compressor_fouling", 0.99, True),
        ("compressor_fouling", 1.0, False),
        ("hung_start", 1.0, True),
        ("hung_start", 1.5, False),
        ("hot_start", 2.0, True),
        ("hot_start", 0.0, False),
    ],
)
def test_severities_have_their_kind_range(kind: str, severity: float, ok: bool) -> None:
    data = {"id": "f", "kind": kind, "severity": severity}
    if ok:
        FaultSpec.model_validate(data)
    else:
        with pytest.raises(ValidationError) as caught:
            FaultSpec.model_validate(data)
        assert caught.value.errors()[0]["loc"] == ("severity",)


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"id": "d", "kind": "drop", "endpoint": "can"}, BusFault("drop")),
        (
            {"id": "d", "kind": "delay", "endpoint": "zenoh", "delay_s": 0.2, "seed": 3},
            BusFault("delay", delay_s=0.2, seed=3),
        ),
        (
            {"id": "e", "kind": "exception", "endpoint": "modbus", "targets": ["a"]},
            BusFault("exception", targets=frozenset({"a"}), exception_code=4),
        ),
        (
            {"id": "r", "kind": "drop", "endpoint": "can", "direction": "rx", "probability": 0.5},
            BusFault("drop", direction="rx", probability=0.5),
        ),
    ],
)
def test_a_bus_kind_builds_its_bus_fault(data: dict[str, Any], expected: BusFault) -> None:
    spec = FaultSpec.model_validate(data)
    assert isinstance(spec, BusFaultSpec)
    built = spec.bus_fault()
    assert (built.kind, built.targets, built.direction, built.probability) == (
        expected.kind,
        expected.targets,
        expected.direction,
        expected.probability,
    )
    assert (built.delay_s, built.exception_code, built.seed) == (
        expected.delay_s,
        expected.exception_code,
        expected.seed,
    )


@pytest.fixture(scope="module")
def dc_bench() -> Bench:
    return Bench(load_profile("gpu12-dcgen"))


@pytest.mark.parametrize(
    "data",
    [
        {"kind": "water_supply_loss"},
        {"kind": "cavitation", "severity": 0.5},
        {"kind": "load_cell_drift", "rate_per_s": 1.0},
        {"kind": "inlet_valve_stuck"},
    ],
)
def test_a_brake_fault_is_refused_on_a_generator_bench(
    dc_bench: Bench, data: dict[str, Any]
) -> None:
    spec = FaultSpec.model_validate({"id": "f", **data})
    assert isinstance(spec, PlantFaultSpec)
    problem = PlantFaultSwitch(dc_bench).problem(spec)
    assert problem is not None
    assert f"'{spec.kind}'" in problem and "DcGenerator" in problem and spec.switch in problem


def test_an_engine_fault_acts_on_any_bench(dc_bench: Bench) -> None:
    switch = PlantFaultSwitch(dc_bench)
    spec = FaultSpec.model_validate({"id": "f", "kind": "compressor_fouling", "severity": 0.1})
    assert isinstance(spec, PlantFaultSpec)
    assert switch.problem(spec) is None
    switch.turn_on(spec, 0.0)
    assert dc_bench.plant.faults.fouling_power_loss == 0.1
    switch.turn_off(spec)
    assert dc_bench.plant.faults.healthy


def test_cavitation_severity_is_mapped_by_the_brake() -> None:
    bench = Bench(load_profile("gpu12-hydrobrake"))
    switch = PlantFaultSwitch(bench)
    spec = FaultSpec.model_validate({"id": "c", "kind": "cavitation", "severity": 0.5})
    assert isinstance(spec, PlantFaultSpec)
    switch.turn_on(spec, 0.0)
    brake = bench.plant.device_faults
    params = bench.profile.loading_device
    assert isinstance(brake, BrakeFaults) and isinstance(params, HydraulicBrakeParams)
    span_kpa = params.accumulator.pressure_set_kpa - params.cavitation_collapse_kpa
    assert brake.cavitation_kpa == pytest.approx(0.5 * span_kpa)
    switch.turn_off(spec)
    assert brake.healthy


def test_an_unknown_kind_is_reported_at_kind() -> None:
    with pytest.raises(ValidationError) as caught:
        FaultSpec.model_validate({"id": "f", "kind": "melt"})
    (error,) = caught.value.errors()
    assert error["loc"] == ("kind",) and "'stuck_at'" in error["msg"]


def test_a_scenario_error_is_raised_for_a_bus_fault_without_its_endpoint() -> None:
    class NoEndpoints:
        def endpoint(self, kind: str) -> None:
            return None

        def endpoint_kinds(self) -> list[str]:
            return []

    spec = FaultSpec.model_validate({"id": "b", "kind": "stale", "endpoint": "modbus"})
    with pytest.raises(ScenarioError, match="needs the modbus endpoint; this run has none"):
        spec.check(NoEndpoints(), "faults.0")  # type: ignore[arg-type]


def test_a_scenario_brake_fault_on_a_generator_bench_names_its_field(dc_bench: Bench) -> None:
    class Sites:
        plant = PlantFaultSwitch(dc_bench)

    spec = FaultSpec.model_validate({"id": "w", "kind": "water_supply_loss"})
    with pytest.raises(
        ScenarioError, match="needs a loading device with a water_supply_lost"
    ) as caught:
        spec.check(Sites(), "steps.2.inject.0")  # type: ignore[arg-type]
    assert caught.value.field == "steps.2.inject.0"
