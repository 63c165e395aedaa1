"""An EDS-like description of a bench's Zenoh keys, as JSON (pure: no session).

``hilgw profile export-zenoh-keys -o keys.json`` (or ``--format json``) writes it: every
key of :func:`hilgw.endpoints.zenoh.keys.build_keys` with its kind (publication,
subscription, queryable), its payload format (the codec's magic byte and ``struct``
layout, or JSON / text), and for a channel its unit, range, rate, description, value names
(enumerations) and index in the snapshot; the fixed keys (``status``, ``events``,
``op``, ``meta/*``, ``latest/**``, ``scp/snapshot``) and the ``cmd`` key that sets several
commands at once; the payload formats themselves and the status bits of a reading.
"""

from __future__ import annotations

import json
from dataclasses import fields
from typing import Any

from hilgw.channels import status as status_bits
from hilgw.channels.registry import ChannelSpec
from hilgw.channels.value_tables import BENCH_STATES
from hilgw.endpoints.zenoh.codec import (
    MAX_OPERATOR_CHARS,
    RCP_HEADER,
    SCP_FORMAT,
    SNAPSHOT_HEADER,
    VERSION,
)
from hilgw.endpoints.zenoh.keys import KeyEntry, bench_root
from hilgw.endpoints.zenoh.kind import ZenohKeys
from hilgw.profile.artifacts import ProfileArtifacts
from hilgw.profile.schema import Profile

FORMAT_NAME = "hilgw-zenoh-keys"
FORMAT_VERSION = 1

PAYLOADS: dict[str, dict[str, Any]] = {
    "scp_sample": {
        "magic": "S",
        "version": VERSION,
        "struct": SCP_FORMAT.format,
        "size": SCP_FORMAT.size,
        "fields": ["magic u8", "version u8", "time_s f64", "value f64", "counts i32", "status u16"],
        "byte_order": "little",
    },
    "snapshot": {
        "magic": "N",
        "version": VERSION,
        "struct": SNAPSHOT_HEADER.format + " then <{n}d <{n}H",
        "size": f"{SNAPSHOT_HEADER.size} + 10 * n",
        "fields": [
            "magic u8",
            "version u8",
            "time_s f64",
            "n u32",
            "value f64[n]",
            "status u16[n]",
        ],
        "byte_order": "little",
        "order": "the channels' snapshot_index (and meta/channels')",
    },
    "rcp_block": {
        "magic": "R",
        "version": VERSION,
        "struct": RCP_HEADER.format + " then unit (UTF-8, len bytes), <{n}f",
        "size": f"{RCP_HEADER.size} + len(unit) + 4 * n",
        "fields": [
            "magic u8",
            "version u8",
            "sequence u64 (the channel's blocks from 0; a gap is a lost block)",
            "start_time_s f64",
            "sample_period_s f64",
            "n u32",
            "len(unit) u8",
            "unit UTF-8",
            "samples f32[n]",
        ],
        "byte_order": "little",
    },
    "command_text": {
        "encoding": "UTF-8",
        "text": "the value in decimal (6500, 0.25); out of range or not one of an "
        "enumeration's values: refused",
    },
    "commands_json": {
        "encoding": "JSON",
        "text": 'an object of command names and numbers ({"loading_mode": 1, '
        '"speed_setpoint_rpm": 6500}), applied at one cycle boundary',
    },
    "status_json": {"encoding": "JSON", "text": "the status record (fields below)"},
    "events_json": {"encoding": "JSON", "text": "one gateway event (watchdog, mode, protection)"},
    "operator_json": {
        "encoding": "JSON",
        "request": '{"operator": NAME, "action": "command" | "trip_reset" | "scenario_stop", '
        '"values": {COMMAND: NUMBER}}',
        "reply": '{"accepted": true, "text": ...} or {"accepted": false, "reason": ...}',
        "max_operator_chars": MAX_OPERATOR_CHARS,
    },
    "metadata_json": {"encoding": "JSON", "text": "the reply of a meta/ queryable"},
}
STATUS_BITS = {
    str(status_bits.STATUS_FAULT_LOW): "fault_low: NE43 loop current below 3.6 mA",
    str(status_bits.STATUS_FAULT_HIGH): "fault_high: NE43 loop current above 21 mA",
    str(status_bits.STATUS_SATURATED): "saturated: the ADC or the encoding clipped the value",
    str(status_bits.STATUS_STALE): "stale: no new sample yet",
}
FIXED = {
    "status": ("status_json", "the status record, every status_period_s"),
    "events": ("events_json", "gateway events as they happen (rate-limited)"),
    "op": ("operator_json", "operator requests: commands, trip reset, scenario stop"),
    "meta/channels": ("metadata_json", "every channel: key, unit, range, rate, snapshot_index"),
    "meta/profile": ("metadata_json", "the device profile"),
    "meta/health": ("metadata_json", "status, timing, endpoints' counters, newest events"),
    "meta/audit": ("metadata_json", "the command audit log's newest entries (who commanded)"),
    "latest/**": ("scp_sample", "the newest sample of every SCP channel the selector matches"),
    "scp/snapshot": ("snapshot", "every SCP channel, each snapshot_period_s"),
    "scp/overview": ("snapshot", "every SCP channel, each overview_period_s (stations)"),
}


def _channel_entry(spec: ChannelSpec, snapshot_index: dict[str, int]) -> dict[str, Any]:
    from hilgw.channels.value_tables import value_table, wrap_note
    from hilgw.endpoints.can.dbc import UNIT_SYMBOLS  # the DBC's

    payload = {"scp": "scp_sample", "discrete": "scp_sample", "rcp": "rcp_block"}.get(
        spec.group, "command_text"
    )
    entry: dict[str, Any] = {
        "channel": spec.name,
        "group": spec.group,
        "payload": payload,
        "unit": spec.unit,
        "unit_symbol": UNIT_SYMBOLS.get(spec.unit, spec.unit),
        "range": [spec.low, spec.high],
        "rate_hz": spec.rate_hz,
        "description": spec.description,
    }
    values = value_table(spec)
    if values:
        entry["values"] = {str(k): v for k, v in values.items()}
    note = wrap_note(spec)
    if note:
        entry["wrap"] = note
    if spec.name in snapshot_index:
        entry["snapshot_index"] = snapshot_index[spec.name]
    return entry


def key_doc(profile: Profile, artifacts: ProfileArtifacts) -> dict[str, Any]:
    """The description of every key (see the module's text)."""
    from hilgw.channels.value_tables import TIME_MODE_CODES as MODE_CODES
    from hilgw.runtime.health import GatewayStatus

    params = profile.endpoints.zenoh
    root = bench_root(params, profile.bench.id)
    registry = artifacts.registry
    snapshot_index = {s.name: k for k, s in enumerate(registry.group("scp", "discrete"))}
    keys: list[dict[str, Any]] = []
    entries: list[KeyEntry] = list(artifacts.view("zenoh", ZenohKeys))
    for entry in entries:
        row: dict[str, Any] = {"key": entry.key, "kind": entry.kind}
        if entry.channel is not None:
            row.update(_channel_entry(entry.channel, snapshot_index))
        else:
            payload, text = FIXED.get(entry.key.removeprefix(root + "/"), ("", ""))
            row.update({"payload": payload, "description": text})
        keys.append(row)
    keys.append(
        {
            "key": f"{root}/cmd",
            "kind": "subscription",
            "payload": "commands_json",
            "description": "several commands at one cycle boundary",
        }
    )
    trips = [trip.name for trip in profile.protection.trips]
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "bench": {"id": profile.bench.id, "name": profile.bench.name},
        "root": root,
        "payloads": PAYLOADS,
        "status_bits": {"0": "good", **STATUS_BITS},
        "status_record": {
            "fields": [f.name for f in fields(GatewayStatus)],
            "period_s": params.status_period_s,
            "trip_cause": {"values": ["", *trips], "text": "the first-out trip ('' none)"},
            "time_mode": {"values": sorted(MODE_CODES, key=MODE_CODES.__getitem__)},
            "bench_state": {"values": list(BENCH_STATES), "text": "the ICD's state machine"},
            "counters": "cycle, overruns and rejected_commands are full counts (no wrap)",
        },
        "keys": keys,
    }


def key_doc_json(profile: Profile, artifacts: ProfileArtifacts) -> str:
    return json.dumps(key_doc(profile, artifacts), indent=2, ensure_ascii=False) + "\n"
