"""CAN codecs against golden byte frames, and every rejection reason of a command frame."""

from __future__ import annotations

import cantools
import pytest

from hilgw.endpoints.can.codec import CommandDecoder, FrameCodec, crc8_sae_j1850
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.endpoints.can.layout import CanLayout, FrameLayout
from hilgw.errors import CommandRejectedError
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.schema import Profile


@pytest.fixture(scope="module")
def layout(default_profile: Profile) -> CanLayout:
    return build_artifacts(default_profile).can


def _frame(layout: CanLayout, signal: str) -> FrameLayout:
    return next(f for f in layout.frames if any(s.channel.name == signal for s in f.signals))


def test_crc8_check_value() -> None:
    assert crc8_sae_j1850(b"123456789") == 0x4B
    assert crc8_sae_j1850(b"") == 0x00


def test_first_command_frame_golden_bytes(layout: CanLayout) -> None:
    frame = layout.frame(0x100)
    assert [s.channel.name for s in frame.signals] == [
        "heartbeat",
        "governor_mode",
        "a_diz_deg",
        "n_t_setpoint_rpm",
    ]
    codec = FrameCodec(frame)
    data = codec.encode([7, 1, 50.5, 10650.0], counter=3)
    # heartbeat 7 (byte 0), governor_mode 1 (byte 1), a_diz 50.5 deg / 0.001 = 50500 = 0xC544
    # (bytes 2-3, LE), n_T 10650 / 0.25 = 42600 = 0xA668 (bytes 4-5), counter 3 (byte 6)
    body = bytes([0x07, 0x01, 0x44, 0xC5, 0x68, 0xA6, 0x03])
    assert data == body + bytes([crc8_sae_j1850(body)])
    assert codec.decode(data) == pytest.approx([7, 1, 50.5, 10650.0])


def test_signed_measurement_golden_bytes(layout: CanLayout) -> None:
    frame = _frame(layout, "torque_knm")
    codec = FrameCodec(frame)
    names = codec.names
    values = [0.0] * len(names)
    values[names.index("torque_knm")] = -1.0
    decoded = codec.decode(codec.encode(values))
    assert decoded[names.index("torque_knm")] == pytest.approx(-1.0, abs=0.001)
    raw = frame.signals[names.index("torque_knm")]
    payload = int.from_bytes(codec.encode(values), "little") >> raw.start_bit & 0xFFFF
    assert payload == (-round(1.0 / raw.channel.conversion.scale)) & 0xFFFF  # two's complement


def test_cantools_decodes_our_frames_identically(layout: CanLayout) -> None:
    db = cantools.database.load_string(dbc_text(layout), "dbc")
    for frame in layout.frames:
        codec = FrameCodec(frame)
        values = [0.5 * (s.channel.low + s.channel.high) for s in frame.signals]
        data = codec.encode(values, counter=5)
        theirs = db.get_message_by_frame_id(frame.frame_id).decode(data, decode_choices=False)
        for name, ours in zip(codec.names, codec.decode(data), strict=True):
            assert theirs[name] == pytest.approx(ours, abs=1e-9), name
        if frame.has_counter:
            assert theirs[f"{frame.name}_Counter"] == 5


def _command(layout: CanLayout, **overrides: float) -> tuple[int, bytes]:
    frame = layout.frame(0x100)
    values = {"heartbeat": 1, "governor_mode": 1, "a_diz_deg": 30.0, "n_t_setpoint_rpm": 0.0}
    values.update(overrides)
    counter = int(values.pop("counter", 0))
    return 0x100, FrameCodec(frame).encode(list(values.values()), counter=counter)


def test_valid_command_is_decoded(layout: CanLayout) -> None:
    decoded = CommandDecoder(layout).decode(*_command(layout))
    assert decoded.values["a_diz_deg"] == pytest.approx(30.0)
    assert decoded.counter == 0


@pytest.mark.parametrize(
    ("mangle", "reason"),
    [
        (lambda fid, d: (0x123, d), "unknown_id"),
        (lambda fid, d: (fid, d[:7]), "wrong_dlc"),
        (lambda fid, d: (fid, d[:7] + bytes([d[7] ^ 0x01])), "checksum"),
        (lambda fid, d: (fid, bytes([d[0] ^ 0x10]) + d[1:]), "checksum"),
    ],
)
def test_corrupt_frames_are_rejected(layout: CanLayout, mangle: object, reason: str) -> None:
    frame_id, data = mangle(*_command(layout))  # type: ignore[operator]
    with pytest.raises(CommandRejectedError) as caught:
        CommandDecoder(layout).decode(frame_id, data)
    assert caught.value.reason == reason


@pytest.mark.parametrize(("field", "value"), [("a_diz_deg", 61.0), ("governor_mode", 7)])
def test_out_of_range_command_is_rejected(layout: CanLayout, field: str, value: float) -> None:
    with pytest.raises(CommandRejectedError) as caught:
        CommandDecoder(layout).decode(*_command(layout, **{field: value}))
    assert caught.value.reason == "out_of_range"
    assert field in str(caught.value)


def test_repeated_counter_is_stale(layout: CanLayout) -> None:
    decoder = CommandDecoder(layout)
    decoder.decode(*_command(layout, counter=4))
    with pytest.raises(CommandRejectedError) as caught:
        decoder.decode(*_command(layout, counter=4, a_diz_deg=31.0))
    assert caught.value.reason == "stale_counter"
    assert decoder.decode(*_command(layout, counter=6)).counter == 6  # a lost frame is fine


def test_compiled_readers_agree_with_encode(layout: CanLayout) -> None:
    import random

    rng = random.Random(4)
    for frame in layout.frames:
        if frame.direction != "tx":
            continue
        codec = FrameCodec(frame)
        positions = [s.channel.index for s in frame.signals]
        reader = codec.compile_reader(positions)
        readings = [float("nan")] * (max(positions) + 1)
        for _ in range(20):
            for signal, position in zip(frame.signals, positions, strict=True):
                span = signal.channel.high - signal.channel.low
                readings[position] = signal.channel.low + span * rng.uniform(-0.2, 1.2)
            assert reader(readings) == codec.encode([readings[p] for p in positions])
        readings[positions[0]] = float("nan")
        assert reader(readings) == codec.encode([readings[p] for p in positions])
