"""One flooding client, run as its own process by benchmarks/flood.py and benchmarks/soak.py.

    python benchmarks/flood_client.py KIND PORT SECONDS RATE [ROOT]

KIND is what it sends, at RATE messages/s for SECONDS, to a gateway on 127.0.0.1:PORT:
``modbus-valid`` (FC04 reads of 8 input registers) or ``modbus-bad`` (function 0x41,
answered with exception 01) over Modbus TCP; ``can-valid`` (heartbeat command frames with
counter and CRC) or ``can-bad`` (IDs no CAN frame can carry, and garbage lines) over the
socketcand protocol; ``zenoh-valid`` (``latest/scp/<one channel>`` queries) or
``zenoh-big`` (1 MB command payloads) or ``health`` (``meta/health`` queries) on Zenoh
under ROOT. It prints one JSON line: what it sent and, where there are answers, how many
came back. Loopback only, Zenoh scouting off; every loop ends by itself.
"""

from __future__ import annotations

import json
import socket
import struct
import sys
import time
from collections.abc import Callable

# this script's folder holds benchmarks/zenoh_stream.py, which would shadow the zenoh package

CAN_BAD = [b"< send 800 2 01 02 >", b"< send 20000000 1 00 >", b"garbage outside brackets"]


def paced(seconds: float, rate: float, send: Callable[[int], None]) -> int:
    """Call ``send(k)`` at ``rate`` per second for ``seconds`` (in bursts of 10 ms)."""
    started = time.monotonic()
    sent = 0
    while (now := time.monotonic()) - started < seconds:
        due = int((now - started) * rate) - sent
        for _ in range(due):
            send(sent)
            sent += 1
        time.sleep(0.01)
    return sent


def modbus(port: int, seconds: float, rate: float, valid: bool) -> dict[str, object]:
    sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
    sock.setblocking(False)
    answer_bytes = [0]

    def send(k: int) -> None:
        pdu = struct.pack(">BHH", 0x04, 0, 8) if valid else bytes([0x41, 0, 0])
        sock.sendall(struct.pack(">HHHB", k & 0xFFFF, 0, len(pdu) + 1, 1) + pdu)
        try:  # drain the answers as they come (a well-behaved client reads)
            while chunk := sock.recv(65536):
                answer_bytes[0] += len(chunk)
        except BlockingIOError:
            pass

    sent = paced(seconds, rate, send)
    sock.close()
    return {"sent": sent, "answer_bytes": answer_bytes[0]}


def can_frames(port: int, seconds: float, rate: float, valid: bool) -> dict[str, object]:
    from hilgw.endpoints.can.codec import FrameCodec
    from hilgw.profile.artifacts import build_artifacts
    from hilgw.profile.loader import load_profile

    layout = build_artifacts(load_profile()).can
    frame = next(f for f in layout.frames if any(s.channel.name == "heartbeat" for s in f.signals))
    codec = FrameCodec(frame)
    sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
    for command in (b"", b"< open vcan0 >", b"< rawmode >"):
        if command:
            sock.sendall(command)
        sock.recv(256)
    sock.setblocking(False)

    def send(k: int) -> None:
        if valid:
            values = [
                float(k % 1000) if s.channel.name == "heartbeat" else 0.0 for s in frame.signals
            ]
            data = codec.encode(values, counter=k % 16)
            line = f"< send {frame.frame_id:X} {len(data)} {' '.join(f'{b:02X}' for b in data)} >"
            sock.sendall(line.encode())
        else:
            sock.sendall(CAN_BAD[k % len(CAN_BAD)])
        try:  # the server relays the bus to us: read it, as a client should
            while sock.recv(1 << 16):
                pass
        except BlockingIOError:
            pass

    sent = paced(seconds, rate, send)
    sock.close()
    return {"sent": sent}


def zenoh_client(port: int, root: str, kind: str, seconds: float, rate: float) -> dict[str, object]:
    import zenoh

    from hilgw.endpoints.zenoh.session import client_session

    session = client_session([f"tcp/127.0.0.1:{port}"])
    time.sleep(0.5)
    replies = {"ok": 0, "err": 0}
    latencies: list[float] = []
    big = b"{" + b" " * 999_998 + b"}"
    publisher = session.declare_publisher(
        f"{root}/cmd", congestion_control=zenoh.CongestionControl.BLOCK
    )
    selector = f"{root}/meta/health" if kind == "health" else f"{root}/latest/scp/n_fr_pickup_1_rpm"

    def send(_: int) -> None:
        if kind == "zenoh-big":
            publisher.put(big)
            return
        started = time.monotonic()
        for reply in session.get(selector, timeout=2.0):
            replies["ok" if reply.ok is not None else "err"] += 1
        latencies.append(time.monotonic() - started)

    try:
        sent = paced(seconds, rate, send)
    finally:
        session.close()
    latencies.sort()
    result: dict[str, object] = {"sent": sent, **replies}
    if latencies:
        result["reply_p50_ms"] = 1000 * latencies[len(latencies) // 2]
        result["reply_p99_ms"] = (
            1000 * latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))]
        )
        result["reply_max_ms"] = 1000 * latencies[-1]
    return result


def main() -> None:
    kind, port, seconds, rate = (
        sys.argv[1],
        int(sys.argv[2]),
        float(sys.argv[3]),
        float(sys.argv[4]),
    )
    root = sys.argv[5] if len(sys.argv) > 5 else "hilgw/gpu12-hb"
    if kind.startswith("modbus"):
        result = modbus(port, seconds, rate, kind == "modbus-valid")
    elif kind.startswith("can"):
        result = can_frames(port, seconds, rate, kind == "can-valid")
    else:
        result = zenoh_client(port, root, kind, seconds, rate)
    print(json.dumps({"kind": kind, **result}), flush=True)


if __name__ == "__main__":
    main()
