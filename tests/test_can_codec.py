"""CAN codecs against golden byte frames, and every rejection reason of a command frame."""

from __future__ import annotations

from pathlib import Path

import cantools
import pytest
import yaml

from hilgw.endpoints.can.codec import CommandDecoder, FrameCodec, crc8_sae_j1850
from hilgw.endpoints.can.dbc import dbc_text
from hilgw.endpoints.can.layout import CanLayout, FrameLayout
from hilgw.errors import CommandRejectedError, ConfigError
from hilgw.profile.artifacts import build_artifacts
from hilgw.profile.loader import DEFAULT_PROFILE, load_profile, resolve, resolve_profile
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


CYCLE_S = 0.010  # the default profile's command cycle


def _golden_command(counter: int) -> tuple[int, bytes]:
    """CMD_100 with heartbeat 1, governor_mode 1, a_diz 30 deg, n_T 0 rpm, written out by
    hand: the counter in the low nibble of byte 6, the CRC-8 of bytes 0-6 in byte 7."""
    body = bytes([0x01, 0x01, 0x30, 0x75, 0x00, 0x00, counter & 0x0F])  # 30000 = 0x7530
    return 0x100, body + bytes([crc8_sae_j1850(body)])


def test_golden_command_frames_carry_the_counter_where_the_codec_puts_it(
    layout: CanLayout,
) -> None:
    for counter in range(16):
        assert _golden_command(counter) == _command(layout, counter=counter)
    # the whole frame for counter 11, CRC-8/SAE-J1850 of 01 01 30 75 00 00 0B = 0xD9
    assert _golden_command(0xB) == (0x100, bytes.fromhex("0101307500000bd9"))


def _run(decoder: CommandDecoder, frames: list[tuple[int, float]]) -> list[str]:
    """Decode golden frames (counter, bench time); 'ok' or the rejection reason of each."""
    outcomes = []
    for counter, t_s in frames:
        try:
            decoded = decoder.decode(*_golden_command(counter), t_s=t_s)
        except CommandRejectedError as rejected:
            outcomes.append(rejected.reason)
        else:
            assert decoded.counter == counter
            outcomes.append("ok")
    return outcomes


def _every_cycle(*counters: int) -> list[tuple[int, float]]:
    """Frames one command cycle apart, as a controller sends them."""
    return [(counter, k * CYCLE_S) for k, counter in enumerate(counters)]


@pytest.mark.parametrize(
    ("frames", "outcomes"),
    [
        # +1 a frame, through the wrap from 15 to 0
        (_every_cycle(13, 14, 15, 0, 1), ["ok"] * 5),
        # the first frame synchronises whatever its counter
        (_every_cycle(9), ["ok"]),
        # a repeat: the same frame again, then the sequence goes on from the accepted one
        (_every_cycle(4, 4, 5), ["ok", "counter_repeat", "ok"]),
        # lost frames up to the bound (7 of 16): accepted
        (_every_cycle(4, 11), ["ok", "ok"]),
        (_every_cycle(12, 3), ["ok", "ok"]),  # 12 -> 3 is +7 through the wrap
        # a step of 8 is too large, and is a step back of 8 as well
        (_every_cycle(4, 12, 5), ["ok", "counter_jump", "ok"]),
        # backward: an old frame replayed, one step or several
        (_every_cycle(4, 5, 4, 6), ["ok", "ok", "counter_jump", "ok"]),
        (_every_cycle(10, 11, 12, 9, 13), ["ok", "ok", "ok", "counter_jump", "ok"]),
        (_every_cycle(0, 15), ["ok", "counter_jump"]),  # 0 -> 15 is one step back
        # a rejected frame does not move the state: 4 -> 12 refused, 12 -> 13 is still
        # measured from 4 (+9), refused; 4 -> 5 accepted
        (_every_cycle(4, 12, 13, 5), ["ok", "counter_jump", "counter_jump", "ok"]),
    ],
)
def test_rolling_counter_accepts_only_a_bounded_forward_step(
    layout: CanLayout, frames: list[tuple[int, float]], outcomes: list[str]
) -> None:
    assert layout.params.max_counter_step == 7
    assert _run(CommandDecoder(layout), frames) == outcomes


@pytest.mark.parametrize(
    ("max_step", "frames", "outcomes"),
    [
        (1, _every_cycle(3, 4, 6), ["ok", "ok", "counter_jump"]),  # no frame may be lost
        (2, _every_cycle(3, 5, 8), ["ok", "ok", "counter_jump"]),
        (15, _every_cycle(3, 2, 2), ["ok", "ok", "counter_repeat"]),  # only repeats refused
    ],
)
def test_the_profile_sets_the_largest_step(
    default_profile: Profile,
    max_step: int,
    frames: list[tuple[int, float]],
    outcomes: list[str],
) -> None:
    can_params = default_profile.endpoints.can.model_copy(update={"max_counter_step": max_step})
    endpoints = default_profile.endpoints.model_copy(update={"can": can_params})
    profile = default_profile.model_copy(update={"endpoints": endpoints})
    assert _run(CommandDecoder(build_artifacts(profile).can), frames) == outcomes


@pytest.mark.parametrize("max_step", [0, 16, -1])
def test_max_counter_step_outside_1_to_15_is_a_config_error(tmp_path: Path, max_step: int) -> None:
    data = resolve_profile(resolve(None, "device_profiles", DEFAULT_PROFILE)).data
    data["endpoints"]["can"]["max_counter_step"] = max_step
    path = tmp_path / "profile.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(ConfigError) as caught:
        load_profile(path)
    assert caught.value.field == "endpoints.can.max_counter_step"
    assert str(path) in str(caught.value)


@pytest.mark.parametrize(
    ("frames", "outcomes"),
    [
        # 4 cycles without a frame: the bound grows by the 3 cycles missed (7 + 3 = 10)
        ([(4, 0.0), (14, 4 * CYCLE_S)], ["ok", "ok"]),
        ([(4, 0.0), (15, 4 * CYCLE_S)], ["ok", "counter_jump"]),
        # 16 cycles of silence: the controller was lost, its next frame resynchronises,
        # even a repeat of the last counter; then the sequence is checked from there
        ([(4, 0.0), (4, 16 * CYCLE_S), (4, 17 * CYCLE_S)], ["ok", "ok", "counter_repeat"]),
        ([(4, 0.0), (3, 16 * CYCLE_S), (2, 17 * CYCLE_S)], ["ok", "ok", "counter_jump"]),
        # 15 cycles: not yet lost, every step but a repeat is within the grown bound
        ([(4, 0.0), (4, 15 * CYCLE_S), (3, 15 * CYCLE_S)], ["ok", "counter_repeat", "ok"]),
        # bench time that went back (a new run): resynchronise
        ([(4, 1.0), (4, 0.5)], ["ok", "ok"]),
    ],
)
def test_silence_widens_the_bound_and_a_lost_controller_resynchronises(
    layout: CanLayout, frames: list[tuple[int, float]], outcomes: list[str]
) -> None:
    assert _run(CommandDecoder(layout), frames) == outcomes


def test_counters_are_kept_per_frame_id(layout: CanLayout) -> None:
    decoder = CommandDecoder(layout)
    other = layout.frame(0x101)
    assert other.has_counter
    other_values = [0.0] * len(other.signals)
    decoder.decode(*_golden_command(4))
    decoder.decode(0x101, FrameCodec(other).encode(other_values, counter=12))
    assert _run(decoder, [(5, 0.0)]) == ["ok"]  # 0x100 steps from its own 4, not 12
    with pytest.raises(CommandRejectedError, match="0x101: counter 12 repeated") as caught:
        decoder.decode(0x101, FrameCodec(other).encode(other_values, counter=12))
    assert caught.value.reason == "counter_repeat"


def test_a_frame_rejected_for_its_values_does_not_advance_the_counter(layout: CanLayout) -> None:
    decoder = CommandDecoder(layout)
    decoder.decode(*_command(layout, counter=4))
    with pytest.raises(CommandRejectedError, match="out_of_range: a_diz_deg"):
        decoder.decode(*_command(layout, counter=5, a_diz_deg=61.0))
    assert decoder.decode(*_command(layout, counter=5)).counter == 5  # 5 was not taken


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
