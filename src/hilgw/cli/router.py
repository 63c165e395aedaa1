"""``hilgw router``: a Zenoh router for a test hall of benches, in its own process.

Gateways (``endpoints.zenoh.mode: client`` or ``peer`` with ``connect`` to it) and
subscribers on other machines meet here; it is a plain router-mode Zenoh session, for
sites without ``zenohd``. Loopback and scouting off unless told otherwise.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any

from hilgw.cli.common import add_security_argument


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "router", help="run a Zenoh router (benches and subscribers meet here)"
    )
    parser.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="listen endpoint, repeatable (default tcp/127.0.0.1:7447)",
    )
    parser.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT", help="other routers"
    )
    add_security_argument(parser, "the router's certificate, access control by name")
    parser.add_argument("--prefix", default="hilgw", help="the benches' Zenoh key prefix")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hilgw.endpoints.zenoh.params import ZenohParams
    from hilgw.endpoints.zenoh.session import open_session

    params = ZenohParams(
        mode="router",
        prefix=args.prefix,
        listen=args.listen or ["tcp/127.0.0.1:7447"],
        connect=args.connect,
    )
    if args.security is not None:
        from hilgw.security.zenoh_access import Hall, secure_router

        hall = Hall.open(args.security)
        params = secure_router(params, hall)
        benches = ", ".join(hall.benches()) or "none yet"
        print(f"hilgw router: mutual TLS, access control for benches {benches}", flush=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session(params)
    print(f"hilgw router: {session.zid()} listening on {', '.join(params.listen)}", flush=True)
    try:
        stop.wait()
    finally:
        session.close()
    print("hilgw router: stopped", file=sys.stderr)
    return 0
