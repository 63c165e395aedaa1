"""The operator station's web server (aiohttp): pages, a small JSON API and WebSocket push.

The browser never sees the raw streams. Each WebSocket gets one message with what
changed as soon as the history has a new row (at most one per MIN_PUSH_INTERVAL_S: 50
updates a second, the history's own rate; at least every MIN_PUSH_INTERVAL_S +
PUSH_PERIOD_S without rows): the hall (every HALL_PERIOD_S), the watched bench's status
and values (every VALUES_PERIOD_S), the new rows of the trends it watches (from the 50 Hz
history), new events, and a spectrum when a spectrum view is open (every
SPECTRUM_PERIOD_S). Pushing on the row's arrival rather than on a fixed 25 ms period
takes the period's half (12.5 ms on average) off the sample-to-screen latency. Longer
windows come from ``/api/benches/{id}/history`` reduced to min/max buckets.

Commands (``POST /api/benches/{id}/op``) go to the bench's ``op`` queryable, which checks
them by the same rule as every fieldbus and answers accepted or refused with the reason;
``--read-only`` refuses them here and the page offers none. See :mod:`security` for the
token and Origin rules. Everything the page loads comes from this server (a
Content-Security-Policy of ``'self'`` enforces it in the browser too).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import re
import time
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from hilgw.ui.hall import BenchView, Hall
from hilgw.ui.protocols import ProtocolStore
from hilgw.ui.security import COOKIE, authorised, origin_allowed

log = logging.getLogger(__name__)

PUSH_PERIOD_S = 0.025
MIN_PUSH_INTERVAL_S = 0.02
HALL_PERIOD_S = 0.25
VALUES_PERIOD_S = 0.1
SPECTRUM_PERIOD_S = 0.25
MAX_TREND_CHANNELS = 24
MAX_ROWS_PER_PUSH = 500
MAX_EVENTS_PER_PUSH = 200
MAX_HISTORY_POINTS = 4000
MAX_MESSAGE_BYTES = 64 * 1024
OPERATOR = re.compile(r"^[\w .@-]{1,64}$")
STATIC_TYPES = {
    ".html": "text/html",
    ".js": "text/javascript",
    ".css": "text/css",
    ".svg": "image/svg+xml",
}
CSP = (
    "default-src 'self'; connect-src 'self'; img-src 'self' data:; "
    "style-src 'self' 'unsafe-inline'; script-src 'self'; frame-ancestors 'none'"
)


@dataclass(frozen=True, slots=True)
class UiSettings:
    host: str = "127.0.0.1"
    port: int = 8050
    read_only: bool = False
    token: str | None = None
    results: tuple[Path, ...] = ()
    scheme: str = "http"


@dataclass(slots=True)
class Watch:
    """What one browser tab looks at."""

    bench: str | None = None
    trend: list[str] = field(default_factory=list)
    trend_seen: int = -1  # history row number pushed last; -1: none yet
    spectrum: str | None = None
    events_seen: int = 0


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _values(array: Any) -> list[float | None]:
    return [None if not math.isfinite(v) else float(f"{v:.6g}") for v in array.tolist()]


def bench_name(bench: BenchView) -> str:
    if not bench.profile_json:
        return bench.bench_id
    try:
        return str(json.loads(bench.profile_json)["bench"]["name"])
    except (ValueError, KeyError, TypeError):
        return bench.bench_id


def hall_rows(hall: Hall) -> list[dict[str, Any]]:
    now = time.monotonic()
    rows = []
    with hall.lock:
        for bench in sorted(hall.benches.values(), key=lambda b: b.bench_id):
            s = bench.status
            rows.append(
                {
                    "id": bench.bench_id,
                    "name": bench_name(bench),
                    "state": bench.state(now),
                    "status": s,
                    "age_s": round(now - bench.status_received_s, 3) if s else None,
                    "alarms": sum(1 for e in bench.events if e.alarm and not e.acknowledged_by),
                }
            )
    return rows


class RowSignal:
    """A new history row, from Zenoh's threads to the pushes on the event loop.

    ``generation`` counts the rows signalled; a push remembers the generation it sent
    and waits only if no row came since (a row that came while it slept is not missed)."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._future: asyncio.Future[None] = loop.create_future()
        self.generation = 0

    def notify_threadsafe(self) -> None:
        """From any thread: wake the pushes (nothing once the loop has closed)."""
        with contextlib.suppress(RuntimeError):  # the station stopped since the row came
            self._loop.call_soon_threadsafe(self._fire)

    def _fire(self) -> None:
        self.generation += 1
        if not self._future.done():
            self._future.set_result(None)
        self._future = self._loop.create_future()

    async def wait(self, seen: int, timeout_s: float) -> None:
        """Until a row newer than generation ``seen``, or ``timeout_s``."""
        if self.generation == seen:
            await asyncio.wait([self._future], timeout=timeout_s)


class Station:
    """The request handlers around one hall."""

    def __init__(self, hall: Hall, settings: UiSettings) -> None:
        self.hall = hall
        self.settings = settings
        self.protocols = ProtocolStore(list(settings.results))
        self._mnemonics: dict[str, tuple[str, str]] = {}  # bench -> (profile json, svg)
        self.counters: dict[str, int] = {"ws_messages": 0, "commands": 0, "refused": 0}
        #: set by serve (it needs the running loop); None: pushes every PUSH_PERIOD_S
        self.rows: RowSignal | None = None

    def app(self) -> web.Application:
        app = web.Application(middlewares=[self._guard], client_max_size=MAX_MESSAGE_BYTES)
        r = app.router
        r.add_get("/", self.index)
        r.add_get("/static/{name}", self.static)
        r.add_get("/api/config", self.config)
        r.add_get("/api/hall", self.api_hall)
        r.add_get("/api/benches/{bench}", self.api_bench)
        r.add_get("/api/benches/{bench}/mnemonic.svg", self.mnemonic)
        r.add_get("/api/benches/{bench}/history", self.history)
        r.add_post("/api/benches/{bench}/op", self.operate)
        r.add_post("/api/benches/{bench}/ack", self.acknowledge)
        r.add_get("/api/protocols", self.protocol_list)
        r.add_get("/api/protocols/{run}", self.protocol)
        r.add_get("/api/protocols/{run}/plot.png", self.protocol_plot)
        r.add_get("/ws", self.websocket)
        return app

    # -- guard: token, Origin, headers --

    @web.middleware
    async def _guard(self, request: web.Request, handler: Any) -> web.StreamResponse:
        token = self.settings.token
        offered = request.query.get("token")
        login = token is not None and offered is not None and request.path == "/"
        if login and authorised(token, {COOKIE: offered or ""}, {}):
            found = web.HTTPFound("/")
            found.set_cookie(COOKIE, offered or "", httponly=True, samesite="Strict")
            raise found
        if not authorised(token, request.cookies, request.headers):
            raise web.HTTPUnauthorized(text="open /?token=<the station's token> first\n")
        if request.method != "GET" or request.path == "/ws":
            origin = request.headers.get("Origin")
            if not origin_allowed(origin, self.settings.scheme, request.headers.get("Host")):
                raise web.HTTPForbidden(text=f"origin {origin} is not this station\n")
        response: web.StreamResponse = await handler(request)
        response.headers["Content-Security-Policy"] = CSP
        response.headers["X-Content-Type-Options"] = "nosniff"
        response.headers["Cache-Control"] = "no-store"
        return response

    # -- pages --

    async def index(self, request: web.Request) -> web.Response:
        return self._static_file("index.html")

    async def static(self, request: web.Request) -> web.Response:
        return self._static_file(request.match_info["name"])

    def _static_file(self, name: str) -> web.Response:
        suffix = Path(name).suffix
        if "/" in name or name.startswith(".") or suffix not in STATIC_TYPES:
            raise web.HTTPNotFound()
        file = resources.files("hilgw.ui").joinpath("static", name)
        if not file.is_file():
            raise web.HTTPNotFound()
        return web.Response(body=file.read_bytes(), content_type=STATIC_TYPES[suffix])

    async def config(self, request: web.Request) -> web.Response:
        from hilgw.profile.loader import bundled_dir
        from hilgw.runtime.commands import DYNO_MODES, GOVERNOR_MODES

        return web.json_response(
            {
                "read_only": self.settings.read_only,
                # what a bench can start by name (its own bundled scenarios: the same package)
                "scenarios": sorted(p.stem for p in bundled_dir("scenarios").glob("*.yaml")),
                "modes": {
                    "governor_mode": list(GOVERNOR_MODES),
                    "loading_mode": [*DYNO_MODES, "valves"],
                },
                "push_period_s": PUSH_PERIOD_S,
            }
        )

    async def api_hall(self, request: web.Request) -> web.Response:
        return web.json_response(hall_rows(self.hall))

    def _bench(self, request: web.Request) -> BenchView:
        bench = self.hall.benches.get(request.match_info["bench"])
        if bench is None:
            raise web.HTTPNotFound(text="no such bench\n")
        return bench

    async def api_bench(self, request: web.Request) -> web.Response:
        bench = self._bench(request)
        with self.hall.lock:
            record = {
                "id": bench.bench_id,
                "name": bench_name(bench),
                "state": bench.state(time.monotonic()),
                "channels": [c.as_dict() for c in bench.channels],
                "status": bench.status,
                "events": [e.as_dict() for e in bench.events],
            }
        return web.json_response(record)

    async def mnemonic(self, request: web.Request) -> web.Response:
        bench = self._bench(request)
        profile_json = bench.profile_json
        if not profile_json:
            raise web.HTTPServiceUnavailable(text="the bench's profile has not arrived yet\n")
        cached = self._mnemonics.get(bench.bench_id)
        if cached is None or cached[0] != profile_json:
            svg = await asyncio.get_running_loop().run_in_executor(None, _mnemonic_of, profile_json)
            cached = (profile_json, svg)
            self._mnemonics[bench.bench_id] = cached
        return web.Response(text=cached[1], content_type="image/svg+xml")

    async def history(self, request: web.Request) -> web.Response:
        bench = self._bench(request)
        names = [n for n in request.query.get("channels", "").split(",") if n]
        try:
            span_s = min(max(float(request.query.get("span_s", "60")), 1.0), 3600.0)
            points = min(max(int(request.query.get("points", "1000")), 10), MAX_HISTORY_POINTS)
        except ValueError:
            raise web.HTTPBadRequest(text="span_s and points must be numbers\n") from None
        with self.hall.lock:
            columns = [bench.column(n) for n in names[:MAX_TREND_CHANNELS]]
            if any(c is None for c in columns):
                raise web.HTTPBadRequest(text="unknown channel\n")
            history = bench.history
            if history is None:
                return web.json_response({"t": [], "v": [], "channels": names})
            times, values = history.window(span_s, [c for c in columns if c is not None], points)
        return web.json_response(
            {"t": times.tolist(), "v": [_values(row) for row in values], "channels": names}
        )

    # -- commands --

    async def operate(self, request: web.Request) -> web.Response:
        # a read-only station refuses every command, for a bench it knows or not (yet):
        # the refusal does not depend on discovery (CI: 404 for a bench not seen yet)
        if self.settings.read_only:
            self.counters["refused"] += 1
            raise web.HTTPForbidden(text="this station is read-only\n")
        bench = self._bench(request)
        try:
            body = await request.json()
        except ValueError:
            raise web.HTTPBadRequest(text="the request is not JSON\n") from None
        if not isinstance(body, dict):
            raise web.HTTPBadRequest(text="the request is not a JSON object\n")
        operator = str(body.get("operator", "")).strip()
        if not OPERATOR.match(operator):
            return web.json_response(
                {"accepted": False, "reason": "an operator name (1-64 letters) is required"}
            )
        action = body.get("action", "command")
        forwarded: dict[str, Any] = {"operator": operator, "action": action}
        if action == "scenario_start":
            forwarded["scenario"] = body.get("scenario", "")
        else:
            forwarded["values"] = body.get("values", {})
        request_json = json.dumps(forwarded)
        self.counters["commands"] += 1
        reply = await asyncio.get_running_loop().run_in_executor(
            None, self.hall.query, f"{bench.root}/op", request_json
        )
        if reply is None:
            return web.json_response(
                {"accepted": False, "reason": "the bench did not answer (is it running?)"}
            )
        try:
            return web.json_response(json.loads(reply))
        except ValueError:
            return web.json_response({"accepted": False, "reason": reply})

    async def acknowledge(self, request: web.Request) -> web.Response:
        bench = self._bench(request)
        try:
            body = await request.json()
            seq, operator = int(body["seq"]), str(body["operator"]).strip()
        except (ValueError, KeyError, TypeError):
            raise web.HTTPBadRequest(text="expected {seq, operator}\n") from None
        if not OPERATOR.match(operator):
            raise web.HTTPBadRequest(text="an operator name is required\n")
        return web.json_response({"ok": self.hall.acknowledge(bench.bench_id, seq, operator)})

    # -- protocols --

    async def protocol_list(self, request: web.Request) -> web.Response:
        return web.json_response(self.protocols.runs())

    async def protocol(self, request: web.Request) -> web.Response:
        run = self.protocols.get(request.match_info["run"])
        if run is None:
            raise web.HTTPNotFound()
        return web.json_response(run)

    async def protocol_plot(self, request: web.Request) -> web.Response:
        plot = self.protocols.plot(request.match_info["run"])
        if plot is None:
            raise web.HTTPNotFound()
        return web.Response(body=plot, content_type="image/png")

    # -- push --

    async def websocket(self, request: web.Request) -> web.WebSocketResponse:
        # no per-message deflate: on loopback or a test hall's LAN zlib costs the station
        # more CPU than the bytes it saves (40 small JSON messages a second per page)
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=MAX_MESSAGE_BYTES, compress=False)
        await ws.prepare(request)
        watch = Watch()
        pusher = asyncio.create_task(self._push(ws, watch))
        try:
            async for message in ws:
                if message.type == WSMsgType.TEXT:
                    self._on_message(watch, message.data)
        finally:
            pusher.cancel()
        return ws

    def _on_message(self, watch: Watch, text: str) -> None:
        try:
            data = json.loads(text)
        except ValueError:
            return
        if not isinstance(data, dict):
            return
        if data.get("type") == "watch":
            bench = str(data["bench"]) if data.get("bench") else None
            trend = [str(n) for n in data.get("trend") or []][:MAX_TREND_CHANNELS]
            if bench != watch.bench or trend != watch.trend:
                watch.trend_seen = -1
            if bench != watch.bench:
                # another bench: its newest events from the start (the page keeps those it
                # has by seq), not from where the bench before left off
                watch.events_seen = 0
            watch.bench = bench
            watch.trend = trend
            watch.spectrum = str(data["spectrum"]) if data.get("spectrum") else None

    async def _push(self, ws: web.WebSocketResponse, watch: Watch) -> None:
        next_hall = next_values = next_spectrum = 0.0
        while not ws.closed:
            seen = self.rows.generation if self.rows is not None else 0
            now = time.monotonic()
            message: dict[str, Any] = {"type": "tick", "wall_s": time.time()}
            if now >= next_hall:
                next_hall = now + HALL_PERIOD_S
                message["hall"] = hall_rows(self.hall)
            bench = self.hall.benches.get(watch.bench) if watch.bench else None
            if bench is not None:
                if now >= next_values:
                    next_values = now + VALUES_PERIOD_S
                    message["bench"] = self._values_of(bench)
                trend = self._trend_rows(bench, watch)
                if trend is not None:
                    message["trend"] = trend
                events = self._new_events(bench, watch)
                if events:
                    message["events"] = events
                    message["events_bench"] = bench.bench_id  # a page just switched drops them
                if watch.spectrum and now >= next_spectrum:
                    next_spectrum = now + SPECTRUM_PERIOD_S
                    spectrum = self._spectrum(bench, watch.spectrum)
                    if spectrum is not None:
                        message["spectrum"] = spectrum
            if len(message) > 2:
                try:
                    await ws.send_str(json.dumps(message))
                except (ConnectionError, RuntimeError):
                    return
                self.counters["ws_messages"] += 1
            if self.rows is None:
                await asyncio.sleep(PUSH_PERIOD_S)
                continue
            await asyncio.sleep(MIN_PUSH_INTERVAL_S)
            await self.rows.wait(seen, PUSH_PERIOD_S)

    def _values_of(self, bench: BenchView) -> dict[str, Any]:
        with self.hall.lock:
            return {
                "id": bench.bench_id,
                "state": bench.state(time.monotonic()),
                "status": bench.status,
                "t": _finite(bench.snapshot_time_s),
                "values": _values(bench.values),
                "bits": bench.status_bits.tolist(),
            }

    def _trend_rows(self, bench: BenchView, watch: Watch) -> dict[str, Any] | None:
        if not watch.trend:
            return None
        with self.hall.lock:
            history = bench.history
            columns = [bench.column(n) for n in watch.trend]
            if history is None or any(c is None for c in columns):
                return None
            first = watch.trend_seen
            if first < 0:  # a new watch: the page loaded its window over HTTP
                watch.trend_seen = history.written
                return None
            if history.written == first:
                return None
            first = max(first, history.written - MAX_ROWS_PER_PUSH)
            written, times, values = history.since(first, [c for c in columns if c is not None])
        watch.trend_seen = written
        return {
            "id": bench.bench_id,
            "channels": watch.trend,
            "t": times.tolist(),
            "v": [_values(row) for row in values],
        }

    def _new_events(self, bench: BenchView, watch: Watch) -> list[dict[str, Any]]:
        """The events this page has not had (newest last); walks back from the newest only
        as far as the page has seen, so a quiet bench costs one comparison per push."""
        fresh: list[dict[str, Any]] = []
        with self.hall.lock:
            for event in reversed(bench.events):
                if event.seq <= watch.events_seen or len(fresh) == MAX_EVENTS_PER_PUSH:
                    break
                fresh.append(event.as_dict())
            if bench.events:
                watch.events_seen = max(watch.events_seen, bench.events[-1].seq)
        fresh.reverse()
        return fresh

    def _spectrum(self, bench: BenchView, channel: str) -> dict[str, Any] | None:
        from hilgw.ui.spectrum import spectrum_view

        block = self.hall.spectrum_block(bench.bench_id, channel)
        if block is None:
            return None
        status = bench.status
        view = spectrum_view(
            block, float(status.get("n_fr_rpm", 0.0)), float(status.get("n_t_rpm", 0.0))
        )
        return {"channel": channel, **asdict(view)}


def _mnemonic_of(profile_json: str) -> str:
    """The bench's mnemonic diagram from its profile (pydantic and the artifacts: heavy,
    so done once per profile, off the event loop)."""
    from hilgw.profile.artifacts import build_artifacts
    from hilgw.profile.schema import Profile
    from hilgw.ui.mnemonic import mnemonic_svg

    profile = Profile.model_validate_json(profile_json)
    return mnemonic_svg(profile, build_artifacts(profile).registry)


async def serve(hall: Hall, settings: UiSettings, stop: asyncio.Event, ssl: Any = None) -> None:
    """Serve until ``stop`` is set."""
    station = Station(hall, settings)
    station.rows = RowSignal(asyncio.get_running_loop())
    hall.on_rows = station.rows.notify_threadsafe
    runner = web.AppRunner(station.app(), access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, settings.host, settings.port, ssl_context=ssl)
    await site.start()
    try:
        await stop.wait()
    finally:
        hall.on_rows = None
        await runner.cleanup()
