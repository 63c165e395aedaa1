"""The operator station's server without a browser: its security rules over real HTTP,
its bounded history and spectrum, and its protocol pages from a real ``simulate --out``.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import subprocess
import sys
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hilgw.endpoints.zenoh.codec import RcpBlock
from hilgw.endpoints.zenoh.session import client_session
from hilgw.errors import ConfigError
from hilgw.launch import build_gateway
from hilgw.ui.hall import History
from hilgw.ui.protocols import ProtocolStore
from hilgw.ui.security import authorised, check_listen, is_loopback, origin_allowed
from hilgw.ui.server import UiSettings
from hilgw.ui.spectrum import MAX_BINS, spectrum_view
from livegateway import Running, free_port, wait_for

TOKEN = "s3cret-token-for-the-hall"


# -- pure rules --


@pytest.mark.parametrize(
    ("host", "token", "ok"),
    [
        ("127.0.0.1", None, True),
        ("::1", None, True),
        ("localhost", None, True),
        ("0.0.0.0", None, False),
        ("192.168.1.20", None, False),
        ("0.0.0.0", TOKEN, True),
        ("127.0.0.1", "short", False),
    ],
)
def test_listening_beyond_loopback_needs_a_token(host: str, token: str | None, ok: bool) -> None:
    if ok:
        check_listen(host, token)
    else:
        with pytest.raises(ConfigError, match="token"):
            check_listen(host, token)
    assert is_loopback(host) == (host in ("127.0.0.1", "::1", "localhost"))


@pytest.mark.parametrize(
    ("origin", "allowed"),
    [
        (None, True),
        ("http://127.0.0.1:8050", True),
        ("http://evil.example", False),
        ("http://127.0.0.1:8051", False),
        ("https://127.0.0.1:8050", False),
    ],
)
def test_origin_must_be_the_station_itself(origin: str | None, allowed: bool) -> None:
    assert origin_allowed(origin, "http", "127.0.0.1:8050") == allowed


def test_token_by_cookie_or_bearer() -> None:
    assert authorised(None, {}, {})
    assert authorised(TOKEN, {"hilgw_token": TOKEN}, {})
    assert authorised(TOKEN, {}, {"Authorization": f"Bearer {TOKEN}"})
    assert not authorised(TOKEN, {"hilgw_token": "wrong"}, {})
    assert not authorised(TOKEN, {}, {})


def test_history_is_a_bounded_ring_and_keeps_spikes_when_reduced() -> None:
    history = History(2, rows=1000)
    for k in range(5000):
        spike = 100.0 if k == 4500 else 0.0
        history.add(k * 0.02, np.array([float(k), spike]))
    assert history.written == 5000
    written, times, values = history.since(0, [0])
    assert written == 5000 and len(times) == 1000 and times[0] == pytest.approx(4000 * 0.02)
    times, values = history.window(10.0, [0, 1], points=50)
    assert len(times) <= 50
    assert times[-1] == pytest.approx(4999 * 0.02)
    assert values[:, 1].max() == 100.0  # the one-row spike survives a 10x reduction


def test_spectrum_finds_a_shaft_order_with_its_amplitude() -> None:
    rate_hz, n = 102_400.0, 10_240
    t = np.arange(n) / rate_hz
    n_fr_rpm = 6000.0  # 100 Hz
    samples = 3.0 * np.sin(2 * np.pi * 100.0 * t) + 0.5 * np.sin(2 * np.pi * 200.0 * t)
    view = spectrum_view(
        RcpBlock(0, 1.0, 1 / rate_hz, "g", samples.astype(np.float32)), n_fr_rpm, 9000
    )
    assert len(view.frequencies_hz) <= MAX_BINS
    peak = int(np.argmax(view.amplitudes))
    assert view.frequencies_hz[peak] == pytest.approx(100.0, abs=2 * 50.0)
    assert max(view.amplitudes) == pytest.approx(3.0, rel=0.1)
    assert view.orders_hz["1x n_FR"] == pytest.approx(100.0)
    assert view.orders_hz["2x n_T"] == pytest.approx(300.0)


def test_protocols_from_a_real_simulate_run(tmp_path: Path) -> None:
    scenario = tmp_path / "short.yaml"
    scenario.write_text(
        "name: short\ndescription: two modes\nreference: physical\n"
        "start: {speed_rpm: 5000, power_kw: 6000}\nsteps:\n"
        "  - name: hold\n    duration_s: 3\n    governor: {mode: power, power_kw: 6000}\n"
        "    dynamometer: {mode: speed, speed_rpm: 5000}\n"
        "    expect: [{value: plant.n_fr_rpm, within: [4900, 5100]}]\n"
    )
    out = tmp_path / "runs" / "short-run"
    command = ["simulate", "--scenario", str(scenario), "--out", str(out), "--quiet"]
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", *command],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    (out / "compare.json").write_text(json.dumps({"channels": [{"channel": "n_fr_rpm"}]}))
    store = ProtocolStore([tmp_path / "runs"])
    runs = store.runs()
    assert [r["id"] for r in runs] == ["short-run"] and runs[0]["passed"] is True
    run = store.get("short-run")
    assert run is not None and run["report"]["assertions"][0]["passed"] is True
    assert run["plot"] and (store.plot("short-run") or b"").startswith(b"\x89PNG")
    assert run["compare"]["channels"][0]["channel"] == "n_fr_rpm"
    assert store.get("../etc") is None


# -- over real HTTP, with a real bench behind Zenoh --


@contextmanager
def station(settings: UiSettings, zenoh_port: int) -> Iterator[tuple[str, Any]]:
    from hilgw.ui.hall import Hall
    from hilgw.ui.server import serve

    hall = Hall(lambda: client_session([f"tcp/127.0.0.1:{zenoh_port}"]))
    hall.start()
    loop = asyncio.new_event_loop()
    stop = asyncio.Event()
    thread = threading.Thread(
        target=loop.run_until_complete, args=(serve(hall, settings, stop),), daemon=True
    )
    thread.start()
    url = f"http://127.0.0.1:{settings.port}"
    assert wait_for(lambda: _status(f"{url}/api/config", token=settings.token) == 200, 10)
    try:
        yield url, hall
    finally:
        loop.call_soon_threadsafe(stop.set)
        thread.join(10)
        hall.close()


def _status(url: str, *, token: str | None = None, **kwargs: Any) -> int:
    try:
        return _request(url, token=token, **kwargs)[0]
    except OSError:
        return 0


def _request(
    url: str,
    *,
    token: str | None = None,
    body: dict[str, Any] | None = None,
    origin: str | None = None,
) -> tuple[int, str]:
    headers = {"Content-Type": "application/json"}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    if origin:
        headers["Origin"] = origin
    data = json.dumps(body).encode() if body is not None else None
    request = urllib.request.Request(url, data=data, headers=headers)
    try:
        with urllib.request.urlopen(request, timeout=5) as response:
            return response.status, response.read().decode()
    except urllib.error.HTTPError as error:
        return error.code, error.read().decode()


@pytest.fixture(scope="module")
def bench() -> Iterator[int]:
    zenoh_port = free_port()
    gateway = build_gateway(
        None,
        time_mode="realtime",
        socketcand_port=0,
        modbus_port=-1,
        zenoh_listen=f"tcp/127.0.0.1:{zenoh_port}",
        start_speed_rpm=5000,
        start_power_kw=6000,
        opcua_port=-1,
    )
    with Running(gateway):
        yield zenoh_port


def test_station_api_lists_the_bench_and_serves_bounded_history(bench: int) -> None:
    with station(UiSettings(port=free_port()), bench) as (url, hall):
        assert wait_for(lambda: "gpu12-hb" in _request(f"{url}/api/hall")[1], 10)
        assert wait_for(lambda: len(hall.benches["gpu12-hb"].channels) > 100, 10)
        status, text = _request(f"{url}/api/benches/gpu12-hb")
        detail = json.loads(text)
        assert status == 200 and detail["state"] == "running"
        assert wait_for(lambda: (hall.benches["gpu12-hb"].history or History(1, 1)).written > 50, 5)
        query = "channels=n_fr_pickup_1_rpm,torque_knm&span_s=600&points=40"
        history = json.loads(_request(f"{url}/api/benches/gpu12-hb/history?{query}")[1])
        assert 0 < len(history["t"]) <= 40 and len(history["v"][0]) == 2
        assert 4800 < history["v"][-1][0] < 5200
        assert _request(f"{url}/api/benches/gpu12-hb/history?channels=nope")[0] == 400
        svg = _request(f"{url}/api/benches/gpu12-hb/mnemonic.svg")
        assert svg[0] == 200 and 'data-channel="n_fr_pickup_1_rpm"' in svg[1]
        assert _request(f"{url}/static/../server.py")[0] == 404


def test_station_commands_origin_read_only_and_refusals(bench: int) -> None:
    with station(UiSettings(port=free_port()), bench) as (url, hall):
        op = f"{url}/api/benches/gpu12-hb/op"
        assert wait_for(lambda: "gpu12-hb" in hall.benches, 10)
        foreign = _request(op, body={"operator": "eve", "values": {}}, origin="http://evil.example")
        assert foreign[0] == 403
        refused = json.loads(
            _request(op, body={"operator": "carol", "values": {"speed_setpoint_rpm": 99999}})[1]
        )
        assert refused["accepted"] is False and "speed_setpoint_rpm" in refused["reason"]
        nameless = json.loads(_request(op, body={"values": {"loading_mode": 1}})[1])
        assert nameless["accepted"] is False and "operator" in nameless["reason"]
    with station(UiSettings(port=free_port(), read_only=True), bench) as (url, _):
        status, _ = _request(f"{url}/api/benches/gpu12-hb/op", body={"operator": "carol"})
        assert status == 403


async def _events_after_watch(ws: Any, bench_id: str | None, within_s: float) -> list[Any]:
    """Send a watch for ``bench_id``; the events pushed in the next ``within_s``, each with
    the bench the push said they are of."""
    await ws.send_json({"type": "watch", "bench": bench_id, "trend": []})
    seen: list[Any] = []
    loop = asyncio.get_running_loop()
    deadline = loop.time() + within_s
    while (left := deadline - loop.time()) > 0:
        try:
            message = await ws.receive_json(timeout=left)
        except TimeoutError:
            break
        seen += [(message.get("events_bench"), e) for e in message.get("events", [])]
    return seen


def test_a_page_switching_bench_gets_that_benches_events(bench: int) -> None:
    import aiohttp

    with station(UiSettings(port=free_port()), bench) as (url, hall):
        assert wait_for(lambda: "gpu12-hb" in hall.benches, 10)
        op = f"{url}/api/benches/gpu12-hb/op"
        body = {"operator": "dora", "values": {"speed_setpoint_rpm": 99999}}
        assert json.loads(_request(op, body=body)[1])["accepted"] is False
        assert wait_for(lambda: len(hall.benches["gpu12-hb"].events) > 0, 10)

        async def switch() -> tuple[list[Any], list[Any], list[Any]]:
            async with (
                aiohttp.ClientSession() as session,
                session.ws_connect(url.replace("http", "ws") + "/ws") as ws,
            ):
                first = await _events_after_watch(ws, "gpu12-hb", 1.5)
                elsewhere = await _events_after_watch(ws, "another-bench", 0.5)
                back = await _events_after_watch(ws, "gpu12-hb", 1.5)
                return first, elsewhere, back

        first, elsewhere, back = asyncio.run(switch())
        assert first and all(of == "gpu12-hb" for of, _ in first)
        assert not elsewhere
        # back on the bench: its events again (the page dropped them when it left), not
        # only those newer than the last one it was sent
        assert said(first) <= said(back)


def said(events: list[Any]) -> set[tuple[float, str, str]]:
    """Events by what they say: the station renumbers its events when it merges those
    the bench logged before it joined."""
    return {(e["time_s"], e["kind"], e["text"]) for _, e in events}


def test_a_station_that_joins_late_shows_what_the_bench_logged_before(bench: int) -> None:
    """The bench's health record's newest events, merged in bench time with those heard
    since: a refusal logged before the station existed shows up on it."""
    with station(UiSettings(port=free_port()), bench) as (url, hall):
        assert wait_for(lambda: "gpu12-hb" in hall.benches, 10)
        body = {"operator": "early-erin", "values": {"speed_setpoint_rpm": 99999}}
        assert (
            json.loads(_request(f"{url}/api/benches/gpu12-hb/op", body=body)[1])["accepted"]
            is False
        )
    with station(UiSettings(port=free_port()), bench) as (url, hall):

        def texts() -> list[str]:
            status, text = _request(f"{url}/api/benches/gpu12-hb")
            return [e["text"] for e in json.loads(text)["events"]] if status == 200 else []

        assert wait_for(lambda: any("early-erin" in t for t in texts()), 10), texts()
        events = list(hall.benches["gpu12-hb"].events)
        assert [e.time_s for e in events] == sorted(e.time_s for e in events)
        assert len({(e.time_s, e.kind, e.text) for e in events}) == len(events)
        assert [e.seq for e in events] == sorted({e.seq for e in events})


def test_station_with_a_token_refuses_requests_without_it(bench: int) -> None:
    with station(UiSettings(port=free_port(), token=TOKEN), bench) as (url, _):
        assert _request(f"{url}/api/hall")[0] == 401
        assert _request(f"{url}/api/hall", token="wrong-token-wrong-token")[0] == 401
        assert _request(f"{url}/api/hall", token=TOKEN)[0] == 200
        opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor())
        with opener.open(f"{url}/?token={TOKEN}", timeout=5) as response:  # sets the cookie
            assert response.status == 200
        with opener.open(f"{url}/api/hall", timeout=5) as response:
            assert response.status == 200


def test_ui_refuses_a_shared_address_without_a_token() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "hilgw.cli", "ui", "--listen", "0.0.0.0:0"],
        capture_output=True,
        text=True,
        timeout=60,
        env={"PATH": "/usr/bin:/bin"},
    )
    assert done.returncode == 2
    assert "needs an access token" in done.stderr


def test_run_with_ui_starts_the_station_beside_the_gateway(tmp_path: Path) -> None:
    from uiprocs import bench_args, processes

    zenoh, ui = free_port(), free_port()
    with processes(tmp_path) as start:
        args = bench_args(zenoh, "--start-speed-rpm", "5000", "--start-power-kw", "6000")
        bench = start("bench", [*args, "--ui", "--ui-listen", f"127.0.0.1:{ui}"])
        assert bench.wait_for_output(f"operator station: http://127.0.0.1:{ui}/", 20)
        url = f"http://127.0.0.1:{ui}"
        assert wait_for(lambda: _status(f"{url}/api/hall") == 200, 20, step_s=0.2)
        assert wait_for(lambda: "gpu12-hb" in _request(f"{url}/api/hall")[1], 20, step_s=0.2)
        bench.stop()
        assert wait_for(lambda: _status(f"{url}/api/config") == 0, 10)  # stopped with it


def test_spectrum_joins_consecutive_blocks_and_restarts_after_a_gap() -> None:
    from hilgw.ui.hall import SPECTRUM_SAMPLES, Spectrum

    spectrum = Spectrum(subscriber=None)

    def block(sequence: int) -> RcpBlock:
        start = sequence * 256 / 25_600
        return RcpBlock(sequence, start, 1 / 25_600, "g", np.full(256, sequence, np.float32))

    for sequence in range(200):
        spectrum.add(block(sequence))
    record = spectrum.record()
    assert record is not None and len(record.samples) == SPECTRUM_SAMPLES
    assert record.samples[-1] == 199 and record.sequence == 200 - SPECTRUM_SAMPLES // 256
    spectrum.add(block(205))  # blocks 200..204 were lost
    record = spectrum.record()
    assert record is not None and len(record.samples) == 256 and record.sequence == 205


def test_trend_rows_are_pushed_once_each_at_most_fifty_a_second(bench: int) -> None:
    """Each new history row goes out once, in order, and no page gets more than the
    history's own 50 updates a second (the push now follows the rows, not a clock; what
    that takes off the latency is measured by benchmarks/ui.py)."""
    import aiohttp

    with station(UiSettings(port=free_port()), bench) as (url, hall):
        assert wait_for(lambda: "gpu12-hb" in hall.benches, 10)
        assert wait_for(lambda: len(hall.benches["gpu12-hb"].channels) > 0, 10)

        async def watch(seconds: float) -> list[tuple[float, list[float]]]:
            async with (
                aiohttp.ClientSession() as session,
                session.ws_connect(url.replace("http", "ws") + "/ws") as ws,
            ):
                await ws.send_json(
                    {"type": "watch", "bench": "gpu12-hb", "trend": ["n_fr_pickup_1_rpm"]}
                )
                loop = asyncio.get_running_loop()
                got: list[tuple[float, list[float]]] = []
                end = loop.time() + seconds
                while (left := end - loop.time()) > 0:
                    try:
                        message = await ws.receive_json(timeout=left)
                    except TimeoutError:
                        break
                    if "trend" in message:
                        got.append((loop.time(), message["trend"]["t"]))
                return got

        pushes = asyncio.run(watch(4.0))
        assert pushes, "no trend rows were pushed"
        times = [t for _, rows in pushes for t in rows]
        # every row once, in order, 20 ms of bench time apart (a gap of a few rows is a
        # lost overview sample on a starved machine, not a row the push held back)
        assert times == sorted(set(times))
        gaps = [b - a for a, b in itertools.pairwise(times)]
        assert max(gaps) < 0.1 and len(times) > 0.5 * 50 * 3.5
        # at most one push per 20 ms, the history's rate
        span_s = pushes[-1][0] - pushes[0][0]
        assert len(pushes) - 1 <= 50 * span_s * 1.05 + 1
