"""The controller-author examples (``examples/``) against the real bench.

``hilgw run --controller external`` runs as a process; the DBC and the register map come
from ``hilgw profile export-*`` processes; each example runs as a process with only
python-can + cantools (CAN over socketcand) or pymodbus (Modbus TCP): at the nominal
point it takes control, holds nominal and stops. The CAN example also starts the engine
from standstill (``--start``) in real time, as a controller does: about 4.5 min until
the band (the brake's speed setpoint ramps at 25 rpm/s from 0), then settle, hold, stop.
"""

from __future__ import annotations

import ast
import json
import re
import signal
import subprocess
import sys
import uuid
from pathlib import Path
from typing import Any

import pytest

from livegateway import free_port

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
HILGW = (sys.executable, "-m", "hilgw.cli")
#: what each example may import: the standard library's few, and its fieldbus packages
ALLOWED = {"argparse", "csv", "logging", "struct", "time", "can", "cantools", "pymodbus"}
#: transport -> (example, exported file option, export command, server's log line)
CASES = {
    "can": ("minimal_controller.py", "--dbc", "export-dbc", "socketcand server on"),
    "modbus": (
        "minimal_controller_modbus.py",
        "--map",
        "export-modbus-map",
        "Modbus TCP server on",
    ),
}
HOLD_S = 20
#: from standstill: the example's longest way to the band, its settling, its hold
REACH_S, SETTLE_S, START_HOLD_S = 330, 10, 10


def imported_modules(path: Path) -> set[str]:
    """The top-level package of every import in a Python file."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module.split(".")[0])
    return found


@pytest.mark.parametrize("transport", sorted(CASES))
def test_example_imports_nothing_of_hilgw(transport: str) -> None:
    """A controller author has the exported file and the fieldbus packages, not hilgw."""
    modules = imported_modules(EXAMPLES / CASES[transport][0])
    assert "hilgw" not in modules
    assert modules <= ALLOWED, modules - ALLOWED


def start_bench(
    tmp_path: Path, server_line: str, *, at_nominal: bool = True, duration_s: float = 150
) -> tuple[subprocess.Popen[str], dict[str, int]]:
    """``hilgw run`` at the nominal point (or at standstill), waiting for a controller,
    once the transport's server listens; (process, its ports by transport)."""
    ports = {"can": free_port(), "modbus": free_port()}
    nominal = ("--start-speed-rpm", "6500", "--start-power-kw", "12000") if at_nominal else ()
    bench = subprocess.Popen(
        [
            *HILGW,
            *("run", "--controller", "external", *nominal),
            *("--socketcand-port", str(ports["can"]), "--modbus-port", str(ports["modbus"])),
            *("--zenoh-listen", "off", "--opcua-port", "-1"),  # neither is used here
            *("--quiet", "--duration", str(duration_s)),
            # the bench's own CAN bus: python-can's virtual bus, a channel of its own
            *("--can-interface", "virtual", "--can-channel", f"examples-{uuid.uuid4().hex}"),
            *("--status-json", str(tmp_path / "status.json")),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert bench.stderr is not None
    lines: list[str] = []
    while not any(server_line in line for line in lines):
        line = bench.stderr.readline()  # ends at the latest with the run's --duration
        if not line:
            _, err = bench.communicate(timeout=30)
            pytest.fail(f"hilgw run ended before its server listened: {''.join(lines)}{err}")
        lines.append(line)
    return bench, ports


def export(tmp_path: Path, transport: str) -> Path:
    """The transport's exported file (the DBC or the register map), from ``hilgw profile``."""
    exported = tmp_path / ("bench.dbc" if transport == "can" else "map.csv")
    command = [*HILGW, "profile", CASES[transport][2], "-o", str(exported)]
    subprocess.run(command, check=True, timeout=60, capture_output=True)
    return exported


def run_example(
    tmp_path: Path, transport: str, *options: str, at_nominal: bool = True, timeout_s: float
) -> tuple[subprocess.CompletedProcess[str], dict[str, Any], str]:
    """The example as a process against its own ``hilgw run`` (stopped by SIGINT once the
    example exited); (the example's run, the bench's status record, the bench's stdout)."""
    example, file_option, _, server_line = CASES[transport]
    exported = export(tmp_path, transport)
    bench, ports = start_bench(
        tmp_path, server_line, at_nominal=at_nominal, duration_s=timeout_s + 60
    )
    try:
        done = subprocess.run(
            [
                *(sys.executable, str(EXAMPLES / example), file_option, str(exported)),
                *("--port", str(ports[transport]), *options),
            ],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            check=False,
        )
    finally:
        bench.send_signal(signal.SIGINT)  # the run stops cleanly and writes its status
        out, err = bench.communicate(timeout=60)
    assert bench.returncode == 0, err
    print(done.stdout)  # the example's once-a-second lines and its hold summary
    return done, json.loads((tmp_path / "status.json").read_text()), out


def check_held_and_stopped(
    done: subprocess.CompletedProcess[str], record: dict[str, Any], out: str
) -> list[tuple[float, str, str]]:
    """Exit 0 with the hold in Table 2's band; the bench saw the controller, refused none
    of its commands, did not trip, and stopped on its ``stop`` before any watchdog
    reaction. The bench's events (time, kind, text)."""
    # a watchdog trip here is mostly a starved machine: the bench's timing says so
    assert done.returncode == 0, f"{done.stdout}{done.stderr}\nbench: {record['timing']}"
    assert "nominal held in band" in done.stdout
    hold = re.search(r"hold: n_FR mean ([\d.]+) rpm, ([\d.]+)\.\.([\d.]+) rpm", done.stdout)
    assert hold is not None, done.stdout
    assert 6400 <= float(hold.group(2)) <= float(hold.group(1)) <= float(hold.group(3)) <= 6600

    status = record["status"]
    assert not status["waiting_for_controller"], out  # the controller was seen
    # its data was right: nothing refused but the write ring's back-pressure (Modbus
    # exception 06, server busy, which a starved bench answers and the example's next
    # period retries: the Modbus TCP guide's answer to a client faster than the server)
    counters = [c for c in record["endpoints"].values() if "rejected" in c]
    busy = sum(c.get("rejected_device_busy", 0) for c in counters)
    assert status["rejected_commands"] - busy == 0, record["endpoints"]
    assert not status["protection_tripped"], status["trip_cause"]
    events = [(e["t_s"], e["kind"], e["text"]) for e in record["events"]]
    stops = [t for t, kind, text in events if kind == "sequence" and "normal stop" in text]
    assert len(stops) == 1, events  # its stop, once (a rising edge)
    # the example beats on for 5 s after its stop: a watchdog reaction can only come
    # after it exited, never while it held the bench
    assert all(t > stops[0] for t, kind, _ in events if kind == "watchdog"), events
    return events


@pytest.mark.parametrize("transport", sorted(CASES))
def test_example_takes_control_holds_nominal_and_stops(tmp_path: Path, transport: str) -> None:
    """The example, as a process, against ``hilgw run`` at nominal: it holds nominal in
    Table 2's band and stops (:func:`check_held_and_stopped`)."""
    options = ("--hold-s", str(HOLD_S))  # and the default 10 s settling, in band already
    check_held_and_stopped(*run_example(tmp_path, transport, *options, timeout_s=HOLD_S + 70))


def test_can_example_starts_from_standstill_holds_nominal_and_stops(tmp_path: Path) -> None:
    """The CAN example with ``--start`` against ``hilgw run`` at standstill, in real time:
    the bench's start sequence runs from its ``start`` edge and hands the fuel to the
    governor in the commanded power mode; then the example holds nominal in Table 2's band
    and stops (:func:`check_held_and_stopped`)."""
    options = ("--start", "--reach-s", str(REACH_S), "--settle-s", str(SETTLE_S))
    options += ("--hold-s", str(START_HOLD_S))
    timeout_s = 1 + REACH_S + SETTLE_S + START_HOLD_S + 5 + 60  # its phases, and a margin
    run = run_example(tmp_path, "can", *options, at_nominal=False, timeout_s=timeout_s)
    events = check_held_and_stopped(*run)
    sequence = [(t, text) for t, kind, text in events if kind == "sequence"]
    assert sequence[0][1] == "start: cranking", sequence  # from standstill, on its edge
    handover = [t for t, text in sequence if "governor (power) takes over" in text]
    assert len(handover) == 1, sequence  # the governor took the fuel in the power mode
    assert sequence[0][0] < handover[0] < sequence[-1][0], sequence  # before the stop
