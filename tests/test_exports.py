"""The one registry and what is generated from it: DBC, Modbus map, Zenoh keys, checks."""

from __future__ import annotations

import csv
import io
import json
import os
import re
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import cantools
import pytest
import yaml

from hilgw.cli import main
from hilgw.errors import ConfigError
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import bundled_dir, load_profile, resolve_profile
from hilgw.profile.schema import Profile

#: the lockstep frames, sent on demand (SYNC grants cycles, SYNC_DONE says they have run)
LOCKSTEP_FRAMES = ("SYNC", "SYNC_DONE")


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
        if message.name in LOCKSTEP_FRAMES:  # sent on demand in lockstep, not cyclic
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
    assert torque.unit == "kN·m" and torque.minimum == -2 and torque.maximum == 30
    assert torque.is_signed
    exhaust = next(s for m in db.messages for s in m.signals if s.name == "t_exhaust_01_c")
    assert "[thermocouple]" in str(exhaust.comment)
    mode = next(s for m in db.messages for s in m.signals if s.name == "loading_mode")
    assert {str(v) for v in mode.choices.values()} >= {"speed", "torque", "cubic"}
    commands = [m for m in db.messages if m.senders == ["CONTROLLER"] and m.name != "SYNC"]
    assert commands and all(any(s.name.endswith("_Counter") for s in m.signals) for m in commands)
    assert "GenMsgCycleTime" in dbc_path.read_text(encoding="cp1252")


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
    data = resolve_profile(bundled_dir("device_profiles") / "gpu12-hydrobrake.yaml").data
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


# -- the exports as third-party tools read them (cantools, canmatrix, mbpoll, JSON) --

VECTOR_DEFINITIONS = {
    "DBName": (None, "STRING"),
    "BusType": (None, "STRING"),
    "Baudrate": (None, "INT"),
    "GenMsgCycleTime": ("BO_", "INT"),
    "GenMsgSendType": ("BO_", "ENUM"),
    "GenSigStartValue": ("SG_", "FLOAT"),
}


def _frame_of(dbc_path: Path, name: str) -> int:
    db = cantools.database.load_file(str(dbc_path))
    return int(next(m.frame_id for m in db.messages if name in m.signal_tree))


def _signals(db: Any) -> dict[str, Any]:
    return {s.name: s for m in db.messages for s in m.signals}


def test_dbc_is_cp1252_with_engineering_units(dbc_path: Path) -> None:
    data = dbc_path.read_bytes()
    text = data.decode("cp1252")  # every byte is a cp1252 character
    assert "°C" in text and "kN·m" in text and "m³" in text
    assert b"\xc2\xb0" not in data and "Â" not in text  # no UTF-8 bytes read as cp1252
    with pytest.raises(UnicodeDecodeError):
        data.decode("utf-8")  # so it is not UTF-8 either: ° is one byte, 0xB0
    db = cantools.database.load_file(str(dbc_path))  # cantools' default: cp1252
    signals = _signals(db)
    assert signals["t_exhaust_01_c"].unit == "°C"
    assert signals["torque_knm"].unit == "kN·m"
    assert signals["accumulator_air_m3"].unit == "m³"
    assert "°C" in str(signals["t_brake_water_out_1_c"].comment)  # "limit ~70 °C"
    assert not any("Â" in str(s.comment) for s in signals.values())


def test_dbc_has_the_attributes_vector_tools_expect(
    dbc_path: Path, default_profile: Profile
) -> None:
    db = cantools.database.load_file(str(dbc_path))
    definitions = db.dbc.attribute_definitions
    for name, (kind, type_name) in VECTOR_DEFINITIONS.items():
        assert (definitions[name].kind, definitions[name].type_name) == (kind, type_name), name
    attributes = {name: a.value for name, a in db.dbc.attributes.items()}
    assert attributes["BusType"] == "CAN"
    assert attributes["Baudrate"] == default_profile.endpoints.can.bitrate
    assert attributes["DBName"] == "gpu12_hb"
    layout = build_artifacts(default_profile).can
    send_types = definitions["GenMsgSendType"].choices
    for message in db.messages:
        send_type = send_types[int(message.dbc.attributes["GenMsgSendType"].value)]
        if message.name in LOCKSTEP_FRAMES:
            assert send_type == "Spontaneous" and message.cycle_time is None
        else:
            frame = layout.frame(message.frame_id)
            assert send_type == "Cyclic"
            assert message.dbc.attributes["GenMsgCycleTime"].value == round(frame.cycle_ms)
        for signal in message.signals:
            assert "GenSigStartValue" in signal.dbc.attributes, signal.name
    registry = build_artifacts(default_profile).registry
    signals = _signals(db)
    for spec in registry.group("command"):  # a command starts at its default's code
        assert signals[spec.name].raw_initial == spec.conversion.to_raw(spec.params.default)


def test_every_message_and_signal_has_a_comment(dbc_path: Path) -> None:
    db = cantools.database.load_file(str(dbc_path))
    for message in db.messages:
        assert message.comment and len(message.comment) > 20, message.name
        direction = "CONTROLLER -> HILGW" if message.senders == ["CONTROLLER"] else "HILGW ->"
        assert direction in message.comment, message.name
        for signal in message.signals:
            assert signal.comment and len(signal.comment) > 20, signal.name


@pytest.mark.parametrize(
    ("name", "width", "wraps"),
    [
        ("gateway_cycle", 32, "4294967295 + 1 wraps to 0"),
        ("gateway_overruns", 16, "65535 + 1 wraps to 0"),
        ("gateway_rejected_commands", 16, "65535 + 1 wraps to 0"),
        ("heartbeat", 8, "255 + 1 wraps to 0"),
        ("CMD_100_Counter", 4, "15 + 1 wraps to 0"),
    ],
)
def test_counters_state_their_width_and_wrap(
    dbc_path: Path, name: str, width: int, wraps: str
) -> None:
    signal = _signals(cantools.database.load_file(str(dbc_path)))[name]
    assert signal.length == width
    assert f"{width}-bit unsigned" in str(signal.comment) and wraps in str(signal.comment)


def test_the_rolling_counter_comment_states_the_gateways_rule(dbc_path: Path) -> None:
    comment = str(_signals(cantools.database.load_file(str(dbc_path)))["CMD_100_Counter"].comment)
    assert "+1 per frame, wraps" not in comment  # the old, wrong, rule
    for part in ("per frame ID", "counter_repeat", "1 .. 7 is accepted", "counter_jump", "160 ms"):
        assert part in comment, part


@pytest.mark.parametrize(
    ("name", "choices"),
    [
        ("governor_mode", {0: "off", 1: "angle", 2: "n_t", 3: "power"}),
        ("loading_mode", {0: "off", 1: "speed", 2: "torque", 3: "power", 4: "cubic", 5: "valves"}),
        ("gateway_time_mode", {0: "fast", 1: "realtime", 2: "lockstep"}),
        ("start", {0: "idle", 1: "request"}),
        ("trip_reset", {0: "idle", 1: "request"}),
        ("flame_detected_1", {0: "inactive", 1: "active"}),
        ("protection_tripped", {0: "inactive", 1: "active"}),
    ],
)
def test_enumerated_signals_have_value_tables(
    dbc_path: Path, name: str, choices: dict[int, str]
) -> None:
    signal = _signals(cantools.database.load_file(str(dbc_path)))[name]
    assert {k: str(v) for k, v in signal.choices.items()} == choices
    assert f"VAL_ {_frame_of(dbc_path, name)} {name} " in dbc_path.read_text(encoding="cp1252")


def test_every_enumerated_channel_has_a_value_table(
    dbc_path: Path, default_profile: Profile
) -> None:
    signals = _signals(cantools.database.load_file(str(dbc_path)))
    registry = build_artifacts(default_profile).registry
    for spec in registry.on("can", "scp", "discrete", "command"):
        params = spec.params
        enumerated = spec.group == "discrete" or getattr(params, "kind", "") in (
            "enum",
            "discrete",
        )
        if enumerated:
            assert signals[spec.name].choices, spec.name


def test_a_live_frame_decodes_to_value_names(dbc_path: Path) -> None:
    import can

    from hilgw.launch import build_gateway
    from livegateway import Running

    channel = f"exports-{os.getpid()}"
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=channel,
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        opcua_port=-1,
    )
    db = cantools.database.load_file(str(dbc_path))
    mode_frame = next(m for m in db.messages if "gateway_time_mode" in m.signal_tree)
    tripped_frame = next(m for m in db.messages if "protection_tripped" in m.signal_tree)
    wanted = {mode_frame.frame_id, tripped_frame.frame_id}
    decoded: dict[int, dict[str, Any]] = {}
    with Running(gateway), can.Bus(interface="virtual", channel=channel) as bus:
        deadline = time.monotonic() + 10.0
        while set(decoded) != wanted and time.monotonic() < deadline:
            message = bus.recv(timeout=0.5)
            if message is not None and message.arbitration_id in wanted:
                decoded[message.arbitration_id] = db.decode_message(
                    message.arbitration_id, message.data
                )
    assert set(decoded) == wanted
    assert str(decoded[mode_frame.frame_id]["gateway_time_mode"]) == "realtime"
    assert str(decoded[tripped_frame.frame_id]["protection_tripped"]) == "inactive"


def _canmatrix_view(matrix: Any) -> dict[str, Any]:
    """What canmatrix read: frames and signals by name, with what cantools also gives."""
    view: dict[str, Any] = {}
    for frame in matrix.frames:
        view[frame.name] = (
            frame.arbitration_id.id,
            frame.size,
            frame.cycle_time,
            frame.attributes.get("GenMsgSendType"),
            frame.comment,
            {
                s.name: (
                    s.start_bit,
                    s.size,
                    float(s.factor),
                    float(s.offset),
                    s.is_signed,
                    s.is_little_endian,
                    float(s.min),
                    float(s.max),
                    s.unit,
                    {int(k): v for k, v in s.values.items()},
                    s.comment,
                    float(s.attributes.get("GenSigStartValue", s.initial_value)),
                )
                for s in frame.signals
            },
        )
    return view


def test_canmatrix_reads_what_cantools_reads(dbc_path: Path) -> None:
    import canmatrix.formats

    matrix = canmatrix.formats.loadp_flat(str(dbc_path), dbcImportEncoding="cp1252")
    assert matrix.attributes["BusType"] == "CAN"
    assert int(matrix.attributes["Baudrate"]) == 500000
    assert matrix.attributes["DBName"] == "gpu12_hb"
    view = _canmatrix_view(matrix)
    db = cantools.database.load_file(str(dbc_path))
    assert set(view) == {m.name for m in db.messages}
    for message in db.messages:
        frame_id, size, cycle_time, send_type, comment, signals = view[message.name]
        assert (frame_id, size, comment) == (message.frame_id, message.length, message.comment)
        assert cycle_time == (message.cycle_time or 0), message.name
        assert send_type == ("Spontaneous" if message.name in LOCKSTEP_FRAMES else "Cyclic")
        assert set(signals) == {s.name for s in message.signals}
        for signal in message.signals:
            (
                start,
                length,
                factor,
                offset,
                signed,
                little,
                low,
                high,
                unit,
                values,
                text,
                initial,
            ) = signals[signal.name]
            assert (start, length, signed, little) == (
                signal.start,
                signal.length,
                signal.is_signed,
                True,
            ), signal.name
            assert factor == pytest.approx(signal.scale) and offset == pytest.approx(signal.offset)
            assert (low, high) == (pytest.approx(signal.minimum), pytest.approx(signal.maximum))
            assert unit == (signal.unit or "") and text == signal.comment, signal.name
            assert values == {k: str(v) for k, v in (signal.choices or {}).items()}
            assert initial == signal.raw_initial, signal.name


def test_canmatrix_round_trips_the_dbc_without_loss(dbc_path: Path, tmp_path: Path) -> None:
    import canmatrix.formats

    matrix = canmatrix.formats.loadp_flat(str(dbc_path), dbcImportEncoding="cp1252")
    again = tmp_path / "again.dbc"
    with again.open("wb") as out:
        canmatrix.formats.dump(matrix, out, "dbc", dbcExportEncoding="cp1252")
    reloaded = canmatrix.formats.loadp_flat(str(again), dbcImportEncoding="cp1252")
    assert _canmatrix_view(reloaded) == _canmatrix_view(matrix)
    assert reloaded.attributes == matrix.attributes
    db = cantools.database.load_file(str(again))  # and cantools reads canmatrix's DBC
    assert _signals(db)["torque_knm"].unit == "kN·m"
    assert {str(v) for v in _signals(db)["loading_mode"].choices.values()} >= {"cubic"}


@pytest.fixture(scope="module")
def modbus_rows(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, str]]:
    path = tmp_path_factory.mktemp("modbus") / "map.csv"
    assert main(["profile", "export-modbus-map", "-o", str(path)]) == 0
    return list(csv.DictReader(io.StringIO(path.read_text(encoding="utf-8"))))


def test_modbus_csv_has_every_register_of_the_live_map(
    modbus_rows: list[dict[str, str]], default_profile: Profile
) -> None:
    from hilgw.endpoints.modbus.register_map import FUNCTION_CODES, REGISTER_OFFSET

    rows = {row["name"]: row for row in modbus_rows}
    register_map = build_artifacts(default_profile).modbus
    assert len(rows) == len(register_map.entries) == len(modbus_rows)
    for entry in register_map.entries:
        row = rows[entry.channel.name]
        assert (row["table"], int(row["address"]), row["type"], int(row["words"])) == (
            entry.table,
            entry.address,
            entry.data_type,
            entry.words,
        )
        assert int(row["register"]) == REGISTER_OFFSET[entry.table] + entry.address
        assert int(row["ref"]) == entry.address + 1
        assert row["read_fc"] == FUNCTION_CODES[entry.table][0]
        assert bool(row["write_fc"]) == (row["rw"] == "RW")
        assert f"-r {entry.address + 1} " in row["mbpoll"]
    assert rows["loading_mode"]["values"].split(";")[4] == "4=cubic"
    assert rows["gateway_time_mode"]["values"] == "0=fast;1=realtime;2=lockstep"
    assert "65535 + 1 wraps to 0" in rows["gateway_overruns"]["description"]
    assert float(rows["gateway_cycle"]["max"]) == 4294967295


def test_mbpoll_reads_an_entry_with_the_csvs_arguments(
    modbus_rows: list[dict[str, str]],
) -> None:
    from hilgw.endpoints.modbus.endpoint import ModbusEndpoint
    from hilgw.launch import build_gateway
    from livegateway import Running

    mbpoll = shutil.which("mbpoll")
    if mbpoll is None:
        pytest.fail(
            "mbpoll is not installed (Debian package mbpoll): the third-party test needs it"
        )
    gateway = build_gateway(
        None,
        controller="external",
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"exports-mb-{os.getpid()}",
        socketcand_port=0,
        modbus_port=0,
        zenoh_listen="off",
        opcua_port=-1,
    )
    modbus = next(e for e in gateway.endpoints if isinstance(e, ModbusEndpoint))
    row = next(r for r in modbus_rows if r["name"] == "gateway_time_mode")
    arguments = [*row["mbpoll"].split(), "127.0.0.1"]
    with Running(gateway):
        assert gateway.run_on_cycle(lambda: None, 10.0)
        time.sleep(0.3)  # the 10 Hz channel sampled and published
        result = subprocess.run(
            [mbpoll, "-m", "tcp", "-p", str(modbus.port), "-1", "-o", "2", *arguments],
            capture_output=True,
            text=True,
            timeout=15,
            check=False,
        )
    assert result.returncode == 0, result.stdout + result.stderr
    values = re.findall(r"^\[(\d+)\]:\s+(\S+)", result.stdout, re.M)
    assert values == [(row["ref"], "1")], result.stdout  # 1 = realtime, in the values column


def test_zenoh_keys_json_describes_every_key(tmp_path: Path, default_profile: Profile) -> None:
    from hilgw.endpoints.zenoh.keys import build_keys

    path = tmp_path / "keys.json"
    assert main(["profile", "export-zenoh-keys", "-o", str(path)]) == 0
    doc = json.loads(path.read_text(encoding="utf-8"))
    artifacts = build_artifacts(default_profile)
    entries, problems = build_keys(
        artifacts.registry, default_profile.endpoints.zenoh, default_profile.bench.id
    )
    assert not problems
    described = {row["key"]: row for row in doc["keys"]}
    assert len(described) == len(doc["keys"])
    for entry in entries:
        row = described[entry.key]
        assert row["kind"] == entry.kind and row["payload"] in doc["payloads"], entry.key
        assert row["description"] or entry.channel is not None, entry.key
        if entry.channel is not None:
            spec = entry.channel
            assert row["range"] == [spec.low, spec.high] and row["unit"] == spec.unit
            assert row["rate_hz"] == spec.rate_hz
    root = "hilgw/gpu12-hb"
    assert described[f"{root}/scp/torque_knm"]["payload"] == "scp_sample"
    assert described[f"{root}/rcp/acc_gg_1_g"]["payload"] == "rcp_block"
    assert described[f"{root}/cmd/loading_mode"]["values"]["4"] == "cubic"
    assert described[f"{root}/latest/**"]["kind"] == "queryable"
    assert doc["payloads"]["scp_sample"]["struct"] == "<BBddiH"
    assert "ft_overspeed" in doc["status_record"]["trip_cause"]["values"]
    assert "bench_state" in doc["status_record"]["fields"]
    assert doc["status_record"]["bench_state"]["values"][3] == "tripped"
    assert described[f"{root}/scp/overview"]["payload"] == "snapshot"
    text_json = main(
        ["profile", "export-zenoh-keys", "--format", "json", "-o", str(tmp_path / "k")]
    )
    assert text_json == 0 and json.loads((tmp_path / "k").read_text())["keys"] == doc["keys"]


def test_gateway_counters_wrap_at_their_channels_width(default_profile: Profile) -> None:
    from hilgw.runtime.gateway import Gateway

    gateway = Gateway(default_profile, controller="external")
    gateway.clock.stats.overruns = 65535
    assert gateway.status_quantities()["gateway_overruns"] == 65535
    gateway.clock.stats.overruns = 65536 + 7
    assert gateway.status_quantities()["gateway_overruns"] == 7
    assert gateway.status().overruns == 65536 + 7  # the status record keeps the full count


def test_the_controller_reads_the_exported_cp1252_dbc(tmp_path: Path) -> None:
    """``hilgw controller --dbc`` takes what ``export-dbc`` wrote (cp1252, not UTF-8)."""
    import argparse

    from hilgw.cli.controller import _can_link

    path = tmp_path / "bench.dbc"
    assert main(["profile", "export-dbc", "-o", str(path)]) == 0
    with pytest.raises(UnicodeDecodeError):
        path.read_bytes().decode("utf-8")
    args = argparse.Namespace(
        dbc=path, interface="virtual", channel=f"hilgw-dbc-{os.getpid()}", profile=None
    )
    link = _can_link(args)
    try:
        units = {s.unit for m in link.db.messages for s in m.signals}
        assert "°C" in units and "kN·m" in units
        assert link.tx and link.rx  # command frames to send, measurement frames to read
    finally:
        link.bus.shutdown()
