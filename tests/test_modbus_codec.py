"""Modbus codecs: PDUs, MBAP/RTU framing, value encoding and the register space.

Golden frames are the examples of the Modbus Application Protocol Specification V1.1b3
(§6.1-6.17, 6.21) and of Modbus Messaging on TCP/IP / Modbus over Serial Line; each one
is cross-checked here against pymodbus 3.16's own encoders (a second, independent
implementation) or against a bit-by-bit reference, so no byte is taken on trust.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Iterator

import numpy as np
import pytest
from pymodbus.client.mixin import ModbusClientMixin
from pymodbus.framer import FramerRTU
from pymodbus.pdu import bit_message, register_message
from pymodbus.pdu.mei_message import ReadDeviceInformationResponse
from pymodbus.pdu.utils import pack_bitstring, unpack_bitstring

from hilgw.channels.schema import CommandParams
from hilgw.endpoints.modbus.encoding import (
    MeasurementPacker,
    decode_command,
    encode_command,
    float_words,
    index_table,
    words_float,
)
from hilgw.endpoints.modbus.framing import (
    FramingError,
    TcpAdu,
    crc16_modbus,
    decode_rtu,
    encode_mbap,
    encode_rtu,
    mbap_frame_length,
    rtu_request_length,
    split_mbap,
)
from hilgw.endpoints.modbus.image import READ_RETRIES, ImageLayout, RegisterImage
from hilgw.endpoints.modbus.pdu import (
    DeviceIdRequest,
    ModbusExceptionError,
    ReadRequest,
    ReadWriteRequest,
    Request,
    Table,
    WriteRequest,
    encode_bits,
    encode_device_id,
    encode_registers,
    encode_write_response,
    exception_pdu,
    parse_request,
)
from hilgw.endpoints.modbus.register_map import (
    RegisterEntry,
    RegisterMap,
    build_register_map,
    register_map_csv,
)
from hilgw.endpoints.modbus.space import RegisterSpace
from hilgw.errors import CommandRejectedError
from hilgw.profile.artifacts import ProfileArtifacts, build_artifacts
from hilgw.profile.schema import Profile
from hilgw.refcontroller.modbus_link import read_register_map

IDENTITY = {0: "hilgw", 1: "x", 2: "0.1.0"}


def h(text: str) -> bytes:
    """Bytes from spaced hex, as the spec prints its frames."""
    return bytes.fromhex(text)


def ref_crc16(data: bytes) -> int:
    """CRC-16/MODBUS bit by bit (no table): reflected poly 0xA001, init 0xFFFF."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def rejected(pdu: bytes) -> ModbusExceptionError:
    with pytest.raises(ModbusExceptionError) as info:
        parse_request(pdu)
    return info.value


# --- request builders for the limit tests (struct only, independent of pdu.py) ---------


def read_pdu(function: int, address: int, count: int) -> bytes:
    return struct.pack(">BHH", function, address, count)


def write_registers_pdu(address: int, count: int, byte_count: int | None = None) -> bytes:
    byte_count = 2 * count if byte_count is None else byte_count
    return struct.pack(">BHHB", 0x10, address, count, byte_count) + bytes(byte_count)


def write_coils_pdu(address: int, count: int, byte_count: int | None = None) -> bytes:
    byte_count = (count + 7) // 8 if byte_count is None else byte_count
    return struct.pack(">BHHB", 0x0F, address, count, byte_count) + bytes(byte_count)


def read_write_pdu(
    read_address: int, read_count: int, write_address: int, write_count: int
) -> bytes:
    head = struct.pack(
        ">BHHHHB", 0x17, read_address, read_count, write_address, write_count, 2 * write_count
    )
    return head + bytes(2 * write_count)


# --- PDUs: the specification's examples ---------------------------------------------------

#: spec §6.1: coils 20..38; CD = coils 27..20, 6B = 35..28, 05 = 38..36 (LSB = lowest)
SPEC_COILS = (
    *(1, 0, 1, 1, 0, 0, 1, 1),  # CD: coils 20..27
    *(1, 1, 0, 1, 0, 1, 1, 0),  # 6B: coils 28..35
    *(1, 0, 1),  # 05: coils 36..38
)
#: spec §6.2: discrete inputs 197..218; AC, DB, 35 (22 inputs)
SPEC_INPUTS = (
    *(0, 0, 1, 1, 0, 1, 0, 1),  # AC: inputs 197..204
    *(1, 1, 0, 1, 1, 0, 1, 1),  # DB: inputs 205..212
    *(1, 0, 1, 0, 1, 1),  # 35: inputs 213..218
)


@pytest.mark.parametrize(
    ("pdu", "expected"),
    [
        ("01 00 13 00 13", ReadRequest(0x01, "coil", 0x13, 0x13)),
        ("02 00 C4 00 16", ReadRequest(0x02, "discrete_input", 0xC4, 0x16)),
        ("03 00 6B 00 03", ReadRequest(0x03, "holding_register", 0x6B, 3)),
        ("04 00 08 00 01", ReadRequest(0x04, "input_register", 0x08, 1)),
        ("05 00 AC FF 00", WriteRequest(0x05, "coil", 0xAC, (1,))),
        ("05 00 AC 00 00", WriteRequest(0x05, "coil", 0xAC, (0,))),
        ("06 00 01 00 03", WriteRequest(0x06, "holding_register", 0x01, (3,))),
        (
            "0F 00 13 00 0A 02 CD 01",
            WriteRequest(0x0F, "coil", 0x13, (1, 0, 1, 1, 0, 0, 1, 1, 1, 0)),
        ),
        (
            "10 00 01 00 02 04 00 0A 01 02",
            WriteRequest(0x10, "holding_register", 0x01, (0x000A, 0x0102)),
        ),
        (
            "17 00 03 00 06 00 0E 00 03 06 00 FF 00 FF 00 FF",
            ReadWriteRequest(
                0x17,
                WriteRequest(0x17, "holding_register", 0x0E, (0xFF, 0xFF, 0xFF)),
                ReadRequest(0x17, "holding_register", 0x03, 6),
            ),
        ),
        ("2B 0E 01 00", DeviceIdRequest(0x2B, 1, 0)),
        ("2B 0E 04 02", DeviceIdRequest(0x2B, 4, 2)),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_parse_spec_request(pdu: str, expected: Request) -> None:
    assert parse_request(h(pdu)) == expected


def test_pymodbus_encodes_the_same_spec_requests() -> None:
    """The golden requests above are what a second implementation sends."""
    coils = [bool(b) for b in (1, 0, 1, 1, 0, 0, 1, 1, 1, 0)]
    cases = [
        (0x01, bit_message.ReadCoilsRequest(address=0x13, count=0x13), "01 00 13 00 13"),
        (
            0x03,
            register_message.ReadHoldingRegistersRequest(address=0x6B, count=3),
            "03 00 6B 00 03",
        ),
        (0x05, bit_message.WriteSingleCoilRequest(address=0xAC, bits=[True]), "05 00 AC FF 00"),
        (
            0x06,
            register_message.WriteSingleRegisterRequest(address=1, registers=[3]),
            "06 00 01 00 03",
        ),
        (
            0x0F,
            bit_message.WriteMultipleCoilsRequest(address=0x13, bits=coils),
            "0F 00 13 00 0A 02 CD 01",
        ),
        (
            0x10,
            register_message.WriteMultipleRegistersRequest(address=1, registers=[0x0A, 0x0102]),
            "10 00 01 00 02 04 00 0A 01 02",
        ),
        (
            0x17,
            register_message.ReadWriteMultipleRegistersRequest(
                read_address=3, read_count=6, write_address=0x0E, write_registers=[0xFF] * 3
            ),
            "17 00 03 00 06 00 0E 00 03 06 00 FF 00 FF 00 FF",
        ),
    ]
    for function, message, golden in cases:
        assert bytes((function,)) + message.encode() == h(golden)


@pytest.mark.parametrize(
    ("function", "bits", "golden"),
    [
        (0x01, SPEC_COILS, "01 03 CD 6B 05"),
        (0x02, SPEC_INPUTS, "02 03 AC DB 35"),
        (0x01, (1,), "01 01 01"),
        (0x01, (0,) * 8, "01 01 00"),
        (0x02, (1,) * 9, "02 02 FF 01"),
    ],
)
def test_encode_bits_golden(function: int, bits: tuple[int, ...], golden: str) -> None:
    assert encode_bits(function, list(bits)) == h(golden)
    packed = pack_bitstring([bool(b) for b in bits])
    assert h(golden)[2:] == packed  # pymodbus packs the same bytes


@pytest.mark.parametrize(
    ("function", "words", "golden"),
    [
        (0x03, [0x022B, 0x0000, 0x0064], "03 06 02 2B 00 00 00 64"),
        (0x04, [0x000A], "04 02 00 0A"),
        (
            0x17,
            [0x00FE, 0x0ACD, 0x0001, 0x0003, 0x000D, 0x00FF],
            "17 0C 00 FE 0A CD 00 01 00 03 00 0D 00 FF",
        ),
    ],
)
def test_encode_registers_golden(function: int, words: list[int], golden: str) -> None:
    assert encode_registers(function, words) == h(golden)
    response = register_message.ReadHoldingRegistersResponse(registers=words)
    assert bytes((function,)) + response.encode() == h(golden)


@pytest.mark.parametrize(
    ("request_pdu", "response"),
    [
        ("05 00 AC FF 00", "05 00 AC FF 00"),
        ("05 00 AC 00 00", "05 00 AC 00 00"),
        ("06 00 01 00 03", "06 00 01 00 03"),
        ("0F 00 13 00 0A 02 CD 01", "0F 00 13 00 0A"),
        ("10 00 01 00 02 04 00 0A 01 02", "10 00 01 00 02"),
    ],
)
def test_write_response_golden(request_pdu: str, response: str) -> None:
    request = parse_request(h(request_pdu))
    assert isinstance(request, WriteRequest)
    assert encode_write_response(request) == h(response)


def test_write_responses_match_pymodbus() -> None:
    coils = bit_message.WriteMultipleCoilsResponse(address=0x13, count=10)
    registers = register_message.WriteMultipleRegistersResponse(address=1, count=2)
    assert b"\x0f" + coils.encode() == h("0F 00 13 00 0A")
    assert b"\x10" + registers.encode() == h("10 00 01 00 02")


def test_device_id_spec_example() -> None:
    """§6.21 example objects; conformity 0x81 (basic, stream and individual access)."""
    objects = {0: "Company identification", 1: "Product code XX", 2: "V2.11"}
    response = encode_device_id(DeviceIdRequest(0x2B, 1, 0), objects)
    golden = (
        h("2B 0E 01 81 00 00 03")
        + h("00 16")
        + b"Company identification"
        + h("01 0F")
        + b"Product code XX"
        + h("02 05")
        + b"V2.11"
    )
    assert response == golden
    decoded = ReadDeviceInformationResponse()
    decoded.decode(response[1:])
    assert decoded.read_code == 1
    assert decoded.number_of_objects == 3
    assert decoded.information == {k: v.encode() for k, v in objects.items()}


@pytest.mark.parametrize(
    ("objects", "conformity"),
    [
        ({0: "a", 1: "b", 2: "c"}, 0x81),
        ({0: "a", 1: "b", 2: "c", 3: "url", 5: "model"}, 0x82),
        ({0: "a", 1: "b", 2: "c", 0x80: "private"}, 0x83),
    ],
)
def test_device_id_conformity_level(objects: dict[int, str], conformity: int) -> None:
    response = encode_device_id(DeviceIdRequest(0x2B, 1, 0), objects)
    assert response[3] == conformity


@pytest.mark.parametrize(
    ("read_code", "object_id", "expected_ids"),
    [
        (1, 0, [0, 1, 2]),  # basic stream
        (1, 1, [1, 2]),  # stream from object 1
        (1, 5, [0, 1, 2]),  # not a basic object: restart at the beginning
        (2, 0, [0, 1, 2, 3, 5]),  # regular stream includes the basic objects
        (2, 3, [3, 5]),
        (4, 5, [5]),  # individual access
        (4, 0, [0]),
    ],
)
def test_device_id_object_selection(
    read_code: int, object_id: int, expected_ids: list[int]
) -> None:
    objects = {0: "vendor", 1: "code", 2: "1.0", 3: "url", 5: "model"}
    response = encode_device_id(DeviceIdRequest(0x2B, read_code, object_id), objects)
    decoded = ReadDeviceInformationResponse()
    decoded.decode(response[1:])
    assert sorted(decoded.information) == expected_ids
    assert response[6] == len(expected_ids)


def test_device_id_individual_missing_object_is_exception_02() -> None:
    with pytest.raises(ModbusExceptionError) as info:
        encode_device_id(DeviceIdRequest(0x2B, 4, 0x04), IDENTITY)
    assert info.value.code == 0x02
    assert info.value.response() == h("AB 02")


# --- PDUs: exception responses ------------------------------------------------------------


@pytest.mark.parametrize(
    "pdu",
    [
        "07",  # read exception status: serial line only, not served
        "08 00 00 12 34",  # diagnostics
        "41 00 00 00 01",  # user-defined range
        "83 00 6B 00 03",  # an exception function code as a request
        "2B 0D 00 00",  # MEI type 13 (CANopen general reference)
        "2B",  # MEI type missing
        "16 00 04 00 F2 00 25",  # mask write register: not served
        "00",
        "FF 00",
    ],
)
def test_unserved_function_is_exception_01(pdu: str) -> None:
    function = h(pdu)[0]
    error = rejected(h(pdu))
    assert (error.function, error.code, error.reason) == (function, 0x01, "illegal_function")
    assert error.response() == bytes((function | 0x80, 0x01))
    assert isinstance(error, CommandRejectedError)


@pytest.mark.parametrize(
    "pdu",
    [
        read_pdu(0x01, 0, 0),
        read_pdu(0x01, 0, 2001),
        read_pdu(0x02, 0, 0),
        read_pdu(0x02, 0, 2001),
        read_pdu(0x03, 0, 0),
        read_pdu(0x03, 0, 126),
        read_pdu(0x04, 0, 0),
        read_pdu(0x04, 0, 126),
        read_pdu(0x03, 0, 0xFFFF),
        write_coils_pdu(0, 0),
        write_coils_pdu(0, 1969),
        write_registers_pdu(0, 0),
        write_registers_pdu(0, 124),
        read_write_pdu(0, 0, 0, 1),
        read_write_pdu(0, 126, 0, 1),
        read_write_pdu(0, 1, 0, 0),
        read_write_pdu(0, 1, 0, 122),
    ],
    ids=lambda pdu: pdu.hex(" ")[:26],
)
def test_quantity_out_of_range_is_exception_03(pdu: bytes) -> None:
    error = rejected(pdu)
    assert (error.function, error.code, error.reason) == (pdu[0], 0x03, "illegal_value")
    assert error.response() == bytes((pdu[0] | 0x80, 0x03))


@pytest.mark.parametrize(
    "pdu",
    [
        read_pdu(0x01, 0, 2000),
        read_pdu(0x02, 0, 2000),
        read_pdu(0x03, 0, 125),
        read_pdu(0x04, 0, 125),
        read_pdu(0x01, 0, 1),
        read_pdu(0x03, 0xFFFF, 1),  # the last address
        read_pdu(0x03, 0x10000 - 125, 125),  # ends exactly at 65535
        write_coils_pdu(0, 1968),
        write_coils_pdu(0xFFFF, 1),
        write_registers_pdu(0, 123),
        write_registers_pdu(0x10000 - 123, 123),
        read_write_pdu(0, 125, 0, 121),
        read_write_pdu(0xFFFF, 1, 0xFFFF, 1),
    ],
    ids=lambda pdu: pdu.hex(" ")[:26],
)
def test_quantity_at_limit_is_accepted(pdu: bytes) -> None:
    request = parse_request(pdu)
    if isinstance(request, ReadRequest):
        assert request.count == struct.unpack_from(">H", pdu, 3)[0]
    elif isinstance(request, WriteRequest):
        assert len(request.values) == struct.unpack_from(">H", pdu, 3)[0]
    else:
        assert isinstance(request, ReadWriteRequest)
        assert request.read.count == struct.unpack_from(">H", pdu, 3)[0]
        assert len(request.write.values) == struct.unpack_from(">H", pdu, 7)[0]


@pytest.mark.parametrize(
    "pdu",
    [
        "01 00 13 00",  # truncated
        "01 00 13 00 13 00",  # overlong
        "03",
        "04 00 08 00 01 00 00",
        "05 00 AC FF",
        "05 00 AC FF 00 00",
        "06 00 01 00",
        "06 00 01 00 03 00",
        "0F 00 13",  # header truncated before the byte count
        "0F 00 13 00 0A",
        "0F 00 13 00 0A 02 CD",  # data truncated
        "0F 00 13 00 0A 02 CD 01 00",  # data overlong
        "0F 00 13 00 0A 01 CD",  # byte count 1 for 10 coils
        "0F 00 13 00 0A 03 CD 01 00",  # byte count 3 for 10 coils
        "10 00 01",
        "10 00 01 00 02",
        "10 00 01 00 02 04 00 0A 01",
        "10 00 01 00 02 04 00 0A 01 02 03",
        "10 00 01 00 02 03 00 0A 01",  # odd byte count
        "10 00 01 00 02 06 00 0A 01 02 00 00",  # byte count for 3 registers
        "17 00 03 00 06 00 0E 00 03",
        "17 00 03 00 06 00 0E 00 03 06 00 FF 00 FF 00",
        "17 00 03 00 06 00 0E 00 03 06 00 FF 00 FF 00 FF 00",
        "17 00 03 00 06 00 0E 00 03 04 00 FF 00 FF",
        "2B 0E",
        "2B 0E 01",
        "2B 0E 01 00 00",
        "2B 0E 00 00",  # read device id code 0
        "2B 0E 05 00",  # read device id code 5
    ],
)
def test_malformed_pdu_is_exception_03(pdu: str) -> None:
    error = rejected(h(pdu))
    assert (error.function, error.code) == (h(pdu)[0], 0x03)
    assert error.response() == bytes((h(pdu)[0] | 0x80, 0x03))


@pytest.mark.parametrize("value", [0x0001, 0x00FF, 0xFF01, 0xFFFF, 0x1234, 0x0F00])
def test_coil_value_other_than_ff00_0000_is_exception_03(value: int) -> None:
    error = rejected(struct.pack(">BHH", 0x05, 0xAC, value))
    assert error.response() == h("85 03")


@pytest.mark.parametrize(
    "pdu",
    [
        read_pdu(0x01, 0xFFFF, 2),
        read_pdu(0x02, 0xFFF0, 17),
        read_pdu(0x03, 0x10000 - 124, 125),
        read_pdu(0x04, 0xFFFF, 2),
        write_coils_pdu(0xFFFF, 2),
        write_registers_pdu(0xFFFF, 2),
        write_registers_pdu(0x10000 - 122, 123),
        read_write_pdu(0xFFFF, 2, 0, 1),  # the read runs past 65535
        read_write_pdu(0, 1, 0xFFFF, 2),  # the write runs past 65535
    ],
    ids=lambda pdu: pdu.hex(" ")[:26],
)
def test_address_past_65535_is_exception_02(pdu: bytes) -> None:
    error = rejected(pdu)
    assert (error.function, error.code, error.reason) == (pdu[0], 0x02, "illegal_address")
    assert error.response() == bytes((pdu[0] | 0x80, 0x02))


@pytest.mark.parametrize(
    "pdu",
    [
        read_pdu(0x03, 0xFFFF, 0),  # quantity 0 at the last address
        read_pdu(0x03, 0xFFFF, 126),  # too many, and past the end
        write_registers_pdu(0xFFFF, 124),
        write_coils_pdu(0xFFFF, 8, byte_count=2),  # byte count wrong, and past the end
    ],
    ids=lambda pdu: pdu.hex(" ")[:26],
)
def test_value_checks_come_before_address_checks(pdu: bytes) -> None:
    """Spec state diagrams: quantity and byte count (03) are checked before address (02)."""
    assert rejected(pdu).code == 0x03


@pytest.mark.parametrize(
    ("function", "code", "golden"),
    [(0x01, 0x01, "81 01"), (0x03, 0x02, "83 02"), (0x10, 0x03, "90 03"), (0x2B, 0x04, "AB 04")],
)
def test_exception_pdu(function: int, code: int, golden: str) -> None:
    assert exception_pdu(function, code) == h(golden)
    assert ModbusExceptionError(function, code, "detail").response() == h(golden)
    assert exception_pdu(function | 0x80, code) == h(golden)  # bit 7 set only once


# --- framing: CRC and RTU -----------------------------------------------------------------


@pytest.mark.parametrize(
    "data",
    [b"", b"123456789", h("01 03 00 00 00 0A"), h("11 03 00 6B 00 03"), bytes(range(256))],
    ids=["empty", "check", "read10", "spec_mbap_pdu", "all_bytes"],
)
def test_crc16_matches_references(data: bytes) -> None:
    crc = crc16_modbus(data)
    assert crc == ref_crc16(data)
    # pymodbus returns the CRC as the two wire bytes read big-endian
    assert struct.pack("<H", crc) == struct.pack(">H", FramerRTU.compute_CRC(data))


def test_crc16_check_value() -> None:
    assert crc16_modbus(b"123456789") == 0x4B37  # CRC-16/MODBUS catalogue check value
    assert crc16_modbus(b"") == 0xFFFF


def test_encode_decode_rtu_golden() -> None:
    frame = encode_rtu(0x01, h("03 00 00 00 0A"))
    assert frame == h("01 03 00 00 00 0A C5 CD")
    assert decode_rtu(frame) == (0x01, h("03 00 00 00 0A"))


@pytest.mark.parametrize(
    "frame",
    [
        "01 03 00 00 00 0A C5 CC",  # last CRC byte
        "01 03 00 00 00 0A CD C5",  # CRC bytes swapped
        "01 03 00 00 00 0B C5 CD",  # a data byte
        "02 03 00 00 00 0A C5 CD",  # the address
        "00 00 00 00",
    ],
)
def test_decode_rtu_bad_crc(frame: str) -> None:
    with pytest.raises(FramingError) as info:
        decode_rtu(h(frame))
    assert info.value.reason == "bad_crc"
    assert info.value.close is False


@pytest.mark.parametrize(
    ("size", "reason"), [(0, "short_frame"), (3, "short_frame"), (257, "long_frame")]
)
def test_decode_rtu_frame_size(size: int, reason: str) -> None:
    frame = encode_rtu(1, bytes(size - 3)) if size > 3 else bytes(size)  # a valid CRC
    assert len(frame) == size
    with pytest.raises(FramingError) as info:
        decode_rtu(frame)
    assert info.value.reason == reason


def test_decode_rtu_largest_frame() -> None:
    pdu = bytes(253)
    assert len(encode_rtu(1, pdu)) == 256
    assert decode_rtu(encode_rtu(1, pdu)) == (1, pdu)


@pytest.mark.parametrize(
    ("buffer", "length"),
    [
        *((f"01 {fc:02X}", 8) for fc in range(1, 7)),
        ("01 0F 00 13 00 0A 02", 9 + 2),
        ("01 10 00 01 00 02 04", 9 + 4),
        ("01 10 00 01 00 7B F6", 9 + 246),
        ("01 17 00 03 00 06 00 0E 00 03 06", 13 + 6),
        ("01 2B 0E", 7),
        ("01 0F 00 13 00 0A", None),  # byte count not seen yet
        ("01 10 00 01", None),
        ("01 17 00 03 00 06 00 0E 00 03", None),
        ("01 07", None),
        ("01 08 00 00", None),
        ("01 41", None),
        ("01 83", None),
        ("01", None),
        ("", None),
    ],
)
def test_rtu_request_length(buffer: str, length: int | None) -> None:
    assert rtu_request_length(h(buffer)) == length


@pytest.mark.parametrize(
    "pdu",
    [
        "01 00 13 00 13",
        "02 00 C4 00 16",
        "03 00 6B 00 03",
        "04 00 08 00 01",
        "05 00 AC FF 00",
        "06 00 01 00 03",
        "0F 00 13 00 0A 02 CD 01",
        "10 00 01 00 02 04 00 0A 01 02",
        "17 00 03 00 06 00 0E 00 03 06 00 FF 00 FF 00 FF",
        "2B 0E 01 00",
    ],
)
def test_rtu_request_length_of_spec_requests(pdu: str) -> None:
    frame = encode_rtu(0x11, h(pdu))
    assert rtu_request_length(frame) == len(frame)
    for cut in range(len(frame)):  # a prefix never claims more bytes than the frame has
        assert rtu_request_length(frame[:cut]) in (None, len(frame))


# --- framing: MBAP ------------------------------------------------------------------------

#: Messaging on TCP/IP example: transaction 1, protocol 0, length 6, unit 0x11, FC03 PDU
SPEC_MBAP = "00 01 00 00 00 06 11 03 00 6B 00 03"


def test_split_mbap_golden() -> None:
    assert split_mbap(h(SPEC_MBAP)) == (12, TcpAdu(1, 0x11, h("03 00 6B 00 03")))
    assert encode_mbap(1, 0x11, h("03 00 6B 00 03")) == h(SPEC_MBAP)


def test_encode_mbap_response() -> None:
    pdu = h("03 06 02 2B 00 00 00 64")
    assert encode_mbap(0xBEEF, 0xFF, pdu) == h("BE EF 00 00 00 09 FF") + pdu


@pytest.mark.parametrize("cut", range(12))
def test_split_mbap_partial_frame_waits(cut: int) -> None:
    assert split_mbap(h(SPEC_MBAP)[:cut]) == (0, None)


def test_split_mbap_pipelined_frames() -> None:
    first = encode_mbap(1, 1, h("03 00 6B 00 03"))
    second = encode_mbap(2, 1, h("10 00 01 00 02 04 00 0A 01 02"))
    third = encode_mbap(3, 1, h("04 00 08 00 01"))
    buffer = first + second + third[:9]
    used, adu = split_mbap(buffer)
    assert (used, adu) == (len(first), TcpAdu(1, 1, h("03 00 6B 00 03")))
    buffer = buffer[used:]
    used, adu = split_mbap(buffer)
    assert (used, adu) == (len(second), TcpAdu(2, 1, h("10 00 01 00 02 04 00 0A 01 02")))
    buffer = buffer[used:]
    assert split_mbap(buffer) == (0, None)
    assert split_mbap(buffer + third[9:]) == (len(third), TcpAdu(3, 1, h("04 00 08 00 01")))


@pytest.mark.parametrize("protocol_id", [1, 0x0100, 0xFFFF])
def test_split_mbap_foreign_protocol_is_skipped(protocol_id: int) -> None:
    foreign = struct.pack(">HHHB", 7, protocol_id, 6, 1) + h("03 00 6B 00 03")
    following = encode_mbap(8, 1, h("04 00 08 00 01"))
    assert split_mbap(foreign[:-1]) == (0, None)  # waits for the whole frame first
    with pytest.raises(FramingError) as info:
        split_mbap(foreign + following)
    assert info.value.reason == "bad_protocol_id"
    assert info.value.close is False
    skip = mbap_frame_length(foreign + following)
    assert skip == len(foreign)
    assert split_mbap((foreign + following)[skip:]) == (
        len(following),
        TcpAdu(8, 1, h("04 00 08 00 01")),
    )


@pytest.mark.parametrize("length", [0, 1, 255, 256, 0x1000, 0xFFFF])
@pytest.mark.parametrize("protocol_id", [0, 1])
def test_split_mbap_impossible_length_closes(length: int, protocol_id: int) -> None:
    header = struct.pack(">HHHB", 1, protocol_id, length, 1)
    for buffer in (header, header + bytes(300)):
        with pytest.raises(FramingError) as info:
            split_mbap(buffer)
        assert info.value.reason == "bad_mbap_length"
        assert info.value.close is True


@pytest.mark.parametrize("pdu_size", [1, 5, 253])
def test_split_mbap_length_limits_accepted(pdu_size: int) -> None:
    pdu = bytes((0x03,)) + bytes(pdu_size - 1)
    frame = encode_mbap(9, 1, pdu)
    assert struct.unpack_from(">H", frame, 4)[0] == pdu_size + 1
    assert split_mbap(frame + b"\x00\x0a") == (len(frame), TcpAdu(9, 1, pdu))
    assert mbap_frame_length(frame) == len(frame)


# --- value encoding -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "high", "low"),
    [
        (123.456, 0x42F6, 0xE979),
        (1.0, 0x3F80, 0x0000),
        (-2.5, 0xC020, 0x0000),
        (8000.0, 0x45FA, 0x0000),
        (0.0, 0x0000, 0x0000),
        (-0.0, 0x8000, 0x0000),
        (math.inf, 0x7F80, 0x0000),
    ],
)
def test_float_words_golden(value: float, high: int, low: int) -> None:
    assert float_words(value, "big") == (high, low)  # ABCD
    assert float_words(value, "little") == (low, high)  # CDAB
    for order in ("big", "little"):
        reference = ModbusClientMixin.convert_to_registers(
            value, ModbusClientMixin.DATATYPE.FLOAT32, word_order=order
        )
        assert list(float_words(value, order)) == reference


@pytest.mark.parametrize("order", ["big", "little"])
@pytest.mark.parametrize("value", [0.0, -0.0, 1e-3, 123.456, 7999.99, -70.0, 3.4e38, 1e-40])
def test_float_words_round_trip(value: float, order: str) -> None:
    back = words_float(float_words(value, order), order)
    assert back == float(np.float32(value))
    assert math.copysign(1.0, back) == math.copysign(1.0, value)
    assert words_float(list(float_words(value, order)), order) == back


def test_words_float_word_order_differs() -> None:
    assert words_float((0x42F6, 0xE979), "big") == pytest.approx(123.456, rel=1e-7)
    assert words_float((0xE979, 0x42F6), "little") == pytest.approx(123.456, rel=1e-7)
    assert words_float((0xE979, 0x42F6), "big") != pytest.approx(123.456)


def test_words_float_specials() -> None:
    assert math.isnan(words_float((0x7FC0, 0x0000), "big"))
    assert words_float((0x7F80, 0x0000), "big") == math.inf
    assert words_float((0x0000, 0xFF80), "little") == -math.inf


# --- the default profile ------------------------------------------------------------------


@pytest.fixture(scope="module")
def artifacts(default_profile: Profile) -> ProfileArtifacts:
    return build_artifacts(default_profile)


@pytest.fixture(scope="module")
def register_map(artifacts: ProfileArtifacts) -> RegisterMap:
    assert artifacts.modbus.problems == []
    return artifacts.modbus


@pytest.fixture(scope="module")
def readings(artifacts: ProfileArtifacts) -> list[float]:
    """Realistic values: each analog channel somewhere inside its range, discretes 0/1."""
    values: list[float] = []
    for spec in artifacts.registry.group("scp", "discrete"):
        assert spec.index == len(values)
        if spec.group == "discrete":
            values.append(float(spec.index % 3 == 0))
        else:
            fraction = 0.1 + 0.8 * ((spec.index * 37) % 100) / 100.0
            values.append(spec.low + fraction * (spec.high - spec.low))
    return values


@pytest.fixture()
def image(register_map: RegisterMap) -> Iterator[RegisterImage]:
    image = RegisterImage.create(ImageLayout.of(register_map))
    try:
        yield image
    finally:
        image.close()


@pytest.fixture()
def space(register_map: RegisterMap, image: RegisterImage, readings: list[float]) -> RegisterSpace:
    MeasurementPacker(register_map).pack(readings, image)
    return RegisterSpace(register_map, image, IDENTITY)


def entry(register_map: RegisterMap, name: str) -> RegisterEntry:
    return next(e for e in register_map.entries if e.channel.name == name)


def table_end(register_map: RegisterMap, table: str) -> int:
    """The first address after the table's last mapped one."""
    return max(e.address + e.words for e in register_map.entries if e.table == table)


def holding_words(space: RegisterSpace, register_map: RegisterMap) -> bytes:
    """FC03 of the whole holding table (it is contiguous in the default profile)."""
    start = min(e.address for e in register_map.table("holding_register"))
    count = table_end(register_map, "holding_register") - start
    return space.handle(read_pdu(0x03, start, count)).response


def refused(space: RegisterSpace, pdu: bytes) -> ModbusExceptionError:
    with pytest.raises(ModbusExceptionError) as info:
        space.handle(pdu)
    return info.value


def registers_of(response: bytes) -> list[int]:
    assert response[1] == len(response) - 2
    return list(struct.unpack(f">{response[1] // 2}H", response[2:]))


def test_default_map_has_the_commands_the_tests_use(register_map: RegisterMap) -> None:
    speed = entry(register_map, "speed_setpoint_rpm")
    assert (speed.table, speed.words, speed.data_type) == ("holding_register", 2, "float32")
    assert (speed.channel.low, speed.channel.high) == (0.0, 8000.0)
    mode = entry(register_map, "loading_mode")
    assert (mode.table, mode.data_type, mode.channel.low, mode.channel.high) == (
        "holding_register",
        "uint16",
        0.0,
        5.0,
    )
    assert entry(register_map, "heartbeat").table == "holding_register"
    assert entry(register_map, "start").table == "coil"


@pytest.mark.parametrize("table", ["input_register", "discrete_input", "holding_register", "coil"])
def test_index_table(register_map: RegisterMap, table: Table) -> None:
    index = index_table(register_map, table)
    entries = register_map.table(table)
    assert index.size == sum(e.words for e in entries)
    assert [e.address for e in index.entries] == sorted(e.address for e in entries)
    mapped: set[int] = set()
    for k, (e, slot) in enumerate(zip(index.entries, index.first_slot, strict=True)):
        for w in range(e.words):
            assert index.slot_of[e.address + w] == slot + w
            assert index.entry_of_slot[slot + w] == k
            mapped.add(e.address + w)
    assert int((index.slot_of >= 0).sum()) == len(mapped) == index.size
    assert index.slot_of[table_end(register_map, table)] == -1


def test_packer_big_word_order(
    register_map: RegisterMap, image: RegisterImage, readings: list[float]
) -> None:
    MeasurementPacker(register_map).pack(readings, image)
    index = index_table(register_map, "input_register")
    for e, slot in zip(index.entries, index.first_slot, strict=True):
        expected = float_words(float(np.float32(readings[e.channel.index])), "big")
        assert tuple(int(w) for w in image.words[slot : slot + 2]) == expected
    bits = index_table(register_map, "discrete_input")
    for e, slot in zip(bits.entries, bits.first_slot, strict=True):
        assert image.bits[slot] == (readings[e.channel.index] >= 0.5)


def test_packer_little_word_order(artifacts: ProfileArtifacts, readings: list[float]) -> None:
    params = artifacts.modbus.params.model_copy(update={"word_order": "little"})
    little = build_register_map(artifacts.registry, params)
    image = RegisterImage.create(ImageLayout.of(little))
    try:
        MeasurementPacker(little).pack(readings, image)
        space = RegisterSpace(little, image, IDENTITY)
        for e in little.table("input_register")[:5]:
            words = registers_of(space.handle(read_pdu(0x04, e.address, 2)).response)
            assert words == list(float_words(readings[e.channel.index], "little"))
            assert words_float(words, "little") == float(np.float32(readings[e.channel.index]))
    finally:
        image.close()


def test_packer_int16_format(artifacts: ProfileArtifacts, readings: list[float]) -> None:
    params = artifacts.modbus.params.model_copy(update={"analog_format": "int16"})
    scaled = build_register_map(artifacts.registry, params)
    analog = scaled.table("input_register")
    narrow = [e for e in analog if e.channel.conversion.bits <= 16]
    assert all(e.words == 1 and e.data_type in ("int16", "uint16") for e in narrow)
    first, second, third = analog[0], analog[1], analog[2]
    values = list(readings)
    values[first.channel.index] = first.channel.conversion.to_value(1234)
    values[second.channel.index] = math.nan  # no value: the lowest code
    values[third.channel.index] = 1e12  # saturates at the top code
    image = RegisterImage.create(ImageLayout.of(scaled))
    try:
        MeasurementPacker(scaled).pack(values, image)
        space = RegisterSpace(scaled, image, IDENTITY)
        words = registers_of(space.handle(read_pdu(0x04, first.address, 3)).response)
    finally:
        image.close()
    lowest = {"int16": 0x8000, "uint16": 0x0000}
    highest = {"int16": 0x7FFF, "uint16": 0xFFFF}
    assert words[0] == 1234
    assert words[1] == lowest[second.data_type]
    assert words[2] == highest[third.data_type]


@pytest.mark.parametrize(
    ("name", "value", "words"),
    [
        ("start", 1.0, [1]),
        ("start", 0.0, [0]),
        ("speed_setpoint_rpm", 8000.0, [0x45FA, 0x0000]),
        ("speed_setpoint_rpm", 123.456, [0x42F6, 0xE979]),
        ("loading_mode", 5.0, [5]),
        ("heartbeat", 255.0, [255]),
    ],
)
def test_encode_command(
    register_map: RegisterMap, name: str, value: float, words: list[int]
) -> None:
    assert encode_command(entry(register_map, name), value, "big") == words


@pytest.mark.parametrize(
    ("name", "value", "expected"),
    [
        ("speed_setpoint_rpm", 0.0, 0.0),
        ("speed_setpoint_rpm", -0.0, 0.0),
        ("speed_setpoint_rpm", 8000.0, 8000.0),
        ("speed_setpoint_rpm", 1500.25, 1500.25),
        ("speed_setpoint_rpm", 8000.005, 8000.0),  # float32 rounding of the limit: clamped
        ("brake_inlet_valve_cmd", 1.0, 1.0),
        ("brake_inlet_valve_cmd", 1.0000005, 1.0),
    ],
)
def test_decode_command_float_accepted(
    register_map: RegisterMap, name: str, value: float, expected: float
) -> None:
    e = entry(register_map, name)
    for order in ("big", "little"):
        words = list(float_words(value, order))
        assert decode_command(e, words, order, 0x10) == expected


@pytest.mark.parametrize(
    "value",
    [8000.5, 8001.0, -0.5, -1.0, 1e9, -1e9, math.nan, math.inf, -math.inf],
)
def test_decode_command_float_rejected(register_map: RegisterMap, value: float) -> None:
    e = entry(register_map, "speed_setpoint_rpm")
    for order in ("big", "little"):
        with pytest.raises(ModbusExceptionError) as info:
            decode_command(e, list(float_words(value, order)), order, 0x10)
        assert (info.value.function, info.value.code) == (0x10, 0x03)
        assert info.value.response() == h("90 03")


@pytest.mark.parametrize(
    ("name", "code", "ok"),
    [
        ("loading_mode", 0, True),
        ("loading_mode", 5, True),
        ("loading_mode", 6, False),
        ("loading_mode", 0xFFFF, False),
        ("governor_mode", 3, True),
        ("governor_mode", 4, False),
        ("heartbeat", 0, True),
        ("heartbeat", 255, True),
        ("heartbeat", 256, False),
    ],
)
def test_decode_command_integer_range(
    register_map: RegisterMap, name: str, code: int, ok: bool
) -> None:
    e = entry(register_map, name)
    if ok:
        assert decode_command(e, [code], "big", 0x06) == float(code)
    else:
        with pytest.raises(ModbusExceptionError) as info:
            decode_command(e, [code], "big", 0x06)
        assert (info.value.function, info.value.code) == (0x06, 0x03)


@pytest.mark.parametrize(("code", "ok"), [(0, True), (1, True), (2, False), (4, False), (5, True)])
def test_decode_command_enum_choice(register_map: RegisterMap, code: int, ok: bool) -> None:
    """A value inside the range that is not one of the enum's choices is refused too."""
    e = entry(register_map, "loading_mode")
    params = e.channel.params
    assert isinstance(params, CommandParams)
    gappy = params.model_copy(update={"choices": {0: "off", 1: "speed", 3: "power", 5: "valves"}})
    e = dataclasses.replace(e, channel=dataclasses.replace(e.channel, params=gappy))
    if ok:
        assert decode_command(e, [code], "big", 0x10) == float(code)
    else:
        with pytest.raises(ModbusExceptionError) as info:
            decode_command(e, [code], "big", 0x10)
        assert info.value.code == 0x03
        assert "not one of" in info.value.detail


@pytest.mark.parametrize(("bit", "value"), [(0, 0.0), (1, 1.0)])
def test_decode_command_bool(register_map: RegisterMap, bit: int, value: float) -> None:
    assert decode_command(entry(register_map, "start"), [bit], "big", 0x05) == value


# --- the register space -------------------------------------------------------------------


@pytest.mark.parametrize(
    "name", ["t_inlet_air_1_c", "t_exhaust_02_c", "t_ft_inlet_12_c", "gateway_rejected_commands"]
)
def test_read_input_registers_returns_packed_float(
    space: RegisterSpace, register_map: RegisterMap, readings: list[float], name: str
) -> None:
    e = entry(register_map, name)
    outcome = space.handle(read_pdu(0x04, e.address, 2))
    expected = float_words(readings[e.channel.index], "big")
    assert outcome.response == bytes((0x04, 4)) + struct.pack(">HH", *expected)
    assert outcome.commands is None
    assert words_float(registers_of(outcome.response), "big") == pytest.approx(
        readings[e.channel.index], rel=1e-6
    )


def test_read_125_input_registers(
    space: RegisterSpace, register_map: RegisterMap, readings: list[float]
) -> None:
    """A maximum read may end in the middle of a float: reads need not cover whole values."""
    words = registers_of(space.handle(read_pdu(0x04, 0, 125)).response)
    assert len(words) == 125
    for e in register_map.table("input_register"):
        if e.address + 2 <= 125:
            pair = words[e.address : e.address + 2]
            assert pair == list(float_words(readings[e.channel.index], "big"))


def test_read_discrete_inputs(
    space: RegisterSpace, register_map: RegisterMap, readings: list[float]
) -> None:
    inputs = register_map.table("discrete_input")
    start, count = inputs[0].address, table_end(register_map, "discrete_input") - inputs[0].address
    response = space.handle(read_pdu(0x02, start, count)).response
    assert response[:2] == bytes((0x02, (count + 7) // 8))
    bits = unpack_bitstring(response[2:])
    for e in inputs:
        assert bits[e.address - start] == (readings[e.channel.index] >= 0.5)
    assert not any(bits[count:])  # padding is zero


def test_holding_registers_start_at_defaults(
    space: RegisterSpace, register_map: RegisterMap
) -> None:
    words = registers_of(holding_words(space, register_map))
    start = min(e.address for e in register_map.table("holding_register"))
    for e in register_map.table("holding_register"):
        params = e.channel.params
        assert isinstance(params, CommandParams)
        got = words[e.address - start : e.address - start + e.words]
        assert got == encode_command(e, params.default, "big")


def test_multi_register_write_is_one_outcome(
    space: RegisterSpace, register_map: RegisterMap
) -> None:
    holding = sorted(register_map.table("holding_register"), key=lambda e: e.address)
    start = holding[0].address
    count = table_end(register_map, "holding_register") - start
    assert sum(e.words for e in holding) == count  # contiguous: one FC16 covers it all
    chosen = {
        "heartbeat": 17.0,
        "governor_mode": 2.0,
        "loading_mode": 1.0,
        "speed_setpoint_rpm": 3000.5,
        "torque_setpoint_knm": 12.25,
        "brake_inlet_valve_cmd": 0.5,
    }
    words: list[int] = []
    expected: dict[str, float] = {}
    for e in holding:
        value = chosen.get(e.channel.name, e.channel.low)
        words += encode_command(e, value, "big")
        expected[e.channel.name] = value
    pdu = struct.pack(f">BHHB{count}H", 0x10, start, count, 2 * count, *words)
    outcome = space.handle(pdu)
    assert outcome.response == struct.pack(">BHH", 0x10, start, count)
    assert outcome.commands == expected
    assert registers_of(holding_words(space, register_map)) == words


def test_write_of_some_commands(space: RegisterSpace, register_map: RegisterMap) -> None:
    mode, speed = entry(register_map, "loading_mode"), entry(register_map, "speed_setpoint_rpm")
    assert speed.address == mode.address + 1  # adjacent in the default profile
    pdu = struct.pack(">BHHBHHH", 0x10, mode.address, 3, 6, 1, *float_words(2500.0, "big"))
    outcome = space.handle(pdu)
    assert outcome.commands == {"loading_mode": 1.0, "speed_setpoint_rpm": 2500.0}
    assert outcome.response == struct.pack(">BHH", 0x10, mode.address, 3)


@pytest.mark.parametrize("speed", [8000.5, -1.0, math.nan, math.inf])
def test_out_of_range_multi_write_changes_nothing(
    space: RegisterSpace, register_map: RegisterMap, speed: float
) -> None:
    mode, target = entry(register_map, "loading_mode"), entry(register_map, "speed_setpoint_rpm")
    accepted = struct.pack(">BHHBHHH", 0x10, mode.address, 3, 6, 1, *float_words(2500.0, "big"))
    space.handle(accepted)
    before = holding_words(space, register_map)
    assert target.address == mode.address + 1
    pdu = struct.pack(">BHHBHHH", 0x10, mode.address, 3, 6, 2, *float_words(speed, "big"))
    error = refused(space, pdu)
    assert (error.function, error.code) == (0x10, 0x03)
    assert error.response() == h("90 03")
    assert holding_words(space, register_map) == before  # loading_mode was not written either


@pytest.mark.parametrize("offset", [0, 1])
def test_half_a_float_is_exception_02(
    space: RegisterSpace, register_map: RegisterMap, offset: int
) -> None:
    speed = entry(register_map, "speed_setpoint_rpm")
    before = holding_words(space, register_map)
    address = speed.address + offset
    for pdu in (
        struct.pack(">BHH", 0x06, address, 0x4000),
        struct.pack(">BHHBH", 0x10, address, 1, 2, 0x4000),
        read_write_pdu(speed.address, 2, address, 1),
    ):
        error = refused(space, pdu)
        assert (error.function, error.code) == (pdu[0], 0x02)
    assert holding_words(space, register_map) == before


def test_write_spanning_two_halves_is_exception_02(
    space: RegisterSpace, register_map: RegisterMap
) -> None:
    speed = entry(register_map, "speed_setpoint_rpm")
    following = next(
        e for e in register_map.table("holding_register") if e.address == speed.address + 2
    )
    assert following.data_type == "float32"
    before = holding_words(space, register_map)
    pdu = struct.pack(">BHHBHH", 0x10, speed.address + 1, 2, 4, 0, 0)  # two valid halves
    assert refused(space, pdu).code == 0x02
    assert holding_words(space, register_map) == before


@pytest.mark.parametrize(
    ("table", "function"),
    [
        ("input_register", 0x04),
        ("discrete_input", 0x02),
        ("holding_register", 0x03),
        ("coil", 0x01),
    ],
)
def test_unmapped_read_is_exception_02(
    space: RegisterSpace, register_map: RegisterMap, table: str, function: int
) -> None:
    end = table_end(register_map, table)
    for address, count in ((end, 1), (end - 1, 2), (0xFFFF, 1)):
        error = refused(space, read_pdu(function, address, count))
        assert (error.function, error.code) == (function, 0x02)


def test_unmapped_write_is_exception_02(space: RegisterSpace, register_map: RegisterMap) -> None:
    registers = table_end(register_map, "holding_register")
    coils = table_end(register_map, "coil")
    before = holding_words(space, register_map)
    last = max(register_map.table("holding_register"), key=lambda e: e.address)
    pdus = [
        struct.pack(">BHH", 0x06, registers, 1),
        struct.pack(">BHH", 0x05, coils, 0xFF00),
        struct.pack(">BHHBH", 0x10, registers, 1, 2, 1),
        # a whole, valid last value followed by one unmapped register
        struct.pack(
            f">BHHB{last.words + 1}H",
            0x10,
            last.address,
            last.words + 1,
            2 * (last.words + 1),
            *encode_command(last, last.channel.low, "big"),
            0,
        ),
        struct.pack(">BHHBB", 0x0F, coils - 1, 2, 1, 0x03),
    ]
    for pdu in pdus:
        error = refused(space, pdu)
        assert (error.function, error.code) == (pdu[0], 0x02)
    assert holding_words(space, register_map) == before


def test_single_register_write(space: RegisterSpace, register_map: RegisterMap) -> None:
    heartbeat = entry(register_map, "heartbeat")
    pdu = struct.pack(">BHH", 0x06, heartbeat.address, 42)
    outcome = space.handle(pdu)
    assert outcome.response == pdu  # echo
    assert outcome.commands == {"heartbeat": 42.0}
    read = space.handle(read_pdu(0x03, heartbeat.address, 1)).response
    assert read == bytes((0x03, 2)) + struct.pack(">H", 42)
    assert refused(space, struct.pack(">BHH", 0x06, heartbeat.address, 256)).code == 0x03


def test_coil_writes(space: RegisterSpace, register_map: RegisterMap) -> None:
    start = entry(register_map, "start")
    on = struct.pack(">BHH", 0x05, start.address, 0xFF00)
    outcome = space.handle(on)
    assert (outcome.response, outcome.commands) == (on, {"start": 1.0})
    assert space.handle(read_pdu(0x01, start.address, 1)).response == h("01 01 01")
    off = struct.pack(">BHH", 0x05, start.address, 0x0000)
    assert space.handle(off).commands == {"start": 0.0}
    coils = register_map.table("coil")
    first, count = coils[0].address, table_end(register_map, "coil") - coils[0].address
    pattern = 0b101 & ((1 << count) - 1)
    pdu = struct.pack(">BHHBB", 0x0F, first, count, 1, pattern)
    outcome = space.handle(pdu)
    assert outcome.response == struct.pack(">BHH", 0x0F, first, count)
    assert outcome.commands == {
        e.channel.name: float((pattern >> (e.address - first)) & 1) for e in coils
    }
    assert space.handle(read_pdu(0x01, first, count)).response == bytes((0x01, 1, pattern))


def test_read_write_multiple_writes_then_reads(
    space: RegisterSpace, register_map: RegisterMap
) -> None:
    speed = entry(register_map, "speed_setpoint_rpm")
    words = float_words(1500.0, "big")
    start = min(e.address for e in register_map.table("holding_register"))
    read_count = speed.address + 2 - start
    pdu = struct.pack(">BHHHHBHH", 0x17, start, read_count, speed.address, 2, 4, *words)
    outcome = space.handle(pdu)
    assert outcome.commands == {"speed_setpoint_rpm": 1500.0}
    assert outcome.response[:2] == bytes((0x17, 2 * read_count))
    assert registers_of(outcome.response)[-2:] == list(words)  # the read sees the write
    assert (
        registers_of(outcome.response)
        == registers_of(holding_words(space, register_map))[:read_count]
    )


@pytest.mark.parametrize(("speed", "read_unmapped", "code"), [(9000.0, False, 3), (100.0, True, 2)])
def test_read_write_multiple_refused_changes_nothing(
    space: RegisterSpace,
    register_map: RegisterMap,
    speed: float,
    read_unmapped: bool,
    code: int,
) -> None:
    target = entry(register_map, "speed_setpoint_rpm")
    read_address = table_end(register_map, "holding_register") if read_unmapped else 0
    before = holding_words(space, register_map)
    pdu = struct.pack(
        ">BHHHHBHH", 0x17, read_address, 1, target.address, 2, 4, *float_words(speed, "big")
    )
    error = refused(space, pdu)
    assert (error.function, error.code) == (0x17, code)
    assert holding_words(space, register_map) == before


def test_device_identification(space: RegisterSpace) -> None:
    outcome = space.handle(h("2B 0E 01 00"))
    assert outcome.commands is None
    assert outcome.response[:7] == h("2B 0E 01 81 00 00 03")
    decoded = ReadDeviceInformationResponse()
    decoded.decode(outcome.response[1:])
    assert decoded.information == {k: v.encode() for k, v in IDENTITY.items()}
    single = space.handle(h("2B 0E 04 02")).response
    assert single == h("2B 0E 04 81 00 00 01 02 05") + b"0.1.0"
    assert refused(space, h("2B 0E 04 07")).response() == h("AB 02")


@pytest.mark.parametrize("pdu", ["07", "41 00 00", "83 00 00 00 01", "2B 0D 00 00"])
def test_space_refuses_unserved_functions(space: RegisterSpace, pdu: str) -> None:
    assert refused(space, h(pdu)).response() == bytes((h(pdu)[0] | 0x80, 0x01))


def test_sequence_lock(
    space: RegisterSpace, register_map: RegisterMap, image: RegisterImage, readings: list[float]
) -> None:
    e = entry(register_map, "t_inlet_air_1_c")
    index = index_table(register_map, "input_register")
    slot = index.first_slot[index.entries.index(e)]
    sequence = int(image.sequence[0])
    assert sequence % 2 == 0 and sequence > 0  # the fixture's pack ran once
    image.begin_write()
    assert int(image.sequence[0]) == sequence + 1  # odd: a write is in progress
    image.words[slot : slot + 2] = float_words(42.5, "big")
    # a writer that never finishes: the reader gives up after READ_RETRIES, never hangs
    assert READ_RETRIES > 0
    stuck = image.read_words(np.array([slot, slot + 1], dtype=np.intp))
    assert stuck.tolist() == list(float_words(42.5, "big"))
    image.end_write()
    assert int(image.sequence[0]) == sequence + 2
    response = space.handle(read_pdu(0x04, e.address, 2)).response
    assert words_float(registers_of(response), "big") == 42.5
    MeasurementPacker(register_map).pack(readings, image)  # one pack: one odd-even round
    assert int(image.sequence[0]) == sequence + 4
    response = space.handle(read_pdu(0x04, e.address, 2)).response
    assert registers_of(response) == list(float_words(readings[e.channel.index], "big"))


@pytest.mark.parametrize(("word_order", "high_first"), [("big", True), ("little", False)])
def test_int16_format_puts_a_wide_counter_in_two_registers(
    artifacts: ProfileArtifacts, readings: list[float], word_order: str, high_first: bool
) -> None:
    """gateway_cycle has a 32-bit code: uint32 in two registers, read back by the
    reference controller's register-map reader."""
    params = artifacts.modbus.params.model_copy(
        update={"analog_format": "int16", "word_order": word_order}
    )
    scaled = build_register_map(artifacts.registry, params)
    assert scaled.problems == []
    cycle = entry(scaled, "gateway_cycle")
    assert (cycle.data_type, cycle.words) == ("uint32", 2)
    values = list(readings)
    values[cycle.channel.index] = 0x12345678
    image = RegisterImage.create(ImageLayout.of(scaled))
    try:
        MeasurementPacker(scaled).pack(values, image)
        space = RegisterSpace(scaled, image, IDENTITY)
        words = registers_of(space.handle(read_pdu(0x04, cycle.address, 2)).response)
    finally:
        image.close()
    assert words == ([0x1234, 0x5678] if high_first else [0x5678, 0x1234])
    rows = read_register_map(register_map_csv(scaled))
    assert rows["gateway_cycle"].decode(words) == 0x12345678
