"""The one registry and what is generated from it: DBC, Modbus map, Zenoh keys, checks."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import cantools
import pytest
import yaml

from hilgw.cli import main
from hilgw.errors import ConfigError
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import bundled_dir, load_profile
from hilgw.profile.schema import Profile


@pytest.fixture(scope="module")
def dbc_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("dbc") / "bench.dbc"
    assert main(["profile", "export-dbc", "-o", str(path)]) == 0
    return path


def test_default_bench_has_about_200_scp_signals_and_24_rcp(default_profile: Profile) -> None:
    registry = build_artifacts(default_profile).registry
    scp = len(registry.group("scp", "discrete"))
    assert 180 <= scp <= 220
    assert len(registry.group("rcp")) == 24
    commands = {c.name for c in registry.group("command")}
    assert {
        "a_diz_deg",
        "brake_inlet_valve_cmd",
        "brake_outlet_valve_cmd",
        "loading_mode",
        "speed_setpoint_rpm",
        "start",
        "stop",
        "trip_reset",
        "heartbeat",
    } <= commands


def test_profile_check_cli_reports_ok(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["profile", "check"]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "24 RCP channels" in out and "bus load" in out


def test_every_channel_round_trips_through_the_dbc(
    dbc_path: Path, default_profile: Profile
) -> None:
    db = cantools.database.load_file(str(dbc_path))
    registry = build_artifacts(default_profile).registry
    in_dbc = {s.name for m in db.messages for s in m.signals}
    for spec in registry.group("scp", "discrete", "command"):
        assert spec.name in in_dbc, spec.name
    for message in db.messages:
        if message.name == "SYNC":  # sent on demand in lockstep, not cyclic
            continue
        assert message.cycle_time and message.cycle_time > 0
        assert message.senders and all(s.receivers for s in message.signals)
        assert not message.is_extended_frame
        for point in ("min", "max", "step"):
            values: dict[str, Any] = {}
            for signal in message.signals:
                low = signal.minimum if signal.minimum is not None else 0
                high = signal.maximum if signal.maximum is not None else 0
                value = {"min": low, "max": high, "step": low + signal.scale}[point]
                values[signal.name] = value
            decoded = message.decode(message.encode(values, scaling=True), decode_choices=False)
            for name, value in values.items():
                signal = message.get_signal_by_name(name)
                assert decoded[name] == pytest.approx(value, abs=signal.scale / 2 + 1e-9), name


def test_dbc_carries_units_ranges_and_comments(dbc_path: Path) -> None:
    db = cantools.database.load_file(str(dbc_path))
    torque = next(s for m in db.messages for s in m.signals if s.name == "torque_knm")
    assert torque.unit == "kN*m" and torque.minimum == -2 and torque.maximum == 30
    assert torque.is_signed
    exhaust = next(s for m in db.messages for s in m.signals if s.name == "t_exhaust_01_c")
    assert "[thermocouple]" in str(exhaust.comment)
    mode = next(s for m in db.messages for s in m.signals if s.name == "loading_mode")
    assert {str(v) for v in mode.choices.values()} >= {"speed", "torque", "cubic"}
    commands = [m for m in db.messages if m.senders == ["CONTROLLER"] and m.name != "SYNC"]
    assert commands and all(any(s.name.endswith("_Counter") for s in m.signals) for m in commands)
    assert "GenMsgCycleTime" in dbc_path.read_text()


def test_modbus_map_csv_and_markdown(tmp_path: Path, default_profile: Profile) -> None:
    csv_path, md_path = tmp_path / "map.csv", tmp_path / "map.md"
    assert main(["profile", "export-modbus-map", "-o", str(csv_path)]) == 0
    assert main(["profile", "export-modbus-map", "-o", str(md_path)]) == 0
    rows = list(csv.DictReader(io.StringIO(csv_path.read_text())))
    assert {
        "address",
        "register",
        "rw",
        "words",
        "type",
        "unit",
        "scale",
        "min",
        "max",
        "description",
    } <= set(rows[0])
    used: set[tuple[str, int]] = set()
    for row in rows:
        for w in range(int(row["words"])):
            key = (row["table"], int(row["address"]) + w)
            assert key not in used
            used.add(key)
    torque = next(r for r in rows if r["name"] == "torque_knm")
    assert (torque["table"], torque["type"], torque["words"], torque["rw"]) == (
        "input_register",
        "float32",
        "2",
        "R",
    )
    assert int(torque["register"]) == 30001 + int(torque["address"])
    valve = next(r for r in rows if r["name"] == "brake_outlet_valve_cmd")
    assert (valve["table"], valve["rw"]) == ("holding_register", "RW")
    assert next(r for r in rows if r["name"] == "trip_reset")["table"] == "coil"
    assert next(r for r in rows if r["name"] == "flame_detected_1")["table"] == "discrete_input"
    assert "high word first (ABCD)" in md_path.read_text()


def test_zenoh_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["profile", "export-zenoh-keys"]) == 0
    keys = [line.split("\t")[0] for line in capsys.readouterr().out.splitlines()]
    assert "hilgw/gpu12-hb/scp/torque_knm" in keys
    assert "hilgw/gpu12-hb/rcp/acc_gg_1_g" in keys
    assert "hilgw/gpu12-hb/cmd/speed_setpoint_rpm" in keys
    assert "hilgw/gpu12-hb/status" in keys and "hilgw/gpu12-hb/events" in keys
    assert len(keys) == len(set(keys))


def test_profile_schema_is_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["profile", "schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert {"bench", "engine", "acquisition", "endpoints"} <= set(schema["properties"])


def _profile_with(tmp_path: Path, edit: Any) -> Path:
    data = yaml.safe_load((bundled_dir("device_profiles") / "gpu12-hydrobrake.yaml").read_text())
    edit(data)
    path = tmp_path / "edited.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _scp(data: dict[str, Any], name: str) -> dict[str, Any]:
    return next(c for c in data["acquisition"]["scp"] if c["name"] == name)


def _place(data: dict[str, Any], name: str, **placement: Any) -> None:
    _scp(data, name).update(placement)


@pytest.mark.parametrize(
    ("edit", "field", "message"),
    [
        (
            lambda d: (
                _place(d, "torque_knm", modbus={"address": 10}),
                _place(d, "power_kw", modbus={"address": 11}),
            ),
            "acquisition.scp",
            "overlaps",
        ),
        (
            lambda d: (
                _place(d, "torque_knm", can={"frame_id": 0x300, "start_bit": 0}),
                _place(d, "power_kw", can={"frame_id": 0x300, "start_bit": 8}),
            ),
            "acquisition.scp",
            "overlaps",
        ),
        (
            lambda d: (
                _place(d, "torque_knm", can={"frame_id": 0x300, "start_bit": 0}),
                d["acquisition"]["commands"][0].update(can={"frame_id": 0x300, "start_bit": 16}),
            ),
            "acquisition.commands",
            "mixes measurements and commands",
        ),
        (
            lambda d: _place(d, "torque_knm", zenoh={"key": "hilgw/*/torque"}),
            "acquisition.scp",
            "wildcard",
        ),
        (
            lambda d: d["endpoints"]["can"].update(bitrate=50000),
            "endpoints.can.bitrate",
            "exceeds max_bus_load",
        ),
        (
            lambda d: _scp(d, "torque_knm").update(encoding={"bits": 8, "resolution": 0.01}),
            "acquisition.scp",
            "not the range",
        ),
        (
            lambda d: _scp(d, "torque_knm").update(quantity="torque_kNm"),
            "acquisition.scp",
            "unknown quantity 'torque_kNm'",
        ),
        (
            lambda d: _scp(d, "power_kw").update(name="torque_knm"),
            "acquisition.scp",
            "duplicate channel name",
        ),
    ],
)
def test_check_names_file_field_and_problem(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], edit: Any, field: str, message: str
) -> None:
    path = _profile_with(tmp_path, edit)
    with pytest.raises(ConfigError) as caught:
        build_artifacts(load_profile(path), str(path)).raise_problems(str(path))
    assert any(f.startswith(field) and message in m for f, m in caught.value.problems), (
        caught.value.problems
    )
    assert main(["profile", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and message in err


def test_check_reports_every_problem_at_once(tmp_path: Path) -> None:
    def edit(d: dict[str, Any]) -> None:
        _place(d, "torque_knm", zenoh={"key": "a//b"})
        d["endpoints"]["can"]["bitrate"] = 50000

    path = _profile_with(tmp_path, edit)
    with pytest.raises(ConfigError) as caught:
        build_artifacts(load_profile(path), str(path)).raise_problems(str(path))
    assert len(caught.value.problems) == 2
