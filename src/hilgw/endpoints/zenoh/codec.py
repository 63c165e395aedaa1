"""The Zenoh payloads, pure: what the gateway publishes and what subscribers decode.

All binary payloads are little-endian and start with a magic byte and a version byte, so
a subscriber on ``hilgw/*/**`` can tell them apart without the key:

``S`` SCP sample (``<prefix>/<bench>/scp/<channel>``), 24 bytes::

    u8 'S' | u8 version | f64 time_s | f64 value | i32 counts | u16 status

``N`` snapshot of every SCP channel (``.../scp/snapshot``, every cycle; ``.../scp/overview``,
the same at 50 Hz for operator stations)::

    u8 'N' | u8 version | f64 time_s | u32 n | f64 value[n] | u16 status[n]

  in the channel order of the ``meta/channels`` queryable (its ``snapshot_index``).

``R`` RCP block (``.../rcp/<channel>``)::

    u8 'R' | u8 version | u64 sequence | f64 start_time_s | f64 sample_period_s |
    u32 n | u8 len(unit) | unit (UTF-8) | f32 samples[n]

  ``sequence`` counts the channel's blocks from 0; a gap is a lost block, and
  ``start_time_s + k * sample_period_s`` is the time of sample k.

Status (``.../status``), events (``.../events``) and the queryables answer JSON.
Commands (``.../cmd/<command>``) are the value as UTF-8 decimal text (``6500``); a JSON
object on ``.../cmd`` (``{"loading_mode": 1, "speed_setpoint_rpm": 6500}``) sets several
commands at one cycle boundary.

Operator requests (the ``.../op`` queryable, the query's payload) are a JSON object
``{"operator": "alice", "action": "command", "values": {"loading_mode": 1}}``; ``action``
is ``command`` (``values``: command names and numbers, at least one), ``trip_reset``,
``scenario_stop`` or ``scenario_start`` (``values`` absent or ``{}``); ``scenario_start``
names a bundled scenario, ``{"operator": "alice", "action": "scenario_start", "scenario":
"table2-acceptance"}``: a bare name of letters, digits, ``-``, ``_`` and ``+``, optionally
ending ``.yaml`` (no path: no ``/``, ``\\``, ``..`` or other suffix, so no station makes
the gateway read a file of its choosing). The reply is JSON:
``{"accepted": true, "text": ...}`` or ``{"accepted": false, "reason": ...}``.
"""

from __future__ import annotations

import json
import math
import re
import struct
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hilgw.endpoints.base import OPERATOR_ACTIONS, OperatorAction
from hilgw.errors import CommandRejectedError

VERSION = 1
#: an operator's name: what the event log shows of who asked
MAX_OPERATOR_CHARS = 64
OPERATOR_FIELDS = ("operator", "action", "values", "scenario")
#: a bundled scenario's name as an operator request may give it (the file's stem)
MAX_SCENARIO_CHARS = 64
SCENARIO_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_+-]*$")
JSON_NUMBER = re.compile(r"^-?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?$")
SCP_FORMAT = struct.Struct("<BBddiH")
SNAPSHOT_HEADER = struct.Struct("<BBdI")
RCP_HEADER = struct.Struct("<BBQddIB")


@dataclass(frozen=True, slots=True)
class ScpSample:
    time_s: float
    value: float
    counts: int
    status: int


@dataclass(frozen=True, slots=True)
class Snapshot:
    time_s: float
    values: NDArray[np.float64]
    status: NDArray[np.uint16]


@dataclass(frozen=True, slots=True)
class RcpBlock:
    sequence: int
    start_time_s: float
    sample_period_s: float
    unit: str
    samples: NDArray[np.float32]


def encode_scp(time_s: float, value: float, counts: int, status: int) -> bytes:
    return SCP_FORMAT.pack(ord("S"), VERSION, time_s, value, counts, status)


def encode_snapshot(
    time_s: float, values: NDArray[np.float64], status: NDArray[np.uint16]
) -> bytes:
    header = SNAPSHOT_HEADER.pack(ord("N"), VERSION, time_s, len(values))
    return header + values.astype("<f8").tobytes() + status.astype("<u2").tobytes()


def encode_rcp(
    sequence: int,
    start_time_s: float,
    sample_period_s: float,
    unit: str,
    samples: NDArray[np.float32],
) -> bytes:
    unit_bytes = unit.encode("utf-8")[:255]
    header = RCP_HEADER.pack(
        ord("R"), VERSION, sequence, start_time_s, sample_period_s, len(samples), len(unit_bytes)
    )
    return header + unit_bytes + samples.astype("<f4").tobytes()


class PayloadError(CommandRejectedError):
    """A payload that is not one of the formats above."""


class OperatorPayloadError(PayloadError):
    """An operator request that is refused; ``operator`` is its name once that was read
    ("" before), so the refusal is logged against who asked."""

    def __init__(self, reason: str, detail: str, operator: str = "") -> None:
        super().__init__(reason, detail)
        self.operator = operator


def decode(payload: bytes) -> ScpSample | Snapshot | RcpBlock:
    """Any binary publication of the gateway, by its magic byte."""
    if len(payload) < 2:
        raise PayloadError("malformed", f"payload of {len(payload)} bytes")
    magic, version = payload[0], payload[1]
    if version != VERSION:
        raise PayloadError("malformed", f"payload version {version}, this decoder reads {VERSION}")
    try:
        if magic == ord("S"):
            _, _, t, value, counts, status = SCP_FORMAT.unpack(payload)
            return ScpSample(t, value, counts, status)
        if magic == ord("N"):
            _, _, t, n = SNAPSHOT_HEADER.unpack_from(payload)
            start = SNAPSHOT_HEADER.size
            values = np.frombuffer(payload, "<f8", n, start)
            status = np.frombuffer(payload, "<u2", n, start + 8 * n)
            return Snapshot(t, values.astype(np.float64), status.astype(np.uint16))
        if magic == ord("R"):
            _, _, seq, t0, dt, n, unit_len = RCP_HEADER.unpack_from(payload)
            start = RCP_HEADER.size
            unit = payload[start : start + unit_len].decode("utf-8")
            samples = np.frombuffer(payload, "<f4", n, start + unit_len)
            return RcpBlock(seq, t0, dt, unit, samples.astype(np.float32))
    except (struct.error, ValueError) as exc:
        raise PayloadError("malformed", f"'{chr(magic)}' payload: {exc}") from exc
    raise PayloadError("malformed", f"unknown payload type 0x{magic:02X}")


def decode_command_value(payload: bytes) -> float:
    """One command's value: UTF-8 decimal text, a JSON number (``6500``, ``-1.5e3``)."""
    try:
        text = payload.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise PayloadError("malformed", f"command payload {payload[:32]!r} is not text") from None
    if not JSON_NUMBER.match(text):
        raise PayloadError("malformed", f"command payload {text[:32]!r} is not a number")
    value = float(text)
    if not math.isfinite(value):
        raise PayloadError("out_of_range", f"command value {text[:32]} is beyond any float")
    return value


def decode_command_object(payload: bytes) -> dict[str, float]:
    """Several commands at once: a JSON object of names and numbers."""
    try:
        data = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):  # RecursionError: deep nesting
        raise PayloadError("malformed", f"payload {payload[:32]!r} is not a JSON object") from None
    if not isinstance(data, dict) or not data:
        raise PayloadError("malformed", "expected a non-empty JSON object of command values")
    return _numbers(data)


def _numbers(data: dict[object, object]) -> dict[str, float]:
    values: dict[str, float] = {}
    for name, value in data.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise PayloadError("malformed", f"{name}: {value!r} is not a number")
        try:
            values[str(name)] = float(value)
        except OverflowError:  # a JSON integer beyond any float
            raise PayloadError("out_of_range", f"{name}: integer too large") from None
    return values


def decode_operator_request(
    payload: bytes,
) -> tuple[str, OperatorAction, dict[str, float], str]:
    """An operator request's (operator, action, values, scenario), the values not yet
    checked against the bench's commands, the scenario a bare name ("" unless the action
    is ``scenario_start``; not yet looked up among the bundled ones);
    :class:`OperatorPayloadError` says what is wrong (its reason: ``malformed``,
    ``operator``, ``action``, ``values``, ``scenario`` or ``out_of_range``)."""
    if not payload:
        raise OperatorPayloadError(
            "malformed", "empty request: expected a JSON object {operator, action, values}"
        )
    try:
        data = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):  # RecursionError: deep nesting
        raise OperatorPayloadError(
            "malformed", f"request {payload[:32]!r} is not JSON (expected an object)"
        ) from None
    if not isinstance(data, dict):
        raise OperatorPayloadError("malformed", "the request is not a JSON object")
    operator = data.get("operator")
    if operator is None:
        raise OperatorPayloadError(
            "operator", "operator: missing (the name of who asks is required)"
        )
    if (
        not isinstance(operator, str)
        or not 1 <= len(operator) <= MAX_OPERATOR_CHARS
        or not operator.isprintable()
        or not operator.strip()
    ):
        raise OperatorPayloadError(
            "operator",
            f"operator: {str(operator)[:MAX_OPERATOR_CHARS]!r} is not a name of 1 to "
            f"{MAX_OPERATOR_CHARS} printable characters",
        )
    try:
        action, values = _operator_action(data)
        scenario = _scenario_name(action, data)
    except PayloadError as exc:
        raise OperatorPayloadError(exc.reason, exc.detail, operator) from None
    return operator, action, values, scenario


def _operator_action(data: dict[str, object]) -> tuple[OperatorAction, dict[str, float]]:
    unknown = sorted(str(key) for key in data if key not in OPERATOR_FIELDS)
    if unknown:
        raise PayloadError(
            "malformed",
            f"unknown field(s) {', '.join(unknown)[:80]} (a request has operator, action, "
            "values, scenario)",
        )
    action = data.get("action")
    if action is None:
        raise PayloadError("action", f"action: missing (one of {', '.join(OPERATOR_ACTIONS)})")
    checked = next((known for known in OPERATOR_ACTIONS if known == action), None)
    if checked is None:
        raise PayloadError(
            "action", f"action: {str(action)[:32]!r} is not one of {', '.join(OPERATOR_ACTIONS)}"
        )
    raw = data.get("values", {})
    if not isinstance(raw, dict):
        raise PayloadError("values", "values: expected a JSON object of command names and numbers")
    if checked == "command" and not raw:
        raise PayloadError("values", "values: action command needs at least one command value")
    if checked != "command" and raw:
        raise PayloadError("values", f"values: action {checked} takes no values")
    return checked, _numbers(raw)


def _scenario_name(action: OperatorAction, data: dict[str, object]) -> str:
    """The bare scenario name of a ``scenario_start`` ("" for the other actions)."""
    raw = data.get("scenario")
    if action != "scenario_start":
        if raw is not None:
            raise PayloadError("scenario", f"scenario: action {action} names no scenario")
        return ""
    if raw is None:
        raise PayloadError(
            "scenario", "scenario: missing (action scenario_start names a bundled scenario)"
        )
    if not isinstance(raw, str):
        raise PayloadError("scenario", f"scenario: {str(raw)[:32]!r} is not a name")
    name = raw[: -len(".yaml")] if raw.endswith(".yaml") else raw
    if len(name) > MAX_SCENARIO_CHARS or not SCENARIO_NAME.match(name):
        shown = raw[:MAX_SCENARIO_CHARS]
        if "/" in raw or "\\" in raw or ".." in raw:
            why = "a path, not a name"
        elif "." in name:
            why = "a file name with a suffix other than .yaml"
        else:
            why = (
                f"not a name of 1 to {MAX_SCENARIO_CHARS} letters, digits, '-', '_' and "
                "'+' (optionally ending .yaml)"
            )
        raise PayloadError(
            "scenario", f"scenario: {shown!r} is {why}: only bundled scenarios start by name"
        )
    return name
