"""A day in a test hall, compressed: the default bench for ``--minutes`` (20 by default)
with the clients a hall has attached, well-behaved and not.

The gateway runs as ``hilgw run`` (the Table-2 program from standstill, internal
controllers) with every endpoint on loopback. Attached for the whole run:

- a SCADA poller: Modbus FC04 reads at 10 Hz (pymodbus);
- a monitoring subscriber on ``hilgw/**`` (every publication counted);
- ``meta/health`` every second, each reply's latency measured;
- misbehaving clients: bad Modbus requests (100/s), impossible CAN IDs and garbage over
  socketcand (100/s), a 1 MB Zenoh command payload every second (each its own process,
  ``benchmarks/flood_client.py``), four Modbus connections that never send, and once a minute
  a connection that pipelines 2,000 requests and never reads its answers.

Every minute it prints the gateway's RSS (and its Modbus server process's), the deadline
misses in that minute, the cycle's lateness and work p99 (from the health record) and
the slowest health reply; at the end the same for a bare loop of ``--bare-seconds`` run
before and after in this process, the status file's size and its event count, beside the
goals: RSS growth after the first minute <= 2 MB, health replies <= 5 ms.

    python benchmarks/soak.py [--minutes 20] [--bare-seconds 60]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

# this script's folder holds benchmarks/zenoh_stream.py, which would shadow the zenoh package
_HERE = os.path.dirname(os.path.abspath(__file__))

from hilgw.endpoints.zenoh.session import client_session  # noqa: E402
from hilgw.runtime.scheduling import bare_loop  # noqa: E402

CLIENT = Path(_HERE) / "flood_client.py"
ROOT = "hilgw/gpu12-hb"


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
    return port


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


class Hall:
    """The attached clients, each on its own thread or process, until ``stop``."""

    def __init__(self, ports: dict[str, int], seconds: float) -> None:
        self.ports = ports
        self.seconds = seconds
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.health_latency_s: list[float] = []  # this minute's replies
        self.health: dict[str, Any] = {}
        self.subscribed = 0
        self.polls = {"ok": 0, "failed": 0}
        self.idle_reopened = 0
        self.pipeliners = 0
        self.threads: list[threading.Thread] = []
        self.processes: list[subprocess.Popen[str]] = []
        self.session = client_session([f"tcp/127.0.0.1:{ports['zenoh']}"])

    def start(self) -> None:
        self.session.declare_subscriber("hilgw/**", self._count)
        for target in (self._poll_modbus, self._ask_health, self._idle_modbus, self._pipeline):
            thread = threading.Thread(target=target, daemon=True)
            thread.start()
            self.threads.append(thread)
        seconds = str(self.seconds)
        for kind, port, rate in (
            ("modbus-bad", self.ports["modbus"], "100"),
            ("can-bad", self.ports["socketcand"], "100"),
            ("zenoh-big", self.ports["zenoh"], "1"),
        ):
            self.processes.append(
                subprocess.Popen(
                    [sys.executable, str(CLIENT), kind, str(port), seconds, rate, ROOT],
                    stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT,
                    text=True,
                )
            )

    def _count(self, _: Any) -> None:
        self.subscribed += 1

    def _poll_modbus(self) -> None:
        from pymodbus.client import ModbusTcpClient

        client = ModbusTcpClient("127.0.0.1", port=self.ports["modbus"], timeout=1)
        while not self.stop.wait(0.1):
            try:
                if not client.connected:
                    client.connect()
                reply = client.read_input_registers(0, count=16, device_id=1)
                ok = not reply.isError()
            except Exception:
                ok = False
                client.close()
            with self.lock:
                self.polls["ok" if ok else "failed"] += 1
        client.close()

    def _ask_health(self) -> None:
        while not self.stop.wait(1.0):
            started = time.monotonic()
            replies = [r.ok for r in self.session.get(f"{ROOT}/meta/health", timeout=2.0)]
            took = time.monotonic() - started
            answer = next((r for r in replies if r is not None), None)
            with self.lock:
                self.health_latency_s.append(took if answer is not None else float("inf"))
                if answer is not None:
                    self.health = json.loads(answer.payload.to_bytes())

    def _idle_modbus(self) -> None:
        held: list[socket.socket] = []
        while not self.stop.wait(1.0):
            for sock in list(held):  # closed by the server (idle timeout, eviction)?
                try:
                    sock.setblocking(False)
                    if sock.recv(1) == b"":
                        held.remove(sock)
                        sock.close()
                except BlockingIOError:
                    pass
                except OSError:
                    held.remove(sock)
            while len(held) < 4:
                try:
                    held.append(socket.create_connection(("127.0.0.1", self.ports["modbus"]), 2))
                    self.idle_reopened += 1
                except OSError:
                    break
        for sock in held:
            sock.close()

    def _pipeline(self) -> None:
        request = b"".join(struct.pack(">HHHBBHH", k, 0, 6, 1, 0x04, 0, 100) for k in range(2000))
        while not self.stop.wait(60.0):
            try:
                sock = socket.create_connection(("127.0.0.1", self.ports["modbus"]), 2)
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
                sock.setblocking(False)
                with contextlib.suppress(BlockingIOError):
                    sock.send(request)
                self.pipeliners += 1
                self.stop.wait(20.0)  # never read; then leave
                sock.close()
            except OSError:
                pass

    def minute(self) -> tuple[float, dict[str, Any]]:
        """(slowest health reply this minute, newest health record)."""
        with self.lock:
            latencies, self.health_latency_s = self.health_latency_s, []
            return (max(latencies) if latencies else float("nan")), self.health

    def close(self) -> None:
        self.stop.set()
        for process in self.processes:
            process.terminate()
        for process in self.processes:
            process.wait(10)
        for thread in self.threads:
            thread.join(25)
        self.session.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=20.0)
    parser.add_argument("--bare-seconds", type=float, default=60.0)
    args = parser.parse_args()
    seconds = 60.0 * args.minutes
    bare_before, _ = bare_loop(args.bare_seconds)
    ports = {"modbus": free_port(), "socketcand": free_port(), "zenoh": free_port()}
    status_file = Path(tempfile.mkdtemp(prefix="hilgw-soak-")) / "status.json"
    gateway = subprocess.Popen(
        [
            sys.executable, "-m", "hilgw.cli", "run", "--duration", str(seconds + 120), "--quiet",
            "--socketcand-port", str(ports["socketcand"]), "--modbus-port", str(ports["modbus"]),
            "--zenoh-listen", f"tcp/127.0.0.1:{ports['zenoh']}", "--status-json", str(status_file),
            "--opcua-port", str(free_port()),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip
    time.sleep(8.0)  # the Modbus server process is up
    hall = Hall(ports, seconds)
    hall.start()
    print(
        "| minute | gateway RSS, MB | Modbus server RSS, MB | misses | lateness p99, µs | "
        "work p99, µs | slowest health reply, ms | events | polls ok/failed | messages |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    rss: list[float] = []
    misses_before = 0
    started = time.monotonic()
    minute = 0
    while gateway.poll() is None and minute < args.minutes:
        time.sleep(max(0.0, started + 60.0 * (minute + 1) - time.monotonic()))
        if gateway.poll() is not None:
            break
        minute += 1
        slowest, health = hall.minute()
        timing = health.get("timing", {})
        own = rss_mb(gateway.pid)
        server = sum(rss_mb(pid) for pid in children(gateway.pid))
        rss.append(own + server)
        misses = int(timing.get("overruns", 0))
        print(
            f"| {minute} | {own:.1f} | {server:.1f} | {misses - misses_before} | "
            f"{1000 * timing.get('lateness_p99_ms', float('nan')):.1f} | "
            f"{1000 * timing.get('work_p99_ms', float('nan')):.0f} | {1000 * slowest:.1f} | "
            f"{health.get('event_log', {}).get('total', '?')} | "
            f"{hall.polls['ok']}/{hall.polls['failed']} | {hall.subscribed} |",
            flush=True,
        )
        misses_before = misses
    hall.close()
    gateway.send_signal(signal.SIGINT)  # a clean stop: the status file is written
    out, _ = gateway.communicate(timeout=60)
    bare_after, _ = bare_loop(args.bare_seconds)
    bare_before.merge(bare_after)
    growth = rss[-1] - rss[0] if len(rss) > 1 else float("nan")
    print(f"RSS after the first minute: {rss[0]:.1f} -> {rss[-1]:.1f} MB, growth {growth:+.1f} MB "
          "(goal <= 2 MB)")  # fmt: skip
    if status_file.exists():
        record = json.loads(status_file.read_text())
        print(f"status file: {status_file.stat().st_size / 1024:.0f} KiB, "
              f"{len(record.get('events', []))} events")  # fmt: skip
        timing = record.get("timing", {})
        print(f"gateway over the whole run: {timing.get('overruns')} misses of "
              f"{timing.get('cycles')} cycles, lateness p99 "
              f"{1000 * timing.get('lateness_p99_ms', float('nan')):.1f} µs")  # fmt: skip
    print(f"bare loop ({2 * args.bare_seconds:.0f} s, before and after): {bare_before.overruns} "
          f"misses of {bare_before.count} cycles, lateness p99 "
          f"{1e6 * bare_before.percentile(99.0):.1f} µs")  # fmt: skip
    print(f"clients: {hall.idle_reopened} idle Modbus connections opened, {hall.pipeliners} "
          f"non-reading pipeliners, {hall.subscribed} Zenoh messages received")  # fmt: skip
    for process in hall.processes:
        report = (process.stdout.read() if process.stdout else "").strip().splitlines()
        print(f"flood client: {report[-1] if report else 'no report'}")
    print("gateway's last lines:\n" + "\n".join(out.strip().splitlines()[-8:]))


if __name__ == "__main__":
    main()
