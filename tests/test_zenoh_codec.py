"""The Zenoh payload formats: golden bytes, round trips, and bad payloads named clearly."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from hilgw.channels.command_check import check_command
from hilgw.endpoints.zenoh.codec import (
    PayloadError,
    RcpBlock,
    ScpSample,
    Snapshot,
    decode,
    decode_command_object,
    decode_command_value,
    encode_rcp,
    encode_scp,
    encode_snapshot,
)
from hilgw.errors import CommandRejectedError
from hilgw.profile.artifacts import build_registry
from hilgw.profile.schema import Profile


def test_scp_sample_golden_bytes() -> None:
    payload = encode_scp(1.5, 6500.25, 650, 0x0003)
    assert payload == b"S\x01" + struct.pack("<d", 1.5) + struct.pack("<d", 6500.25) + (
        struct.pack("<iH", 650, 3)
    )
    assert len(payload) == 24
    assert decode(payload) == ScpSample(1.5, 6500.25, 650, 3)


def test_snapshot_round_trip_in_channel_order() -> None:
    values = np.array([1.0, float("nan"), -2.5])
    status = np.array([0, 4, 1], dtype=np.uint16)
    payload = encode_snapshot(0.25, values, status)
    assert payload[:2] == b"N\x01" and len(payload) == 2 + 8 + 4 + 3 * 8 + 3 * 2
    snapshot = decode(payload)
    assert isinstance(snapshot, Snapshot)
    assert snapshot.time_s == 0.25
    np.testing.assert_array_equal(snapshot.values, values)
    np.testing.assert_array_equal(snapshot.status, status)


def test_rcp_block_golden_header_and_samples() -> None:
    samples = np.array([0.5, -0.25, 1.0], dtype=np.float32)
    payload = encode_rcp(7, 2.0, 1 / 25600, "g", samples)
    header = struct.pack("<BBQddIB", ord("R"), 1, 7, 2.0, 1 / 25600, 3, 1)
    assert payload == header + b"g" + samples.astype("<f4").tobytes()
    block = decode(payload)
    assert isinstance(block, RcpBlock)
    assert (block.sequence, block.start_time_s, block.unit) == (7, 2.0, "g")
    assert block.sample_period_s == pytest.approx(1 / 25600)
    np.testing.assert_array_equal(block.samples, samples)


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"", "malformed"),
        (b"S", "malformed"),
        (b"S\x02" + bytes(22), "malformed"),  # a version this decoder does not read
        (b"X\x01" + bytes(22), "malformed"),
        (b"S\x01" + bytes(10), "malformed"),  # truncated
        (b"N\x01" + struct.pack("<dI", 0.0, 1000), "malformed"),  # claims 1000 values
        (b"R\x01" + bytes(8), "malformed"),
    ],
)
def test_bad_payloads_raise_payload_error(payload: bytes, reason: str) -> None:
    with pytest.raises(PayloadError) as info:
        decode(payload)
    assert info.value.reason == reason


@pytest.mark.parametrize(
    ("payload", "value"), [(b"6500", 6500.0), (b" 1.5\n", 1.5), (b"-0", 0.0), (b"1e3", 1000.0)]
)
def test_command_values_are_decimal_text(payload: bytes, value: float) -> None:
    assert decode_command_value(payload) == value


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"fast", "malformed"),
        (b"\xff\xfe", "malformed"),
        (b"nan", "malformed"),
        (b"inf", "malformed"),
        (b"6_500", "malformed"),  # Python's float() takes it; a JSON number does not
        (b"0x10", "malformed"),
        (b"1e999", "out_of_range"),
    ],
)
def test_bad_command_values(payload: bytes, reason: str) -> None:
    with pytest.raises(PayloadError) as info:
        decode_command_value(payload)
    assert info.value.reason == reason


def test_command_object() -> None:
    payload = json.dumps({"loading_mode": 1, "speed_setpoint_rpm": 6500.5}).encode()
    assert decode_command_object(payload) == {"loading_mode": 1.0, "speed_setpoint_rpm": 6500.5}


@pytest.mark.parametrize(
    "payload", [b"[1, 2]", b"{}", b'{"a": "x"}', b'{"a": true}', b"not json", b'{"a": null}']
)
def test_bad_command_objects(payload: bytes) -> None:
    with pytest.raises(PayloadError):
        decode_command_object(payload)


@pytest.mark.parametrize(
    ("name", "value", "accepted"),
    [
        ("speed_setpoint_rpm", 6500.0, True),
        ("speed_setpoint_rpm", 8000.0, True),
        ("speed_setpoint_rpm", 8000.5, False),
        ("speed_setpoint_rpm", -1.0, False),
        ("speed_setpoint_rpm", float("nan"), False),
        ("loading_mode", 5.0, True),
        ("loading_mode", 6.0, False),
        ("loading_mode", 1.5, False),  # an enum takes whole numbers only
        ("heartbeat", 255.0, True),
        ("heartbeat", 256.0, False),
        ("start", 1.0, True),
        ("start", 0.5, False),
    ],
)
def test_command_check_is_one_rule_for_every_endpoint(
    default_profile: Profile, name: str, value: float, accepted: bool
) -> None:
    spec = build_registry(default_profile)[name]
    if accepted:
        assert check_command(spec, value) == value
    else:
        with pytest.raises(CommandRejectedError) as info:
            check_command(spec, value)
        assert info.value.reason == "out_of_range"
