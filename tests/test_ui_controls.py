"""The operator station's controls, each used through the real page: one ``hilgw run`` and
one ``hilgw ui`` (real processes) serve the whole module, Debian's Chromium drives the page
headless through Playwright. The bench runs a program that holds 5,000 rpm with two sensor
faults injected for good (a bearing thermocouple stuck above its alarm, an oil-pressure
transmitter's open loop), so the mnemonic's alarm and fault colours have something to show.

The tests run in file order and the later ones change the bench: the commands take manual
control (the program stops), the last bench test trips it by overspeed and resets the trip.
Screenshots go to ``artifacts/ui/`` as in test_ui_browser.py.
"""

from __future__ import annotations

import asyncio
import datetime
import ipaddress
import itertools
import json
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from livegateway import free_port
from uiprocs import (
    bench_args,
    browser_page,
    confirm_and_wait,
    get_json,
    hold_step,
    processes,
    screenshot,
    send_command,
    start_ui,
    wait_for,
    write_program,
)

BENCH = "gpu12-hb"
N_FR = "n_fr_pickup_1_rpm"
STUCK = "t_bearing_metal_01_c"  # stuck at 115 degC: past bearing_temp_high's 110
STUCK_C = 115
OPEN = "p_oil_bearing_8_kpa"  # open 4-20 mA loop: NE43 low (no trip reads it)


@dataclass(frozen=True, slots=True)
class Station:
    """The module's bench and station: the bench's Zenoh port, the station's URL and the
    folder its protocol pages list."""

    zenoh_port: int
    url: str
    results: Path


def faults_program(tmp: Path) -> Path:
    """5,000 rpm and 6 MW held, a stuck thermocouple and an open loop from the start."""
    step = hold_step("hold with faults", 3600, 6000, 5000)
    step["inject"] = [
        {"id": "stuck", "kind": "stuck_at", "channels": [STUCK], "value": STUCK_C},
        {"id": "open", "kind": "open_circuit", "channels": [OPEN]},
    ]
    return write_program(tmp / "ui-controls.yaml", "ui controls", [step])


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Station]:
    tmp = tmp_path_factory.mktemp("ui-controls")
    results = tmp / "runs"
    results.mkdir()
    zenoh = free_port()
    with processes(tmp) as start:
        start("bench", bench_args(zenoh, "--scenario", str(faults_program(tmp))))
        _, url = start_ui(start, [zenoh], "--results", str(results))
        running = lambda: [b["state"] for b in get_json(f"{url}/api/hall")] == ["running"]  # noqa: E731
        assert wait_for(running, 30), "the bench did not come up in the hall"
        yield Station(zenoh, url, results)


def live_value(page: Any, channel: str) -> float | None:
    """The newest value the page holds for ``channel`` (from the push)."""
    return page.evaluate(  # type: ignore[no-any-return]
        """(name) => {
            const c = (state.bench.channels || []).find((x) => x.name === name);
            return state.live && c && c.index !== null ? state.live.values[c.index] : null;
        }""",
        channel,
    )


def reading(page: Any, channel: str) -> Any:
    return page.locator(f'#mnemonic svg text[data-channel="{channel}"]').first


def classes(locator: Any) -> set[str]:
    return set((locator.get_attribute("class") or "").split())


# -- the mnemonic: units, tooltips, colours --


def test_mnemonic_keeps_units_and_tooltips_and_colours_alarms_and_faults(
    station: Station,
) -> None:
    with browser_page("controls-mnemonic", station.url) as (page, _):
        page.goto(f"{station.url}/#/bench/{BENCH}/mnemonic")
        exhaust = reading(page, "t_exhaust_01_c")
        exhaust.wait_for()
        value = exhaust.locator("tspan.reading")
        assert wait_for(lambda: "—" not in (value.text_content() or "—"), 15)
        # the reading is written, the unit stays the profile's as shown and the tooltip stays
        assert exhaust.locator("tspan.unit").text_content() == "°C"
        assert "exhaust" in (exhaust.locator("title").text_content() or "")
        assert "alarm > 520 °C" in (exhaust.locator("title").text_content() or "")
        # the text shown is the live value (both read again until one push apart: the
        # exhaust still warms up while the bench settles)
        assert wait_for(
            lambda: (
                abs(float(value.text_content() or "nan") - live_value(page, "t_exhaust_01_c"))
                <= 0.6
            ),
            5,
        ), (value.text_content(), live_value(page, "t_exhaust_01_c"))
        torque = reading(page, "torque_knm")
        assert torque.locator("tspan.unit").text_content() == "kN·m"

        # past bearing_temp_high's 110 degC: amber; the open loop: NE43 fault; a healthy one
        # neither
        stuck = reading(page, STUCK)
        assert wait_for(lambda: "alarm" in classes(stuck), 15), classes(stuck)
        assert float(stuck.locator("tspan.reading").text_content() or "nan") == STUCK_C
        assert "trip" not in classes(stuck)
        opened = reading(page, OPEN)
        assert wait_for(lambda: "fault" in classes(opened), 15), classes(opened)
        assert not {"alarm", "trip", "fault"} & classes(reading(page, "t_bearing_metal_02_c"))
        colours = page.evaluate(
            """(names) => names.map((n) => getComputedStyle(document.querySelector(
                `#mnemonic svg text[data-channel="${n}"]`)).fill)""",
            [STUCK, OPEN, "t_bearing_metal_02_c"],
        )
        assert len(set(colours)) == 3, colours

        # a reading that does not change is not written again (the page redraws 40x/s)
        page.evaluate(
            """(name) => {
                window.writes = 0;
                const node = document.querySelector(`#mnemonic svg text[data-channel="${name}"]`);
                new MutationObserver((records) => { window.writes += records.length; })
                    .observe(node, { subtree: true, childList: true, characterData: true,
                                     attributes: true });
            }""",
            STUCK,
        )
        frames = page.evaluate("window.hilgwStats.frames")
        assert wait_for(lambda: page.evaluate("window.hilgwStats.frames") > frames + 30, 10)
        assert page.evaluate("window.writes") == 0
        assert page.locator("#mnemonic svg #trip-banner").get_attribute("class") == "hidden"
        screenshot(page, "controls-mnemonic")


# -- trends --


def window(page: Any, k: int = 0) -> tuple[float, float]:
    t0, t1 = page.evaluate(f"state.charts[{k}].range()")
    return float(t0), float(t1)


def choose_span(page: Any, span_s: int) -> tuple[float, float]:
    """Pick ``span_s`` in the span selector; the new chart's window once it has data."""
    page.select_option("#span", str(span_s))
    spans = "state.charts.length && state.charts[0].spanS"
    assert wait_for(lambda: page.evaluate(spans) == span_s, 5)
    assert wait_for(lambda: page.evaluate("state.charts[0].t.length") > 20, 10)
    return window(page)


def test_trend_pause_zoom_cursor_and_span(station: Station) -> None:
    with browser_page("controls-trends", station.url) as (page, _):
        page.goto(f"{station.url}/#/bench/{BENCH}/trends?c={N_FR},torque_knm&span=30")
        canvas = page.locator("canvas.trend").first
        canvas.wait_for()
        assert wait_for(lambda: page.evaluate("state.charts[0].t.length") > 20, 10)
        assert wait_for(lambda: window(page)[1] > 0, 10)
        t0, t1 = window(page)
        assert t1 - t0 == pytest.approx(30)

        # paused: the window stands still while data goes on arriving; resumed, it follows
        page.click("#pause")
        assert page.text_content("#pause") == "Resume"
        frozen = window(page)
        newest = page.evaluate("state.charts[0].newestT")
        box = canvas.bounding_box()
        assert box is not None
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        assert wait_for(lambda: page.evaluate("state.charts[0].newestT") > newest + 1.0, 10)
        page.mouse.move(box["x"] + box["width"] / 3, box["y"] + box["height"] / 2)  # a redraw
        time.sleep(0.3)
        assert window(page) == frozen
        page.click("#pause")
        assert page.text_content("#pause") == "Pause"
        assert wait_for(lambda: window(page)[1] > frozen[1] + 1.0, 10)

        # the cursor's readout: time and each channel's value under the mouse
        page.evaluate("state.charts[0].readout = null")
        page.mouse.move(box["x"] + box["width"] * 0.7, box["y"] + box["height"] / 2)
        page.mouse.move(box["x"] + box["width"] * 0.75, box["y"] + box["height"] / 2)
        assert wait_for(lambda: page.evaluate("state.charts[0].readout") is not None, 5)
        readout = page.evaluate("state.charts[0].readout")
        assert readout[0].startswith("t = ") and readout[0].endswith(" s")
        assert readout[1].startswith(f"{N_FR}: ") and readout[1].endswith(" rpm")
        assert 4800 < float(readout[1].split()[1]) < 5200
        assert readout[2].startswith("torque_knm: ")
        cursor_t = float(readout[0].split()[2])
        shown = window(page)
        assert shown[0] <= cursor_t <= shown[1] + 0.5

        # the wheel zooms in (and pauses that chart); a double click goes back to live
        page.mouse.wheel(0, -100)
        assert wait_for(lambda: page.evaluate("state.charts[0].zoom") is not None, 5)
        z0, z1 = window(page)
        assert z1 - z0 == pytest.approx(30 * 0.8, rel=1e-6)
        assert page.evaluate("state.charts[0].paused") is True
        assert page.text_content("#pause") == "Resume"
        page.mouse.wheel(0, 100)
        page.mouse.wheel(0, 100)
        assert wait_for(lambda: window(page)[1] - window(page)[0] > 30, 5)
        screenshot(page, "controls-trend-zoom")
        canvas.dblclick()
        assert page.evaluate("state.charts[0].zoom") is None
        assert page.evaluate("state.charts[0].paused") is False
        assert page.text_content("#pause") == "Pause"
        back = window(page)
        assert back[1] - back[0] == pytest.approx(30)
        assert wait_for(lambda: window(page)[1] > back[1] + 0.5, 10)

        # the span selector: 10 s, then 10 min (the history request covers the new window)
        # (a bench some 20 s old, so that 10 s are not all it has)
        assert wait_for(lambda: page.evaluate("state.charts[0].newestT") > 20, 20)
        short = choose_span(page, 10)
        assert short[1] - short[0] == pytest.approx(10)
        short_first, last = page.evaluate("[state.charts[0].t[0], state.charts[0].t.at(-1)]")
        assert last - short_first < 10 * 1.05 + 0.5
        assert "span=10" in page.evaluate("location.hash")
        long = choose_span(page, 600)
        assert long[1] - long[0] == pytest.approx(600)
        first, last = page.evaluate("[state.charts[0].t[0], state.charts[0].t.at(-1)]")
        assert first < short_first - 5  # the history further back than the 10 s window
        assert page.locator("canvas.trend").count() == 1
        screenshot(page, "controls-trend-span")


# -- spectrum --

ORDER_PIXELS = """() => {
    const chart = state.spectrum.chart, view = chart.view, canvas = chart.canvas;
    const f = view.frequencies_hz, w = canvas.clientWidth, h = canvas.clientHeight;
    const dpr = window.devicePixelRatio || 1;
    const fmax = Math.min(f[f.length - 1], 2000);
    const x = (hz) => 60 + hz / fmax * (w - 10 - 60);  // chart.js's plot area
    const ctx = canvas.getContext("2d");
    const out = {};
    for (const [name, hz] of Object.entries(view.orders_hz)) {
        if (hz > fmax) continue;
        const px = Math.round(x(hz) * dpr);
        const data = ctx.getImageData(px - 1, 12 * dpr, 3, (h - 40) * dpr).data;
        // a marker's colour, green (n_FR) or red (n_T): 2x n_FR and 1x n_T are ~1 Hz
        // apart at 5,000 rpm, so one may be drawn over the other
        let hits = 0;
        for (let i = 0; i < data.length; i += 4) {
            const [r, g, b] = [data[i], data[i + 1], data[i + 2]];
            if ((r > g + 60 && r > b + 60) || (g > r + 30 && g > b + 30)) hits++;
        }
        out[name] = { hz, hits };
    }
    return { orders: out, status: state.live.status };
}"""


def test_spectrum_marks_the_shafts_orders_at_n_over_60(station: Station) -> None:
    with browser_page("controls-spectrum", station.url) as (page, _):
        page.goto(f"{station.url}/#/bench/{BENCH}/trends")
        page.select_option("#spectrum-channel", "acc_ft_1_g")
        assert wait_for(lambda: page.evaluate("window.hilgwStats.spectra") > 2, 10)
        seen = page.evaluate(ORDER_PIXELS)
        orders, status = seen["orders"], seen["status"]
        n_fr, n_t = status["n_fr_rpm"], status["n_t_rpm"]
        assert 4800 < n_fr < 5200 and n_t > 5000
        expected = {
            "1x n_FR": n_fr / 60,
            "2x n_FR": 2 * n_fr / 60,
            "1x n_T": n_t / 60,
            "2x n_T": 2 * n_t / 60,
        }
        assert set(orders) == set(expected)
        for name, hz in expected.items():
            assert orders[name]["hz"] == pytest.approx(hz, rel=0.02), name
            # a dashed marker is drawn in that column
            assert orders[name]["hits"] > 20, (name, orders[name])
        screenshot(page, "controls-spectrum")


# -- channels --


def column(page: Any, k: int) -> list[str]:
    return page.eval_on_selector_all(
        f"#channels tbody tr td:nth-child({k + 1})", "(cells) => cells.map((c) => c.textContent)"
    )


def as_number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def test_channel_table_sorts_and_filters(station: Station) -> None:
    with browser_page("controls-channels", station.url) as (page, _):
        page.goto(f"{station.url}/#/bench/{BENCH}/channels")
        page.wait_for_selector("#channels tbody tr")
        total = page.locator("#channels tbody tr").count()
        names = column(page, 0)
        assert len(names) == total and names.index("n_fr_pickup_2_rpm") < names.index(
            "n_fr_pickup_3_rpm"
        )
        page.click('#channels th[data-key="name"]')  # the second click on a key reverses it
        reversed_names = column(page, 0)
        assert reversed_names == list(reversed(names))
        page.click('#channels th[data-key="rate_hz"]')
        rates = [as_number(t) for t in column(page, 7)]
        numbers = [r for r in rates if r is not None]
        assert numbers == sorted(numbers) and len(set(numbers)) > 2
        assert rates[: len(numbers)] == numbers  # channels without a rate at the end
        page.click('#channels th[data-key="low"]')
        lows = [as_number(t) for t in column(page, 4)]
        known = [v for v in lows if v is not None]
        assert known == sorted(known) and known[0] < 0  # numeric: -50 before 0 before 10
        page.click('#channels th[data-key="group"]')
        groups = column(page, 1)
        assert groups == sorted(groups)
        page.fill("#channel-filter", "bearing_metal")
        assert page.locator("#channels tbody tr").count() == 12
        assert all("bearing_metal" in n for n in column(page, 0))
        # the filtered rows still get live values
        cell = page.locator(f'#channels tr[data-channel="{STUCK}"] td.value')
        assert wait_for(lambda: (cell.text_content() or "") == f"{STUCK_C:.1f}", 10)
        page.fill("#channel-filter", "")
        assert page.locator("#channels tbody tr").count() == total
        screenshot(page, "controls-channels")


# -- commands --


def test_governor_and_valve_commands_from_the_page(station: Station) -> None:
    url = station.url
    with browser_page("controls-commands", url) as (page, _):
        page.goto(f"{url}/#/bench/{BENCH}/commands")
        page.wait_for_selector("#send-governor_mode")
        page.fill("#operator", "erin")
        power = lambda: get_json(f"{url}/api/hall")[0]["status"]["power_kw"]  # noqa: E731
        answer = send_command(page, "governor_mode", {"power_setpoint_kw": "7000"}, "power")
        assert answer.startswith("accepted"), answer
        assert wait_for(lambda: abs(power() - 7000) < 250, 30), power()
        answer = send_command(page, "loading_mode", {"speed_setpoint_rpm": "5000"}, "speed")
        assert answer.startswith("accepted"), answer

        # valves: the operator sets both valves a little off where the speed loop holds
        # them, then hands them over (loading mode 'valves'), so the brake keeps its load
        assert wait_for(lambda: live_value(page, "brake_outlet_valve_pos") is not None, 10)
        inlet = live_value(page, "brake_inlet_valve_pos") or 0.0
        outlet = live_value(page, "brake_outlet_valve_pos") or 0.0
        inlet_cmd, outlet_cmd = round(min(inlet + 0.03, 1.0), 3), round(max(outlet - 0.02, 0), 3)
        page.fill("#brake_inlet_valve_cmd", str(inlet_cmd))
        page.fill("#brake_outlet_valve_cmd", str(outlet_cmd))
        page.click("#send-valves")
        assert "brake_inlet_valve_cmd = " in (page.text_content("#confirm") or "")
        answer = confirm_and_wait(page)
        assert answer.startswith("accepted"), answer
        answer = send_command(page, "loading_mode", {}, "valves")
        assert answer.startswith("accepted"), answer

        def settled(channel: str, target: float) -> bool:
            return abs((live_value(page, channel) or -1.0) - target) < 0.01

        assert wait_for(lambda: settled("brake_inlet_valve_pos", inlet_cmd), 15)
        assert wait_for(lambda: settled("brake_outlet_valve_pos", outlet_cmd), 15)
        screenshot(page, "controls-commands")
        # back to holding speed before the next test
        answer = send_command(page, "loading_mode", {"speed_setpoint_rpm": "5000"}, "speed")
        assert answer.startswith("accepted"), answer

        page.goto(f"{url}/#/bench/{BENCH}/events")
        page.fill("#event-text", "erin")
        rows = page.locator("#events tbody tr")
        assert wait_for(lambda: rows.count() >= 3, 10)
        texts = [rows.nth(k).text_content() or "" for k in range(rows.count())]
        assert any("power_setpoint_kw" in t and "7000" in t for t in texts), texts
        assert any("brake_inlet_valve_cmd" in t for t in texts), texts


def test_mnemonic_readouts_refresh_twice_a_second_from_one_snapshot(station: Station) -> None:
    """The values arrive 10x a second; the diagram's readouts are redrawn at most every
    500 ms (all at once), but they are redrawn: a noisy exhaust temperature changes."""
    with browser_page("controls-refresh", station.url) as (page, _):
        page.goto(f"{station.url}/#/bench/{BENCH}/mnemonic")
        exhaust = reading(page, "t_exhaust_01_c")
        exhaust.wait_for()
        assert wait_for(
            lambda: "—" not in (exhaust.locator("tspan.reading").text_content() or "—"), 15
        )
        page.evaluate(
            """() => {
                window.refreshes = [];
                const svg = document.querySelector('#mnemonic svg');
                new MutationObserver((records) => window.refreshes.push(
                    [performance.now(), records.length]))
                    .observe(svg, { characterData: true, childList: true, subtree: true });
            }"""
        )
        time.sleep(4.0)
        # one refresh changes many texts in one task (one callback); a reading that crosses
        # a limit between refreshes changes one or two
        batches = page.evaluate("window.refreshes")
        refreshes = [t for t, changed in batches if changed >= 10]
        gaps = [b - a for a, b in itertools.pairwise(refreshes)]
        assert len(refreshes) >= 4, refreshes  # they go on (4 s at 2 Hz: about 8)
        assert len(refreshes) <= 10, refreshes  # not 10x a second (about 40)
        assert min(gaps) >= 400, gaps


def test_overspeed_trip_turns_red_shows_the_banner_and_resets_from_the_page(
    station: Station,
) -> None:
    url = station.url
    with browser_page("controls-trip", url) as (page, _):
        assert wait_for(lambda: get_json(f"{url}/api/hall")[0]["state"] == "running", 10)
        page.goto(f"{url}/#/bench/{BENCH}/mnemonic")
        fast = reading(page, "n_fr_fast_rpm")
        fast.wait_for()
        assert wait_for(
            lambda: "—" not in (fast.locator("tspan.reading").text_content() or "—"), 10
        )
        assert fast.get_attribute("data-trip-high") == "7250"
        # every class the fast speed's text takes, from now on (the overspeed lasts < 1 s)
        page.evaluate(
            """() => {
                window.fastClasses = [];
                const node = document.querySelector(
                    '#mnemonic svg text[data-channel="n_fr_fast_rpm"]');
                new MutationObserver(() => window.fastClasses.push(node.getAttribute("class")))
                    .observe(node, { attributes: true, attributeFilter: ["class"] });
            }"""
        )
        # the brake unloaded at full power: the free turbine runs away to its overspeed trip
        page.fill("#operator", "frank")
        reply = page.evaluate(
            """async (bench) => (await fetch(`/api/benches/${bench}/op`, {method: "POST",
            headers: {"Content-Type": "application/json"}, body: JSON.stringify({
                operator: "frank",
                values: {governor_mode: 3, power_setpoint_kw: 12000, loading_mode: 0}})
            })).json()""",
            BENCH,
        )
        assert reply["accepted"], reply
        banner = page.locator("#mnemonic svg #trip-banner")
        assert wait_for(lambda: banner.get_attribute("class") != "hidden", 60)
        banner_text = page.text_content("#mnemonic svg #trip-banner-text") or ""
        assert banner_text.startswith("TRIP: ") and "overspeed" in banner_text, banner_text
        assert wait_for(lambda: page.locator("#banner .trip").is_visible(), 5)  # the hall's push
        seen = page.evaluate("window.fastClasses")
        assert any("trip" in (c or "").split() for c in seen), seen
        screenshot(page, "controls-trip")

        # the reset from the commands page: refused while the overspeed holds, then accepted
        page.goto(f"{url}/#/bench/{BENCH}/commands")
        page.wait_for_selector("#trip-reset")
        deadline = time.monotonic() + 60
        answer = ""
        while time.monotonic() < deadline:
            page.click("#trip-reset")
            assert "trip reset" in (page.text_content("#confirm") or "")
            answer = confirm_and_wait(page)
            if answer.startswith("accepted"):
                break
            time.sleep(1.0)
        assert answer.startswith("accepted"), answer
        assert wait_for(lambda: get_json(f"{url}/api/hall")[0]["state"] != "tripped", 10)
        assert wait_for(lambda: page.locator("#banner").is_hidden(), 5)
        events = get_json(f"{url}/api/benches/{BENCH}")["events"]
        assert any(e["kind"] == "operator" and "frank" in e["text"] for e in events)
        assert any("trip reset" in e["text"] for e in events if e["kind"] == "protection")
        page.goto(f"{url}/#/bench/{BENCH}/mnemonic")
        page.wait_for_selector("#mnemonic svg #trip-banner", state="attached")
        assert wait_for(lambda: page.evaluate("state.live !== null"), 5)
        assert wait_for(
            lambda: page.locator("#mnemonic svg #trip-banner").get_attribute("class") == "hidden",
            5,
        )
        screenshot(page, "controls-trip-reset")


# -- events (after the commands and the trip: those are what a bench logs) --


def event_rows(page: Any) -> list[dict[str, Any]]:
    return page.eval_on_selector_all(
        "#events tbody tr",
        """(rows) => rows.map((r) => ({kind: r.dataset.kind, text: r.children[2].textContent,
            alarm: r.classList.contains("alarm")}))""",
    )


def test_event_filters_by_kind_text_and_alarm(station: Station) -> None:
    with browser_page("controls-events", station.url) as (page, _):
        page.goto(f"{station.url}/#/bench/{BENCH}/events")
        page.wait_for_selector("#events tbody tr")
        everything = event_rows(page)
        kinds = sorted({e["kind"] for e in everything})
        assert len(kinds) >= 2 and any(e["alarm"] for e in everything), everything[:10]
        for kind in kinds:
            page.select_option("#event-kind", kind)
            rows = event_rows(page)
            assert rows and all(e["kind"] == kind for e in rows), (kind, rows[:3])
        page.select_option("#event-kind", "")
        # the operators' names are in their commands' events (the tests before sent them)
        word = next(e["text"] for e in everything if "frank" in e["text"])
        page.fill("#event-text", "FRANK")  # case does not matter
        rows = event_rows(page)
        assert rows and all("frank" in e["text"].lower() for e in rows)
        assert len(rows) < len(everything)
        assert word in [e["text"] for e in rows]
        page.fill("#event-text", "")
        page.check("#alarms-only")
        rows = event_rows(page)
        assert rows and all(e["alarm"] for e in rows) and len(rows) < len(everything)
        screenshot(page, "controls-events")


# -- protocols, origin, TLS --


def _hilgw(*args: str) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", *args], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr


def _short_program(path: Path, power_kw: int) -> Path:
    return write_program(path, f"hold {power_kw} kW", [hold_step("hold", 4, power_kw, 5000)])


def test_protocol_page_shows_the_theil_table_of_a_real_compare(
    station: Station, tmp_path: Path
) -> None:
    measured, simulated = station.results / "measured", tmp_path / "simulated"
    _hilgw("simulate", "--quiet", "--scenario", str(_short_program(tmp_path / "a.yaml", 6000)),
           "--out", str(measured))  # fmt: skip
    _hilgw("simulate", "--quiet", "--scenario", str(_short_program(tmp_path / "b.yaml", 6500)),
           "--out", str(simulated))  # fmt: skip
    compare = measured / "compare.json"
    _hilgw("compare", str(measured / "run.csv"), str(simulated / "run.csv"), "--json", str(compare))
    written = json.loads(compare.read_text())["channels"]
    with browser_page("controls-protocol", station.url) as (page, _):
        page.goto(f"{station.url}/#/protocols")
        page.locator("#protocol-list a", has_text="measured").click()
        theil = page.locator("#protocol #theil tbody tr")
        theil.first.wait_for()
        assert theil.count() == len(written)
        for k, channel in enumerate(written):
            cells = theil.nth(k).locator("td")
            assert cells.nth(0).text_content() == channel["channel"]
            assert cells.nth(1).text_content() == channel["unit"]
            shown = float(cells.nth(2).text_content() or "nan")
            assert shown == pytest.approx(channel["theil_u_pct"], rel=0.01, abs=0.006)
            assert (cells.nth(5).text_content() or "") == str(channel["n_samples"])
        # n_t_rpm differs between 6 and 6.5 MW: a Theil coefficient above zero
        n_t = next(c for c in written if c["channel"] == "n_t_rpm")
        assert n_t["theil_u_pct"] > 0.05
        screenshot(page, "controls-protocol")


def test_websocket_from_a_foreign_origin_is_refused(station: Station) -> None:
    import aiohttp

    ws_url = station.url.replace("http://", "ws://") + "/ws"

    async def handshake(origin: str) -> int | str:
        async with aiohttp.ClientSession() as session:
            try:
                async with session.ws_connect(ws_url, origin=origin) as ws:
                    message = await ws.receive_json(timeout=5)
                    return str(message.get("type"))
            except aiohttp.WSServerHandshakeError as error:
                return error.status

    assert asyncio.run(handshake("http://evil.example")) == 403
    assert asyncio.run(handshake(station.url.replace("127.0.0.1", "localhost"))) == 403
    assert asyncio.run(handshake(station.url)) == "tick"  # the station's own page may


def self_signed(folder: Path) -> tuple[Path, Path]:
    """A certificate for 127.0.0.1 signed by its own key (PEM files)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "hilgw test station")])
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=1))
        .add_extension(
            x509.SubjectAlternativeName([x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
            critical=False,
        )
        .sign(key, hashes.SHA256())
    )
    cert_path, key_path = folder / "station.crt", folder / "station.key"
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    key_path.write_bytes(
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )
    return cert_path, key_path


def test_station_over_tls_serves_the_page_and_its_websocket(
    station: Station, tmp_path: Path
) -> None:
    cert, key = self_signed(tmp_path)
    with processes(tmp_path) as start:
        _, url = start_ui(
            start, [station.zenoh_port], "--tls-cert", str(cert), "--tls-key", str(key)
        )
        assert url.startswith("https://127.0.0.1:")
        with browser_page("controls-tls", url, ignore_https_errors=True) as (page, requests):
            page.goto(f"{url}/#/hall")
            page.locator(f'tr[data-bench="{BENCH}"]').wait_for()
            link = page.locator("#link")
            assert wait_for(lambda: link.text_content() == "connected", 10)
            assert page.evaluate("location.protocol") == "https:"
            assert page.evaluate("state.ws.url").startswith("wss://127.0.0.1:")
            assert all(u.startswith((url, url.replace("https", "wss"))) for u in requests)
            assert any(u.startswith("wss://") for u in requests)
            screenshot(page, "controls-tls")
