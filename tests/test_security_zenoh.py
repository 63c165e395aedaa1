"""A secured test hall over real processes: ``hilgw security init``, ``hilgw router
--security``, a bench (``hilgw run --security``) and clients, all over loopback mutual TLS.

What is checked is what a hall relies on: only certificates of the hall's CA get a link at
all; an observer watches (subscribes, queries meta) but its command frames never reach the
bench; the bench's own controller closes the loop through the router; the second bench's
controller cannot command the first; a bench cannot publish under another bench's keys.
Whether a frame reached the bench is read from the bench itself (its Zenoh endpoint's
``accepted`` counter in ``meta/health``), never inferred from the sender.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from tests.livegateway import free_port

from hilgw.endpoints.zenoh.params import ZenohParams
from hilgw.endpoints.zenoh.session import open_session
from hilgw.security.zenoh_access import tool_params

HILGW = (sys.executable, "-m", "hilgw.cli")
START_TIMEOUT_S = 90.0
#: how long an unauthorised sender keeps sending command frames (at 100 Hz)
SEND_S = 2.0


@dataclass(frozen=True)
class Hall:
    directory: Path
    router: str  # the router's endpoint as clients dial it (a name its certificate has)
    bench: str  # the bench's own listener, for peers that dial it directly


def _hilgw(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    """``hilgw ARGS`` as a process, to its end."""
    return subprocess.run(
        [*HILGW, *args], capture_output=True, text=True, timeout=timeout_s, check=False
    )


def _init(directory: Path, *benches: str) -> subprocess.CompletedProcess[str]:
    args = ["security", "init", str(directory)]
    for bench in benches:
        args += ["--bench", bench]
    return _hilgw(*args, timeout_s=60.0)


@contextlib.contextmanager
def _process(args: list[str], log: Path) -> Iterator[subprocess.Popen[bytes]]:
    with log.open("wb") as out:
        process = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT)
    try:
        yield process
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(15.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(5.0)


def _wait_for(text: str, log: Path, process: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if text in log.read_text("utf-8", "replace"):
            return
        if process.poll() is not None:
            break
        time.sleep(0.2)
    raise AssertionError(f"'{text}' not seen; the log:\n{log.read_text('utf-8', 'replace')}")


@pytest.fixture(scope="module")
def hall(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Hall]:
    root = tmp_path_factory.mktemp("hall")
    directory = root / "pki"
    made = _init(directory, "b1", "b2")
    assert made.returncode == 0, made.stderr
    router_port, bench_port = free_port(), free_port()
    router = f"tcp/localhost:{router_port}"
    with (
        _process(
            [
                *HILGW,
                "router",
                "--listen",
                f"tcp/127.0.0.1:{router_port}",
                "--security",
                str(directory),
            ],
            root / "router.log",
        ) as router_process,
    ):
        _wait_for("listening on tls/", root / "router.log", router_process, 30.0)
        bench_args = [
            *HILGW,
            "run",
            "--controller",
            "external",
            "--bench-id",
            "b1",
            "--security",
            str(directory),
            "--zenoh-listen",
            f"tcp/127.0.0.1:{bench_port}",
            "--zenoh-connect",
            router,
            "--socketcand-port",
            "0",
            "--modbus-port",
            "-1",
            "--opcua-port",
            "-1",
            "--can-interface",
            "virtual",
            "--can-channel",
            f"hall-{os.getpid()}",
            "--start-speed-rpm",
            "6500",
            "--start-power-kw",
            "12000",
            "--catalog",
            "none",
            "--duration",
            "600",
        ]
        with _process(bench_args, root / "bench.log") as bench:
            hall = Hall(directory, router, f"tcp/localhost:{bench_port}")
            deadline = time.monotonic() + START_TIMEOUT_S
            while _health(hall) is None:
                assert bench.poll() is None, (root / "bench.log").read_text("utf-8", "replace")
                assert time.monotonic() < deadline, "the bench never answered through the router"
                time.sleep(0.5)
            yield hall
            assert bench.poll() is None, "the bench died during the tests"


def _session(hall: Hall, identity: str, direct: bool = False) -> Any:
    """A client session as ``identity``: through the router, or ``direct`` to the bench."""
    return open_session(
        tool_params([hall.bench if direct else hall.router], hall.directory, identity)
    )


def _health(hall: Hall, identity: str = "observer") -> dict[str, Any] | None:
    session = _session(hall, identity)
    try:
        for reply in session.get("hilgw/b1/meta/health", timeout=3.0):
            if reply.ok is not None:
                record: dict[str, Any] = json.loads(reply.ok.payload.to_string())
                return record
        return None
    finally:
        session.close()


def _accepted(hall: Hall) -> int:
    health = _health(hall)
    assert health is not None, "the bench does not answer meta/health"
    return int(health["endpoints"]["zenoh"]["counters"].get("accepted", 0))


def _frame(seq: int) -> str:
    """A well-formed controller frame without a heartbeat: the bench accepts (counts) it,
    but a burst of them does not arm the watchdog, which would trip the bench when the
    burst ends and spoil the closed loop the last test runs."""
    return json.dumps({"governor_mode": 3, "loading_mode": 1 + seq % 2})


def _send_commands(session: Any, key: str = "hilgw/b1/cmd") -> int:
    publisher = session.declare_publisher(key)
    sent = 0
    deadline = time.monotonic() + SEND_S
    while time.monotonic() < deadline:
        publisher.put(_frame(sent))
        sent += 1
        time.sleep(0.01)
    publisher.undeclare()
    return sent


def test_init_makes_every_role_and_completes_a_hall_without_reissuing(tmp_path: Path) -> None:
    first = _init(tmp_path, "b1")
    assert first.returncode == 0, first.stderr
    names = {p.name for p in tmp_path.iterdir()}
    for stem in ("ca", "router", "observer", "bench-b1", "controller-b1"):
        assert {f"{stem}.pem", f"{stem}-key.pem"} <= names
    for key in tmp_path.glob("*-key.pem"):
        assert key.stat().st_mode & 0o077 == 0, f"{key.name} is readable by others"
    # the snippet it prints is a profile section that profile check accepts
    snippet = first.stdout[first.stdout.index("# bench b1") :]
    profile = tmp_path / "b1.yaml"
    profile.write_text(f"extends: gpu12-hydrobrake\n{snippet}", "utf-8")
    checked = _hilgw("profile", "check", str(profile))
    assert checked.returncode == 0, checked.stderr
    assert "access_control" in snippet and "senders: [controller-b1]" in snippet
    router_pem = (tmp_path / "router.pem").read_bytes()
    again = _init(tmp_path, "b1", "b3")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "router.pem").read_bytes() == router_pem  # kept, not re-issued
    assert (tmp_path / "bench-b3.pem").is_file() and (tmp_path / "controller-b3.pem").is_file()
    assert "kept  router" in again.stdout and "made  bench-b3" in again.stdout


def test_a_run_without_the_halls_files_says_what_to_do(tmp_path: Path) -> None:
    done = _hilgw("run", "--security", str(tmp_path / "nowhere"), "--duration", "1")
    assert done.returncode == 2, done.stderr
    assert "hilgw security init" in done.stderr and "--security" in done.stderr


@pytest.mark.parametrize("who", ["no certificate", "another CA", "plain tcp"])
def test_a_client_outside_the_hall_gets_no_link(hall: Hall, tmp_path: Path, who: str) -> None:
    import zenoh

    port = hall.router.rsplit(":", 1)[1]
    tls: dict[str, Any] | None = None
    endpoint = f"tls/localhost:{port}"
    if who == "no certificate":
        tls = {"root_ca_certificate": str(hall.directory / "ca.pem")}
    elif who == "another CA":  # a certificate with the right name from the wrong CA
        rogue = tmp_path / "rogue"
        assert _init(rogue, "b1").returncode == 0
        tls = {
            "root_ca_certificate": str(hall.directory / "ca.pem"),
            "connect_certificate": str(rogue / "controller-b1.pem"),
            "connect_private_key": str(rogue / "controller-b1-key.pem"),
            "enable_mtls": True,
        }
    else:
        endpoint = f"tcp/127.0.0.1:{port}"
    params = ZenohParams(mode="client", listen=[], connect=[endpoint], tls=tls)
    with pytest.raises(zenoh.ZError):
        open_session(params).close()


def test_an_observer_watches_but_its_commands_never_reach_the_bench(hall: Hall) -> None:
    observer = _session(hall, "observer")
    try:
        statuses: list[str] = []
        subscriber = observer.declare_subscriber(
            "hilgw/b1/status", lambda s: statuses.append(s.payload.to_string())
        )
        replies = list(observer.get("hilgw/b1/meta/channels", timeout=3.0))
        assert replies and replies[0].ok is not None  # it may query
        before = _accepted(hall)
        sent = _send_commands(observer)
        time.sleep(0.5)
        after = _accepted(hall)
        subscriber.undeclare()
    finally:
        observer.close()
    assert sent > 100
    assert len(statuses) >= 10  # it may subscribe (10 Hz status)
    assert after == before, f"{after - before} of the observer's {sent} frames were accepted"


@pytest.mark.parametrize("direct", [False, True], ids=["via the router", "dialling the bench"])
@pytest.mark.parametrize("identity", ["controller-b2", "observer", "controller-b1"])
def test_only_the_benchs_own_controller_may_command_it(
    hall: Hall, identity: str, direct: bool
) -> None:
    """Frames reach the bench from its own controller only, whichever way they come."""
    intruder = _session(hall, identity, direct)
    try:
        before = _accepted(hall)
        sent = _send_commands(intruder)
        time.sleep(0.5)
        after = _accepted(hall)
    finally:
        intruder.close()
    assert sent > 100
    if identity == "controller-b1":
        assert after - before > sent // 2, f"{after - before} of {sent} frames accepted"
    else:
        assert after == before, f"{after - before} of {sent} frames accepted"


def test_a_bench_cannot_publish_under_another_benchs_keys(hall: Hall) -> None:
    observer = _session(hall, "observer")
    impostor = _session(hall, "bench-b2")
    try:
        heard: list[str] = []
        subscriber = observer.declare_subscriber(
            "hilgw/b1/status", lambda s: heard.append(s.payload.to_string())
        )
        time.sleep(0.5)
        for _ in range(20):
            impostor.put("hilgw/b1/status", json.dumps({"bench_state": "forged"}))
            time.sleep(0.02)
        time.sleep(0.5)
        subscriber.undeclare()
    finally:
        impostor.close()
        observer.close()
    assert heard, "the real bench's status did not arrive"
    assert not any("forged" in text for text in heard)


def test_the_benchs_controller_closes_the_loop_through_the_router(hall: Hall) -> None:
    before = _accepted(hall)
    controller = subprocess.Popen(
        [
            *HILGW,
            "controller",
            "--transport",
            "zenoh",
            "--zenoh-connect",
            hall.router,
            "--zenoh-root",
            "hilgw/b1",
            "--security",
            str(hall.directory),
            "--duration",
            "10",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # sampled while it drives: after it stops, the watchdog reacts to its silence
        deadline = time.monotonic() + 60.0
        health = _health(hall)
        while time.monotonic() < deadline and controller.poll() is None:
            health = _health(hall)
            assert health is not None
            if int(health["endpoints"]["zenoh"]["counters"].get("accepted", 0)) - before > 300:
                break
            time.sleep(0.5)
        _, err = controller.communicate(timeout=60)
    finally:
        if controller.poll() is None:
            controller.kill()
    assert controller.returncode == 0, err
    assert health is not None
    accepted = int(health["endpoints"]["zenoh"]["counters"].get("accepted", 0)) - before
    assert accepted > 300, accepted  # 100 Hz, less the controller's start
    status = health["status"]
    assert not status["waiting_for_controller"] and not status["watchdog_fired"], status
    assert 6400.0 < status["n_fr_rpm"] < 6600.0 and 11_500.0 < status["power_kw"] < 12_500.0


def test_an_observer_gets_no_answer_from_the_operator_queryable(hall: Hall) -> None:
    request = json.dumps({"operator": "mallory", "action": "trip_reset"})
    observer = _session(hall, "observer")
    try:
        replies = list(observer.get("hilgw/b1/op", payload=request, timeout=3.0))
    finally:
        observer.close()
    assert replies == [] or all(r.ok is None for r in replies)


def _get_json(url: str) -> Any:
    import urllib.request

    with urllib.request.urlopen(url, timeout=5) as answer:
        return json.loads(answer.read())


def _post_json(url: str, body: dict[str, Any]) -> tuple[int, str]:
    import urllib.error
    import urllib.request

    request = urllib.request.Request(
        url,
        data=json.dumps(body).encode(),
        headers={"Content-Type": "application/json", "Origin": url.split("/api/")[0]},
        method="POST",
    )
    try:
        with urllib.request.urlopen(request, timeout=15) as answer:
            return answer.status, answer.read().decode()
    except urllib.error.HTTPError as error:
        return error.code, error.read().decode()


@pytest.mark.parametrize("identity", ["observer", "controller-b1"])
def test_a_station_joins_the_hall_as_its_certificate_allows(
    hall: Hall, tmp_path: Path, identity: str
) -> None:
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    args = [*HILGW, "ui", "--connect", hall.router, "--listen", f"127.0.0.1:{port}"]
    args += ["--security", str(hall.directory), "--identity", identity]
    with _process(args, tmp_path / "ui.log") as station:
        deadline = time.monotonic() + 60.0
        benches: list[Any] = []
        while time.monotonic() < deadline and not benches:
            assert station.poll() is None, (tmp_path / "ui.log").read_text("utf-8", "replace")
            with contextlib.suppress(OSError, ValueError):
                benches = [b for b in _get_json(f"{base}/api/hall") if b["id"] == "b1"]
            time.sleep(0.5)
        assert benches, "the station never saw bench b1 through the secured router"
        read_only = _get_json(f"{base}/api/config")["read_only"]
        status, text = _post_json(
            f"{base}/api/benches/b1/op", {"operator": "alice", "action": "trip_reset"}
        )
    if identity == "observer":  # the hall lets it watch only: it offers no command
        assert read_only and status == 403, (status, text)
    else:  # the bench itself answers (accepted or refused with its reason)
        assert not read_only and status == 200, (status, text)
        assert "did not answer" not in text and "accepted" in json.loads(text), text


def test_watch_sees_the_hall_as_its_observer(hall: Hall) -> None:
    watched = _hilgw(
        *("watch", "hilgw/*/status", "--connect", hall.router),
        *("--security", str(hall.directory), "--duration", "3"),
        timeout_s=60.0,
    )
    assert watched.returncode == 0, watched.stderr
    assert "hilgw/b1/status" in watched.stdout and "tls/localhost" in watched.stderr


@pytest.mark.parametrize(
    ("zenoh", "field"),
    [
        ({"listen": ["tcp/0.0.0.0:7447"]}, "endpoints.zenoh.listen"),
        (
            {"listen": ["tls/10.231.0.1:7447"], "tls": {"root_ca_certificate": "ca.pem"}},
            "endpoints.zenoh.tls",
        ),
        (
            {"listen": ["tls/[::]:7447"], "tls": {"enable_mtls": True}},
            "endpoints.zenoh.access_control",
        ),
        ({"listen": ["tcp/127.0.0.1:7447", "tcp/[::1]:7448"]}, None),
        ({"mode": "client", "listen": ["tcp/0.0.0.0:7447"]}, None),
    ],
)
def test_profile_check_warns_about_a_zenoh_listener_open_without_authentication(
    tmp_path: Path, zenoh: dict[str, Any], field: str | None
) -> None:
    _check_warns(tmp_path, {"zenoh": zenoh}, field)


@pytest.mark.parametrize(
    ("opcua", "field"),
    [
        ({"host": "0.0.0.0"}, "endpoints.opcua.security.policies"),
        (
            {
                "host": "10.231.0.1",
                "writable_from_remote": True,
                "security": {
                    "policies": ["Basic256Sha256_SignAndEncrypt"],
                    "certificate": "{pki}/bench-b1.pem",
                    "private_key": "{pki}/bench-b1-key.pem",
                },
            },
            "endpoints.opcua.writable_from_remote",
        ),
        ({"host": "127.0.0.1", "writable_from_remote": True}, None),
    ],
)
def test_profile_check_warns_about_an_opcua_server_open_to_anonymous_clients(
    tmp_path: Path, opcua: dict[str, Any], field: str | None
) -> None:
    opcua = json.loads(json.dumps(opcua))  # its own copy: the parameter is shared
    security = opcua.get("security")
    if security is not None:  # the server's certificate: one of a hall's
        assert _init(tmp_path / "pki", "b1").returncode == 0
        for key in ("certificate", "private_key"):
            security[key] = security[key].format(pki=tmp_path / "pki")
    _check_warns(tmp_path, {"opcua": opcua}, field)


def _check_warns(tmp_path: Path, endpoints: dict[str, Any], field: str | None) -> None:
    """``profile check`` of the default bench with ``endpoints``: exit 0, and exactly one
    warning, at ``field`` (None: none)."""
    import yaml

    path = tmp_path / "hall.yaml"
    path.write_text(yaml.safe_dump({"extends": "gpu12-hydrobrake", "endpoints": endpoints}))
    done = _hilgw("profile", "check", str(path))
    assert done.returncode == 0, done.stderr
    warnings = [line for line in done.stderr.splitlines() if line.startswith("warning: ")]
    if field is None:
        assert warnings == []
    else:
        (warning,) = warnings  # located where the field is set (or, unset, in its base)
        assert f": {field}: " in warning, warning
