"""OPC UA benchmark: our server beside a bare asyncua server, and what a subscriber costs
the 1 kHz loop.

1. Throughput, while the gateway runs (so both servers share the machine with its 1 kHz
   loop): a client in another process reads the 200-odd SCP and discrete variables
   (one Read request of all of them, back to back) for ``--seconds``, then subscribes to
   them (publishing interval 100 ms) for as long; the same client against a bare asyncua
   server (another process) with the same variables, node ids and channel rates, updated
   from a 10 ms timer (at most 100 Hz each, as our server's 10 ms refresh) with nothing
   behind it. Goal: ours >= 0.9x the bare server's.
2. Loop cost: the gateway at 1 kHz (real time) with its OPC UA endpoint, in interleaved
   rounds with and without a subscription (another process, connected throughout,
   subscribes to the 200 variables at 100 ms in every second round);
   the cycle lateness p99 (``gateway.clock.stats``, fresh each round) of the two.
   Goal: with <= 1.25x without.

Run: ``python benchmarks/opcua.py [--seconds 3] [--rounds 5] [--round-seconds 5]``
(about 2 minutes); ``--cpu N`` (default: the last CPU, as ``benchmarks/loop.py``) gives
the cycle that CPU alone, ``--rt-priority P`` SCHED_FIFO. Internal modes
(``--bare-server``, ``--client``, ``--subscriber``) are the helper processes.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

PUBLISHING_INTERVAL_MS = 100.0


# -- helper processes --


async def bare_server(port: int, spec_file: str) -> None:
    """A bare asyncua server: the same variables, updated at their rates, nothing else."""
    from asyncua import Server, ua

    from hilgw.endpoints.opcua.serve import SERVER_NICE

    os.nice(SERVER_NICE)  # as our server process: like for like
    specs: list[tuple[str, float]] = json.loads(Path(spec_file).read_text())
    server = Server()
    await server.init()
    server.set_endpoint(f"opc.tcp://127.0.0.1:{port}")
    idx = await server.register_namespace("urn:bare")
    folder = await server.nodes.objects.add_folder(ua.NodeId("scp", idx), "SCP")
    nodes = []
    for identifier, _ in specs:
        nodes.append(await folder.add_variable(ua.NodeId(identifier, idx), identifier, 0.0))
    await server.start()
    print("ready", flush=True)
    rng = random.Random(1)
    next_s = [0.0] * len(specs)
    loop = asyncio.get_running_loop()
    try:
        while True:
            now = loop.time()
            for k, (_, rate) in enumerate(specs):
                if now >= next_s[k]:
                    next_s[k] = now + 1.0 / min(rate, 100.0)
                    value = ua.DataValue(ua.Variant(rng.random(), ua.VariantType.Double))
                    await server.write_attribute_value(nodes[k].nodeid, value)
            await asyncio.sleep(0.01)
    finally:
        await server.stop()


async def client(url: str, node_file: str, seconds: float) -> None:
    """Reads/s, then subscription notifications/s, printed as JSON."""
    from asyncua import Client, ua

    ids: list[str] = json.loads(Path(node_file).read_text())
    async with Client(url) as c:
        nodes = [c.get_node(i) for i in ids]
        reads, started = 0, time.perf_counter()
        while time.perf_counter() - started < seconds:
            await c.read_attributes(nodes, ua.AttributeIds.Value)
            reads += 1
        read_s = time.perf_counter() - started
        seen = [0]

        class Handler:
            def datachange_notification(self, node: Any, value: Any, data: Any) -> None:
                seen[0] += 1

        sub = await c.create_subscription(PUBLISHING_INTERVAL_MS, Handler())
        await sub.subscribe_data_change(nodes, queuesize=50)
        await asyncio.sleep(1.0)
        seen[0] = 0
        await asyncio.sleep(seconds)
        notes = seen[0]
        await sub.delete()
    print(
        json.dumps(
            {"reads": reads / read_s, "values": len(ids) * reads / read_s, "notes": notes / seconds}
        ),
        flush=True,
    )


async def subscriber(url: str, node_file: str) -> None:
    """One session for the whole run: ``on`` on stdin subscribes (answers ``ready``),
    ``off`` deletes the subscription (answers ``ready``), end of input ends it."""
    from asyncua import Client

    ids: list[str] = json.loads(Path(node_file).read_text())

    class Handler:
        def datachange_notification(self, node: Any, value: Any, data: Any) -> None:
            pass

    loop = asyncio.get_running_loop()
    async with Client(url) as c:
        nodes = [c.get_node(i) for i in ids]
        sub = None
        print("ready", flush=True)
        while line := await loop.run_in_executor(None, sys.stdin.readline):
            if line.strip() == "on" and sub is None:
                sub = await c.create_subscription(PUBLISHING_INTERVAL_MS, Handler())
                await sub.subscribe_data_change(nodes, queuesize=50)
            elif line.strip() == "off" and sub is not None:
                await sub.delete()
                sub = None
            print("ready", flush=True)


# -- the benchmark --


def _spawn(*args: str) -> subprocess.Popen[str]:
    process = subprocess.Popen(
        [sys.executable, __file__, *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    stdout = process.stdout
    line = stdout.readline() if stdout is not None else ""
    if not line.startswith("ready"):
        process.kill()
        raise SystemExit(f"helper {args[0]} did not start: {line!r}")
    return process


def _toggle(helper: subprocess.Popen[str], command: str) -> None:
    """Tell the subscriber to subscribe or unsubscribe, and wait until it has."""
    if helper.stdin is None or helper.stdout is None:
        raise SystemExit("the subscriber has no pipes")
    helper.stdin.write(command + "\n")
    helper.stdin.flush()
    if not helper.stdout.readline().startswith("ready"):
        raise SystemExit(f"the subscriber did not answer {command}")


def _measure(url: str, node_file: str, seconds: float) -> dict[str, float]:
    done = subprocess.run(
        [sys.executable, __file__, "--client", url, node_file, str(seconds)],
        capture_output=True,
        text=True,
        timeout=120.0,
        check=True,
    )
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def _gateway(priority: int | None, cpu: int | None) -> Any:
    from hilgw.endpoints.opcua.endpoint import OpcUaEndpoint
    from hilgw.endpoints.opcua.params import OpcUaParams
    from hilgw.endpoints.opcua.space import build_address_space
    from hilgw.launch import build_gateway

    gateway = build_gateway(
        None,
        time_mode="realtime",
        can_interface="virtual",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen="off",
        start_speed_rpm=6500,
        start_power_kw=12000,
        realtime_priority=priority,
        cycle_cpu=cpu,
    )
    gateway.endpoints.clear()
    space = build_address_space(
        gateway.artifacts.registry,
        OpcUaParams(port=0),
        gateway.profile.bench.id,
        gateway.acquisition.block_samples,
    )
    endpoint = OpcUaEndpoint(
        space,
        gateway.acquisition.scp.image,
        gateway.acquisition,
        lambda: asdict(gateway.status()),
        gateway.profile.bench.name,
    )
    gateway.endpoints.append(endpoint)
    return gateway, endpoint


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--round-seconds", type=float, default=5.0)
    parser.add_argument(
        "--rt-priority", type=int, default=0, help="SCHED_FIFO of the cycle (0: normal)"
    )
    parser.add_argument(
        "--cpu",
        type=int,
        default=(os.cpu_count() or 1) - 1,
        help="the cycle's CPU, alone (default: the last, as benchmarks/loop.py; -1: none)",
    )
    args = parser.parse_args(argv)

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from hilgw.runtime.timing import LatenessStats
    from livegateway import Running, free_port

    cpu = args.cpu if args.cpu >= 0 else None
    gateway, endpoint = _gateway(args.rt_priority or None, cpu)
    variables = endpoint.space.of("scp") + endpoint.space.of("discrete")
    rates = {spec.name: spec.rate_hz for spec in gateway.artifacts.registry}
    with tempfile.TemporaryDirectory() as tmp:
        node_file = str(Path(tmp, "nodes.json"))
        Path(node_file).write_text(json.dumps([v.node_id for v in variables]))
        spec_file = str(Path(tmp, "specs.json"))
        Path(spec_file).write_text(
            json.dumps([[v.identifier, rates[v.browse_name]] for v in variables])
        )
        with Running(gateway, start_timeout_s=60.0):
            # both servers measured while the gateway runs (the same load on the machine)
            port = free_port()
            bare = _spawn("--bare-server", str(port), spec_file)
            try:
                bare_result = _measure(f"opc.tcp://127.0.0.1:{port}", node_file, args.seconds)
            finally:
                bare.kill()
                bare.wait()
            ours = _measure(endpoint.url, node_file, args.seconds)
            per_round: dict[bool, list[float]] = {False: [], True: []}
            pooled = {False: LatenessStats(), True: LatenessStats()}
            helper = _spawn("--subscriber", endpoint.url, node_file)
            for index in range(2 * args.rounds):
                with_client = index % 2 == 1
                _toggle(helper, "on" if with_client else "off")
                fresh = LatenessStats()
                gateway.run_on_cycle(
                    lambda fresh=fresh: setattr(gateway.clock, "stats", fresh), 5.0
                )
                time.sleep(args.round_seconds)
                part = gateway.clock.stats
                per_round[with_client].append(part.percentile(99.0))
                pooled[with_client].merge(part)
            if helper.stdin is not None:
                helper.stdin.close()
            helper.wait(30.0)
    n = len(variables)
    print(
        f"| measure ({n} variables, publishing {PUBLISHING_INTERVAL_MS:g} ms) | bare asyncua "
        "| hilgw | ratio |"
    )
    print("|---|---|---|---|")
    for key, name in (
        ("reads", "Read requests/s (all variables each)"),
        ("values", "values read/s"),
        ("notes", "notifications/s"),
    ):
        ratio = ours[key] / bare_result[key] if bare_result[key] else float("nan")
        print(
            f"| {name} | {bare_result[key]:.0f} | {ours[key]:.0f} | {ratio:.2f}x"
            f"{' (goal >= 0.9x)' if key != 'values' else ''} |"
        )
    without, with_ = pooled[False].percentile(99.0), pooled[True].percentile(99.0)
    print()
    print("| 1 kHz loop | without a client | with a subscriber | ratio |")
    print("|---|---|---|---|")
    print(
        f"| lateness p99 (pooled), µs | {1e6 * without:.1f} | {1e6 * with_:.1f} | "
        f"{with_ / without:.2f}x (goal <= 1.25x) |"
    )
    m0, m1 = statistics.median(per_round[False]), statistics.median(per_round[True])
    print(f"| median of the rounds' p99, µs | {1e6 * m0:.1f} | {1e6 * m1:.1f} | {m1 / m0:.2f}x |")
    print(f"| deadline misses | {pooled[False].overruns} | {pooled[True].overruns} | |")
    stats = endpoint.stats()
    print()
    print(
        f"server refreshes {stats['server_refreshes']}, values written "
        f"{stats['server_values_written']}, torn copies skipped {stats['server_refresh_torn']}"
    )


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--bare-server":
        asyncio.run(bare_server(int(sys.argv[2]), sys.argv[3]))
    elif len(sys.argv) > 1 and sys.argv[1] == "--client":
        asyncio.run(client(sys.argv[2], sys.argv[3], float(sys.argv[4])))
    elif len(sys.argv) > 1 and sys.argv[1] == "--subscriber":
        asyncio.run(subscriber(sys.argv[2], sys.argv[3]))
    else:
        main()
