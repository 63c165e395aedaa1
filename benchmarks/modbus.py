"""Modbus benchmark: requests/s of the gateway's server beside a bare pymodbus server, and
the real-time loop's lateness while four clients poll flat out.

Request rates: ``read_input_registers`` of 10 and of 100 registers from 1 and 4 client
processes, each a lean raw-socket client (one prepared request, send, read the answer)
so that the servers, not the clients, are what is measured. The gateway runs at 1 kHz
(plant, channels, CAN on the virtual bus) in this process the whole time, so both
servers are measured beside the same background load; the bare server is pymodbus 3.16's
``ModbusTcpServer`` over a ``SimDevice`` of 200 input registers, in its own process.

Jitter: the bare loop (sleep-then-spin to absolute 1 ms deadlines, no work) and the
gateway's cycle lateness, each measured while 4 clients poll the gateway's server flat
out. Goal: p50 and p99 lateness within 1.25x the bare loop's under that load.

Floods: the gateway's deadline misses while 2 client processes pipeline requests flat out
(batches of 100), once illegal-function frames (each refused and counted) and once valid
reads of 10 registers, in alternating rounds of the same run. Refusals are counted in the
server process and reach the cycle aggregated, so a flood of bad requests must cost the
loop no more than the same flood of valid reads. Goal: misses within 1.25x.

Run: ``python benchmarks/modbus.py [--seconds 3] [--jitter-seconds 20] [--flood-seconds 5]``.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import struct
import subprocess
import sys
import threading
import time

from hilgw.endpoints.modbus.endpoint import ModbusEndpoint
from hilgw.launch import build_gateway
from hilgw.runtime.gateway import Gateway
from hilgw.runtime.scheduling import bare_loop
from hilgw.runtime.timing import LatenessStats

BARE_REGISTERS = 200


def client_main(port: int, count: int, seconds: float) -> None:
    """One client process: as many requests as it gets answered in ``seconds``."""
    sock = socket.create_connection(("127.0.0.1", port))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    expected = 9 + 2 * count
    deadline = time.perf_counter() + seconds
    try:
        served, errors = _poll(sock, count, expected, deadline)
    except ConnectionError:  # the server stopped first (the jitter clients outlive it)
        served = errors = 0
    sock.close()
    print(served, errors)


def _poll(sock: socket.socket, count: int, expected: int, deadline: float) -> tuple[int, int]:
    served = errors = tid = 0
    while time.perf_counter() < deadline:
        tid = (tid + 1) & 0xFFFF
        sock.sendall(struct.pack(">HHHBBHH", tid, 0, 6, 1, 4, 0, count))
        answer = b""
        while len(answer) < 9:
            chunk = sock.recv(4096)
            if not chunk:
                raise ConnectionResetError("server closed the connection")
            answer += chunk
        while answer[7] == 4 and len(answer) < expected:
            answer += sock.recv(4096)
        if answer[7] == 4 and len(answer) == expected:
            served += 1
        else:
            errors += 1
    return served, errors


FLOOD_BATCH = 100
FLOOD_PDUS = {  # kind: (request PDU, answer bytes)
    "bad": (bytes((0x41,)), 9),  # an unknown function: exception 01
    "read": (struct.pack(">BHH", 0x04, 0, 10), 9 + 20),
}


def flood_main(port: int, kind: str, seconds: float) -> None:
    """One flood client: batches of pipelined requests, each batch's answers read."""
    pdu, size = FLOOD_PDUS[kind]
    sock = socket.create_connection(("127.0.0.1", port))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    batch = b"".join(struct.pack(">HHHB", k, 0, len(pdu) + 1, 1) + pdu for k in range(FLOOD_BATCH))
    want = FLOOD_BATCH * size
    sent = 0
    deadline = time.perf_counter() + seconds
    try:
        while time.perf_counter() < deadline:
            sock.sendall(batch)
            got = 0
            while got < want:
                chunk = sock.recv(65536)
                if not chunk:
                    raise ConnectionResetError("server closed the connection")
                got += len(chunk)
            sent += FLOOD_BATCH
    except ConnectionError:
        pass
    sock.close()
    print(sent)


def flood_round(gateway: Gateway, port: int, kind: str, seconds: float) -> tuple[int, int, int]:
    """(deadlines missed, cycles run, requests answered) while 2 clients flood ``kind``."""
    procs = [
        subprocess.Popen(
            _self("--flood", port, kind, seconds + 1.0), stdout=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    time.sleep(0.5)
    gateway.clock.stats = LatenessStats()
    time.sleep(seconds)
    summary = gateway.clock.stats.summary()
    answered = sum(int(proc.communicate(timeout=60)[0] or 0) for proc in procs)
    return int(summary["overruns"]), int(summary["cycles"]), answered


def bare_server_main(port: int) -> None:
    """pymodbus 3.16 alone: the peer the gateway's server is compared with."""
    from pymodbus.server import ModbusTcpServer
    from pymodbus.simulator import DataType, SimData, SimDevice

    async def serve() -> None:
        device = SimDevice(
            1,
            simdata=(
                [SimData(0, count=16, values=False, datatype=DataType.BITS)],
                [SimData(0, count=16, values=False, datatype=DataType.BITS)],
                [SimData(0, count=16, values=0, datatype=DataType.REGISTERS)],
                [SimData(0, count=BARE_REGISTERS, values=0x1234, datatype=DataType.REGISTERS)],
            ),
        )
        server = ModbusTcpServer(device, address=("127.0.0.1", port))
        print("ready", flush=True)
        await server.serve_forever()

    asyncio.run(serve())


def _self(*args: object) -> list[str]:
    return [sys.executable, os.path.abspath(__file__), *map(str, args)]


def request_rate(port: int, clients: int, count: int, seconds: float) -> tuple[float, int]:
    """(requests/s answered in total, errors) from ``clients`` client processes."""
    procs = [
        subprocess.Popen(_self("--client", port, count, seconds), stdout=subprocess.PIPE, text=True)
        for _ in range(clients)
    ]
    served = errors = 0
    for proc in procs:
        out, _ = proc.communicate(timeout=seconds + 60)
        a, b = out.split()
        served, errors = served + int(a), errors + int(b)
    return served / seconds, errors


def _clients(port: int, seconds: float) -> list[subprocess.Popen[str]]:
    """Four client processes polling 10 registers flat out for ``seconds``."""
    return [
        subprocess.Popen(_self("--client", port, 10, seconds), stdout=subprocess.PIPE, text=True)
        for _ in range(4)
    ]


def _wait(clients: list[subprocess.Popen[str]]) -> None:
    for proc in clients:
        proc.communicate(timeout=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per request-rate point")
    parser.add_argument("--jitter-seconds", type=float, default=20.0)
    parser.add_argument(
        "--flood-seconds", type=float, default=5.0, help="per flood round (0: no floods)"
    )
    parser.add_argument("--flood-rounds", type=int, default=3, help="rounds of each kind")
    parser.add_argument("--port", type=int, default=15020)
    parser.add_argument(
        "--rt-priority",
        type=int,
        default=50,
        help="SCHED_FIFO priority of both loops (0: normal scheduling for both)",
    )
    args = parser.parse_args()
    bare_port, ours_port = args.port, args.port + 1

    bare = subprocess.Popen(_self("--bare-server", bare_port), stdout=subprocess.PIPE, text=True)
    assert bare.stdout is not None
    bare.stdout.readline()  # "ready"
    time.sleep(0.5)
    gateway = build_gateway(
        None,
        time_mode="realtime",
        can_interface="virtual",
        can_channel=f"mbbench-{os.getpid()}",
        socketcand_port=0,
        modbus_port=ours_port,
        zenoh_listen="off",
        start_speed_rpm=6500,
        start_power_kw=12000,
        realtime_priority=args.rt_priority or None,
        opcua_port=-1,
    )
    runner = threading.Thread(target=gateway.run, daemon=True)
    runner.start()
    modbus = next(e for e in gateway.endpoints if e.kind == "modbus")
    while not modbus.running:
        time.sleep(0.05)
    rows = []
    try:
        for clients in (1, 4):
            for count in (10, 100):
                theirs, bare_errors = request_rate(bare_port, clients, count, args.seconds)
                ours, our_errors = request_rate(ours_port, clients, count, args.seconds)
                rows.append((clients, count, theirs, ours, bare_errors + our_errors))
        # jitter under load: 4 clients flat out on the gateway's server
        loaded = _clients(ours_port, args.jitter_seconds + 2)
        time.sleep(1.0)
        gateway.clock.stats = LatenessStats()  # the gateway's cycles under this load only
        time.sleep(args.jitter_seconds)
        ours_stats = gateway.clock.stats
        ours_requests = modbus.server_stats()["requests"]
        _wait(loaded)
        gateway.clock.stats = LatenessStats()  # ours_stats ends here, as the clients do
        # floods: bad requests and valid reads in alternating rounds
        floods = {"bad": [0, 0, 0], "read": [0, 0, 0]}
        rejected_before = modbus.counters["rejected"]
        for _ in range(args.flood_rounds if args.flood_seconds > 0 else 0):
            for kind in ("read", "bad"):
                for k, value in enumerate(
                    flood_round(gateway, ours_port, kind, args.flood_seconds)
                ):
                    floods[kind][k] += value
        time.sleep(0.3)  # the refusals' counters are brought up to date every 0.1 s
        refused = modbus.counters["rejected"] - rejected_before
        poll_items_max = modbus.counters["poll_items_max"]
    finally:
        gateway.stop_event.set()
        runner.join(10)
    # the bare loop under the same load: the same server, standing alone, and 4 clients
    standalone = ModbusEndpoint(modbus.register_map, list(modbus.readings), "bare-loop")
    standalone.start()
    try:
        loaded = _clients(ours_port, args.jitter_seconds + 2)
        time.sleep(1.0)
        bare_stats, _ = bare_loop(args.jitter_seconds, args.rt_priority)
        _wait(loaded)
    finally:
        standalone.stop()
    bare.terminate()
    bare.wait(10)

    print("| clients | registers | bare pymodbus req/s | gateway req/s | ratio (goal >= 0.90) |")
    print("|---|---|---|---|---|")
    for clients, count, theirs, ours, errors in rows:
        note = f" ({errors} errors)" if errors else ""
        print(f"| {clients} | {count} | {theirs:.0f} | {ours:.0f}{note} | {ours / theirs:.2f}x |")
    print()
    policy = f"SCHED_FIFO {args.rt_priority}" if args.rt_priority else "normal scheduling"
    print(
        f"| lateness under 4 polling clients ({policy}) | bare loop | gateway | ratio (<= 1.25) |"
    )
    print("|---|---|---|---|")
    b, g = bare_stats.summary(), ours_stats.summary()
    for key in ("lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms"):
        ratio = g[key] / b[key] if b[key] > 0 else float("nan")
        print(f"| {key} | {b[key]:.3f} | {g[key]:.3f} | {ratio:.2f}x |")
    print(
        f"| deadline misses | {b['overruns']:.0f} of {b['cycles']:.0f} | "
        f"{g['overruns']:.0f} of {g['cycles']:.0f} | |"
    )
    print(f"| Modbus requests served in total | | {ours_requests} | |")
    if floods["read"][1] and floods["bad"][1]:
        print()
        head = f"| 2 flooding clients ({policy}) | deadlines missed | of | share | answered |"
        print(head)
        print("|---|---|---|---|---|")
        shares = {}
        for kind, label in (("read", "valid reads (10 registers)"), ("bad", "illegal function")):
            misses, cycles, answered = floods[kind]
            deadlines = cycles + misses  # each deadline is met by a cycle or skipped
            shares[kind] = misses / deadlines
            print(f"| {label} | {misses} | {deadlines} | {shares[kind]:.1%} | {answered} |")
        if shares["read"] > 0:
            ratio = f"{shares['bad'] / shares['read']:.2f}x"
        else:  # nothing to compare with: the count of misses says it
            ratio = "n/a (no miss with valid reads)"
        print(f"| bad / valid (goal <= 1.25) | | | {ratio} | |")
        print(f"| refusals counted | {refused} | most items one poll took | {poll_items_max} | |")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--client":
        client_main(int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]))
    elif len(sys.argv) > 1 and sys.argv[1] == "--flood":
        flood_main(int(sys.argv[2]), sys.argv[3], float(sys.argv[4]))
    elif len(sys.argv) > 1 and sys.argv[1] == "--bare-server":
        bare_server_main(int(sys.argv[2]))
    else:
        main()
