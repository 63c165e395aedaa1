"""The systemd files: the service unit passes systemd-analyze, networkd makes vcan0."""

from __future__ import annotations

import configparser
import shutil
import subprocess
from pathlib import Path

SYSTEMD = Path(__file__).resolve().parents[1] / "systemd"


def _ini(path: Path) -> configparser.ConfigParser:
    parser = configparser.ConfigParser(strict=False, interpolation=None)
    parser.optionxform = str  # type: ignore[assignment,method-assign]
    parser.read(path)
    return parser


def test_networkd_creates_and_raises_vcan0() -> None:
    netdev = _ini(SYSTEMD / "80-vcan0.netdev")
    assert netdev["NetDev"]["Kind"] == "vcan"
    assert netdev["NetDev"]["Name"] == "vcan0"
    network = _ini(SYSTEMD / "80-vcan0.network")
    assert network["Match"]["Name"] == "vcan0"
    assert network["Network"]["ConfigureWithoutCarrier"] == "yes"


def test_service_unit_runs_the_gateway_with_restart_and_realtime() -> None:
    unit = _ini(SYSTEMD / "hilgw.service")
    service = unit["Service"]
    assert "hilgw run" in service["ExecStart"]
    assert service["Restart"] == "on-failure"
    assert service["CPUSchedulingPolicy"] == "fifo"
    assert service["KillSignal"] == "SIGTERM"
    assert "AF_CAN" in service["RestrictAddressFamilies"]
    assert unit["Install"]["WantedBy"] == "multi-user.target"


def test_systemd_analyze_verify(tmp_path: Path) -> None:
    assert shutil.which("systemd-analyze") is not None, ".ci/run installs systemd"
    hilgw = shutil.which("hilgw")
    assert hilgw is not None, "the console script is installed"
    text = (SYSTEMD / "hilgw.service").read_text().replace("/usr/local/bin/hilgw", hilgw)
    unit = tmp_path / "hilgw.service"
    unit.write_text(text)
    done = subprocess.run(
        ["systemd-analyze", "verify", str(unit)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    problems = [
        line for line in (done.stdout + done.stderr).splitlines() if "hilgw.service" in line
    ]
    assert done.returncode == 0 and problems == [], done.stdout + done.stderr
