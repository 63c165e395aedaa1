"""Host side, after the VM: what candump captured and what the gateway reported."""

from __future__ import annotations

import json
import os
from pathlib import Path

import can
import cantools
import pytest

WORK = Path(os.environ.get("HILGW_VM_DIR", "/nonexistent"))


@pytest.fixture(scope="module")
def frames() -> list[can.Message]:
    assert (WORK / "finished").exists(), "the guest script did not finish"
    return list(can.CanutilsLogReader(str(WORK / "candump.log")))


@pytest.fixture(scope="module")
def status() -> dict[str, object]:
    return json.loads((WORK / "status.json").read_text())


def test_vcan0_was_a_real_socketcan_interface() -> None:
    assert "vcan" in (WORK / "vcan0.txt").read_text()
    assert "CAN endpoint on socketcan/vcan0" in (WORK / "gateway.txt").read_text()
    assert "controller exit 0" in (WORK / "controller.txt").read_text()


def test_every_captured_frame_decodes_with_the_dbc(frames: list[can.Message]) -> None:
    db = cantools.database.load_file(str(WORK / "bench.dbc"))
    by_id = {m.frame_id: m for m in db.messages}
    bad = []
    for frame in frames:
        message = by_id[frame.arbitration_id]
        if len(frame.data) != message.length:
            bad.append(frame)  # the injected wrong-DLC frame
            continue
        message.decode(frame.data)
    assert len(bad) == 1
    senders = {by_id[f.arbitration_id].senders[0] for f in frames}
    assert senders == {"HILGW", "CONTROLLER"}
    assert len(frames) > 500


def test_bad_commands_were_rejected_and_counted(status: dict[str, object]) -> None:
    counters = status["endpoints"]["can"]  # type: ignore[index]
    assert counters["rejected_out_of_range"] >= 1
    assert counters["rejected_wrong_dlc"] >= 1
    assert counters["accepted"] >= 100


def test_lost_heartbeat_drove_the_safe_reaction(status: dict[str, object]) -> None:
    events = status["events"]  # the gateway's event log: {t_s, kind, text}
    assert any(
        event["kind"] == "watchdog" and "heartbeat lost" in event["text"]
        for event in events  # type: ignore[attr-defined]
    )
    assert status["status"]["watchdog_fired"] is True  # type: ignore[index]
    assert status["governor_mode"] == "off"  # the default reaction trips: fuel off
    assert status["status"]["bench_time_s"] == pytest.approx(2.0, abs=0.02)  # type: ignore[index]
