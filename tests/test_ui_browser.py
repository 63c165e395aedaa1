"""The operator station in a real browser: ``hilgw run`` and ``hilgw ui`` as processes,
Debian's Chromium driven headless by Playwright. Screenshots go to ``artifacts/ui/``.
"""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any

import yaml
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

from livegateway import free_port
from uiprocs import (
    SHOTS,
    bench_args,
    browser_page,
    get_json,
    hold_step,
    processes,
    screenshot,
    send_command,
    start_ui,
    wait_for,
    write_program,
)

ROOT = Path(__file__).resolve().parent.parent
BENCH = "gpu12-hb"
N_FR = "n_fr_pickup_1_rpm"


def step_scenario(tmp: Path, hold_s: float = 300.0) -> Path:
    """A steady start at 5,000 rpm, then a speed and power step the page must follow."""
    steps = [hold_step("hold", 4, 6000, 5000), hold_step("step up", hold_s, 9000, 6200)]
    return write_program(tmp / "ui-step.yaml", "ui step", steps)


def local_only(requests: list[str], base_url: str) -> None:
    ws_base = base_url.replace("http://", "ws://")
    foreign = [u for u in requests if not (u.startswith(base_url) or u.startswith(ws_base))]
    assert requests and not foreign, f"requests that left the station: {foreign[:5]}"


def number(text: str) -> float:
    match = re.search(r"-?\d+(\.\d+)?", text.replace(",", ""))
    assert match, f"no number in {text!r}"
    return float(match.group())


def mnemonic_value(page: Any, channel: str) -> float | None:
    """The reading the page wrote (the value's tspan: its <title> and unit stay apart)."""
    node = f'#mnemonic svg text[data-channel="{channel}"] tspan.reading'
    text = page.locator(node).first.text_content()
    return None if text is None or "—" in text else number(text)


def test_hall_mnemonic_trends_and_channels_follow_the_program(tmp_path: Path) -> None:
    zenoh = free_port()
    scenario = step_scenario(tmp_path)
    with processes(tmp_path) as start:
        start("bench", bench_args(zenoh, "--scenario", str(scenario)))
        _, url = start_ui(start, [zenoh])
        with browser_page("program", url) as (page, requests):
            page.goto(f"{url}/#/hall")
            row = page.locator(f'tr[data-bench="{BENCH}"]')
            row.wait_for()
            assert wait_for(lambda: row.locator("td.state").text_content() == "running", 15)
            screenshot(page, "hall")
            row.click()
            page.wait_for_selector(f'#mnemonic svg text[data-channel="{N_FR}"]')
            assert wait_for(lambda: mnemonic_value(page, N_FR) is not None, 10)
            first = mnemonic_value(page, N_FR)
            assert first is not None and 4800 < first < 5200
            fill = page.locator("#mnemonic svg [data-fill]").first
            fill_before = fill.get_attribute("height")
            assert wait_for(lambda: (mnemonic_value(page, N_FR) or 0) > first + 300, 30)
            assert wait_for(lambda: fill.get_attribute("height") != fill_before, 10)
            screenshot(page, "mnemonic")

            page.goto(f"{url}/#/bench/{BENCH}/trends?c={N_FR},torque_knm;power_kw&span=30")
            page.wait_for_selector("canvas.trend")
            assert page.locator("canvas.trend").count() == 2
            draws = page.evaluate("window.hilgwStats.draws")
            assert wait_for(lambda: page.evaluate("window.hilgwStats.draws") > draws + 20, 10)
            page.fill("#channel-search", "brake_inlet")
            chips = page.locator("#channel-pick .chip")
            assert chips.count() >= 2
            assert all("brake_inlet" in (chips.nth(k).text_content() or "") for k in range(2))
            page.select_option("#spectrum-channel", "acc_ft_1_g")
            assert wait_for(lambda: page.evaluate("window.hilgwStats.spectra") > 2, 10)
            screenshot(page, "trends")

            page.goto(f"{url}/#/bench/{BENCH}/channels")
            page.wait_for_selector("#channels tbody tr")
            channels = get_json(f"{url}/api/benches/{BENCH}")["channels"]
            assert page.locator("#channels tbody tr").count() == len(channels)
            cell = page.locator(f'#channels tr[data-channel="{N_FR}"] td.value')
            assert wait_for(lambda: number(cell.text_content() or "") > 5000, 10)
            page.fill("#channel-filter", "pickup")
            assert page.locator("#channels tbody tr").count() == 6
            screenshot(page, "channels")

            page.goto(f"{url}/#/bench/{BENCH}/events")
            page.wait_for_selector("#timeline")
            assert wait_for(lambda: "step 2 of 2" in (page.text_content("#timeline") or ""), 10)
            screenshot(page, "events")
            local_only(requests, url)


def test_operator_switches_loading_mode_and_the_bench_follows(tmp_path: Path) -> None:
    zenoh = free_port()
    with processes(tmp_path) as start:
        start(
            "bench",
            bench_args(zenoh, "--start-speed-rpm", "5000", "--start-power-kw", "6000"),
        )
        _, url = start_ui(start, [zenoh])
        with browser_page("commands", url) as (page, requests):
            page.goto(f"{url}/#/bench/{BENCH}/commands")
            page.wait_for_selector("#send-loading_mode")
            # without an operator name nothing is sent
            page.click("#send-loading_mode")
            assert page.locator("#confirm").count() == 0
            page.fill("#operator", "alice")
            refused = send_command(page, "loading_mode", {"speed_setpoint_rpm": "9500"}, "speed")
            assert refused.startswith("refused") and "8000" in refused, refused
            accepted = send_command(page, "loading_mode", {"speed_setpoint_rpm": "5250"}, "speed")
            assert accepted.startswith("accepted"), accepted
            screenshot(page, "commands")
            assert wait_for(
                lambda: abs(get_json(f"{url}/api/hall")[0]["status"]["n_fr_rpm"] - 5250) < 30,
                30,
            )
            events = get_json(f"{url}/api/benches/{BENCH}")["events"]
            assert any(e["kind"] == "operator" and "alice" in e["text"] for e in events)
            # a bundled scenario started from the page takes over, then stopped from it
            page.select_option("#scenario", "sensor-faults")
            page.click("#scenario-start")
            page.click("#confirm-yes")
            result = page.locator("#command-result")
            assert wait_for(lambda: (result.text_content() or "").startswith("accepted"), 10)
            status = lambda: get_json(f"{url}/api/hall")[0]["status"]  # noqa: E731
            assert wait_for(lambda: status()["program_step"] >= 1, 10)
            assert status()["manual_operator"] == ""
            page.click("#scenario-stop")
            page.click("#confirm-yes")
            assert wait_for(lambda: (result.text_content() or "").startswith("accepted"), 10)
            assert wait_for(lambda: status()["program_done"], 10)
            local_only(requests, url)


def test_read_only_station_offers_and_accepts_no_command(tmp_path: Path) -> None:
    zenoh = free_port()
    with processes(tmp_path) as start:
        start(
            "bench",
            bench_args(zenoh, "--start-speed-rpm", "5000", "--start-power-kw", "6000"),
        )
        _, url = start_ui(start, [zenoh], "--read-only")
        with browser_page("read-only", url) as (page, _):
            page.goto(f"{url}/#/bench/{BENCH}/commands")
            page.wait_for_selector("main[data-page=commands]")
            assert page.locator("#nav-commands").is_hidden()
            assert page.locator("main button").count() == 0
            assert "read-only" in (page.text_content("main") or "")
            status = page.evaluate(
                """async (bench) => (await fetch(`/api/benches/${bench}/op`, {method: "POST",
                headers: {"Content-Type": "application/json"},
                body: JSON.stringify({operator: "mallory", action: "trip_reset"})})).status""",
                BENCH,
            )
            assert status == 403
            screenshot(page, "read-only")


def water_loss_then_restored(tmp: Path) -> Path:
    """The shipped brake-water-loss scenario up to its trip, then the water back and a
    long hold, so the trip can be reset from the page."""
    data = yaml.safe_load((ROOT / "scenarios" / "brake-water-loss.yaml").read_text())
    steps = [s for s in data["steps"] if s["name"] != "shutdown"]
    steps.append({"name": "water back", "clear": ["water"], "duration_s": 600})
    data["steps"] = steps
    path = tmp / "water-loss-restored.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_water_loss_trip_banner_event_and_reset_from_the_page(tmp_path: Path) -> None:
    zenoh = free_port()
    with processes(tmp_path) as start:
        start("bench", bench_args(zenoh, "--scenario", str(water_loss_then_restored(tmp_path))))
        _, url = start_ui(start, [zenoh])
        with browser_page("trip", url) as (page, requests):
            page.goto(f"{url}/#/bench/{BENCH}/events")
            page.fill("#operator", "bob")
            page.wait_for_selector("#banner .trip", timeout=90_000)
            assert "TRIP" in (page.text_content("#banner") or "")
            alarm = page.locator("#events tr.alarm", has_text="brake_inlet_pressure_low")
            alarm.first.wait_for()
            screenshot(page, "trip")
            alarm.first.locator("button.ack").click()
            assert wait_for(lambda: "by bob" in (alarm.first.text_content() or ""), 5)
            # the cause must clear (water back, pressure up) before a reset is accepted
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not page.locator("#banner").is_hidden():
                try:
                    page.click("#trip-reset-banner", timeout=5_000)
                    page.click("#confirm-yes", timeout=5_000)
                except PlaywrightTimeoutError:
                    # the banner (and its dialog) went meanwhile: the reset of the round
                    # before took effect later than its wait (seen in CI on a loaded run)
                    continue
                if wait_for(lambda: page.locator("#banner").is_hidden(), 5):
                    break
            assert page.locator("#banner").is_hidden()
            events = get_json(f"{url}/api/benches/{BENCH}")["events"]
            assert any(e["kind"] == "operator" and "bob" in e["text"] for e in events)
            assert any("trip reset" in e["text"] for e in events if e["kind"] == "protection")
            screenshot(page, "trip-reset")
            local_only(requests, url)


def test_lost_bench_and_recovery_without_reload(tmp_path: Path) -> None:
    zenoh = free_port()
    args = bench_args(zenoh, "--start-speed-rpm", "5000", "--start-power-kw", "6000")
    with processes(tmp_path) as start:
        bench = start("bench", args)
        _, url = start_ui(start, [zenoh])
        with browser_page("lost", url) as (page, _):
            page.goto(f"{url}/#/hall")
            state = page.locator(f'tr[data-bench="{BENCH}"] td.state')
            assert wait_for(lambda: state.text_content() == "running", 20)
            bench.stop()
            stopped = time.monotonic()
            assert wait_for(lambda: state.text_content() == "lost", 5, step_s=0.05)
            assert time.monotonic() - stopped <= 2.0
            screenshot(page, "lost")
            page.evaluate("window.loadedOnce = true")
            start("bench2", args)
            assert wait_for(lambda: state.text_content() == "running", 30)
            assert page.evaluate("window.loadedOnce") is True  # the same page, not reloaded


def test_two_benches_behind_a_router_on_one_hall_page(tmp_path: Path) -> None:
    router, a, b = free_port(), free_port(), free_port()
    with processes(tmp_path) as start:
        hall = start("router", ["router", "--listen", f"tcp/127.0.0.1:{router}"])
        assert hall.wait_for_output("listening", 20)
        for name, port in (("bench-a", a), ("bench-b", b)):
            start(
                name,
                bench_args(
                    port,
                    "--zenoh-connect",
                    f"tcp/127.0.0.1:{router}",
                    "--bench-id",
                    name,
                    "--start-speed-rpm",
                    "5000",
                    "--start-power-kw",
                    "6000",
                ),
            )
        _, url = start_ui(start, [router])
        with browser_page("router", url) as (page, requests):
            page.goto(f"{url}/#/hall")
            for name in ("bench-a", "bench-b"):
                page.locator(f'tr[data-bench="{name}"] td.state', has_text="running").wait_for(
                    timeout=30_000
                )
            screenshot(page, "hall-two-benches")
            local_only(requests, url)


def test_protocol_pages_of_a_finished_run_print_well(tmp_path: Path) -> None:
    import subprocess
    import sys

    out = tmp_path / "runs" / "table2"
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "simulate", "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    with processes(tmp_path) as start:
        _, url = start_ui(start, [free_port()], "--results", str(tmp_path / "runs"))
        with browser_page("protocol", url) as (page, requests):
            page.goto(f"{url}/#/protocols")
            page.locator("#protocol-list a", has_text="table2").click()
            page.wait_for_selector("#protocol img.plot")
            text = page.text_content("#protocol") or ""
            assert "PASSED" in text and "Table 2 summary" in text
            rows = page.locator("#protocol table").nth(1).locator("tbody tr")
            assert rows.count() >= 3 * 9  # speed, torque and power of every checked mode
            assert page.evaluate("document.querySelector('#protocol img.plot').naturalWidth") > 0
            screenshot(page, "protocol")
            page.emulate_media(media="print")
            assert page.locator("header.top").is_hidden()
            page.pdf(path=str(SHOTS / "protocol.pdf"), format="A4")
            assert (SHOTS / "protocol.pdf").read_bytes().startswith(b"%PDF")
            local_only(requests, url)
