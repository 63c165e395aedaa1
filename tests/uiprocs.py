"""Real processes for the operator-station tests: ``hilgw run``, ``hilgw router``,
``hilgw ui`` and a headless Chromium driven by Playwright (Debian's browser: Playwright
cannot download its own here). Every process binds to 127.0.0.1 and is stopped on exit.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from livegateway import free_port

CHROMIUM = "/usr/bin/chromium"
#: screenshots a person should look at (git-ignored)
SHOTS = Path(__file__).resolve().parent.parent / "artifacts" / "ui"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-features=MediaRouter,OptimizationHints",
]


class Proc:
    """A hilgw subcommand in its own process group; its output goes to a log file."""

    def __init__(self, args: list[str], log: Path) -> None:
        self.args = args
        self.log_path = log
        self._log = log.open("w")
        self.popen = subprocess.Popen(
            [sys.executable, "-m", "hilgw.cli", *args],
            stdout=self._log,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text()

    def wait_for_output(self, text: str, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.popen.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def stop(self) -> None:
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGTERM)
            try:
                self.popen.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait(5)
        self._log.close()


def bench_args(zenoh_port: int, *extra: str) -> list[str]:
    """``hilgw run`` with Zenoh on ``zenoh_port`` only (no Modbus, no socketcand, no OPC
    UA: two benches on one machine would both ask for its port 4840)."""
    return [
        "run",
        "--quiet",
        "--modbus-port",
        "-1",
        "--opcua-port",
        "-1",
        "--socketcand-port",
        "0",
        "--zenoh-listen",
        f"tcp/127.0.0.1:{zenoh_port}",
        *extra,
    ]


@contextmanager
def processes(tmp: Path) -> Iterator[Callable[..., Proc]]:
    """Start processes with ``start(name, args)``; all are stopped at the end."""
    started: list[Proc] = []

    def start(name: str, args: list[str]) -> Proc:
        proc = Proc(args, tmp / f"{name}.log")
        started.append(proc)
        return proc

    try:
        yield start
    finally:
        for proc in reversed(started):
            proc.stop()


def get_json(url: str, timeout_s: float = 2.0) -> Any:
    with urllib.request.urlopen(url, timeout=timeout_s) as response:
        return json.loads(response.read())


def wait_for(predicate: Callable[[], bool], timeout_s: float, step_s: float = 0.1) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if predicate():
                return True
        except OSError:
            pass
        time.sleep(step_s)
    return False


def start_ui(start: Callable[..., Proc], zenoh_ports: list[int], *extra: str) -> tuple[Proc, str]:
    """``hilgw ui`` connected to ``zenoh_ports``; returns it and its base URL once it serves."""
    port = free_port()
    args = ["ui", "--listen", f"127.0.0.1:{port}"]
    for zenoh_port in zenoh_ports:
        args += ["--connect", f"tcp/127.0.0.1:{zenoh_port}"]
    proc = start("ui", [*args, *extra])
    scheme = "https" if "--tls-cert" in extra else "http"
    url = f"{scheme}://127.0.0.1:{port}"
    if not proc.wait_for_output(f"serving {scheme}://", 20.0):
        raise AssertionError(f"hilgw ui did not start:\n{proc.output()}")
    return proc, url


@contextmanager
def browser_page(
    name: str, base_url: str, ignore_https_errors: bool = False
) -> Iterator[tuple[Any, list[str]]]:
    """A headless Chromium page and the list of every URL it requested (to check that
    nothing left the station's own address); ``ignore_https_errors`` for a station with a
    self-signed certificate."""
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing (Debian package chromium): the browser tests need it")
    SHOTS.mkdir(parents=True, exist_ok=True)
    requests: list[str] = []
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS
        )
        try:
            context = browser.new_context(
                viewport={"width": 1400, "height": 900}, ignore_https_errors=ignore_https_errors
            )
            page = context.new_page()
            page.on("request", lambda request: requests.append(request.url))
            page.on("websocket", lambda ws: requests.append(ws.url))
            page.set_default_timeout(20_000)
            yield page, requests
        finally:
            browser.close()


def screenshot(page: Any, name: str) -> None:
    page.screenshot(path=str(SHOTS / f"{name}.png"), full_page=True)


def send_command(page: Any, section: str, values: dict[str, str], mode: str) -> str:
    """Choose ``mode`` in the commands page's ``section``, fill ``values``, send and confirm;
    the page's answer (``accepted: ...`` or ``refused: ...``)."""
    page.select_option(f"#{section}", label=mode)
    for name, value in values.items():
        page.fill(f"#{name}", value)
    page.click(f"#send-{section}")
    return confirm_and_wait(page)


def confirm_and_wait(page: Any) -> str:
    """Confirm the dialog a command button opened; the page's answer once it is there."""
    result = page.locator("#command-result")
    result.evaluate("(node) => { node.textContent = ''; }")
    page.click("#confirm-yes")
    assert wait_for(lambda: (result.text_content() or "").startswith(("accepted", "refused")), 10)
    return result.text_content() or ""


def hold_step(name: str, duration_s: float, power_kw: float, speed_rpm: float) -> dict[str, Any]:
    """A scenario step that holds the engine's power and the brake's speed."""
    return {
        "name": name,
        "duration_s": duration_s,
        "governor": {"mode": "power", "power_kw": power_kw},
        "dynamometer": {"mode": "speed", "speed_rpm": speed_rpm},
    }


def write_program(path: Path, name: str, steps: list[dict[str, Any]]) -> Path:
    """A physical-reference scenario file starting at the first step's speed and power."""
    import yaml

    first = steps[0]
    program = {
        "name": name,
        "description": f"{name}, for the operator station's tests",
        "reference": "physical",
        "start": {
            "speed_rpm": first["dynamometer"]["speed_rpm"],
            "power_kw": first["governor"]["power_kw"],
        },
        "steps": steps,
    }
    path.write_text(yaml.safe_dump(program))
    return path
