"""``hilgw ui``: the operator station, a web application over the benches' Zenoh keys.

A separate process and a Zenoh client (scouting off, as everywhere): it never runs on a
gateway's cycle thread, may run on another machine, and behind a router shows every bench
of a test hall. Ctrl-C or SIGTERM stop it. See :mod:`hilgw.ui.server`.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path
from typing import Any

from hilgw.argtypes import integer, port
from hilgw.cli.common import add_identity_argument, add_security_argument

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
DEFAULT_LISTEN = "127.0.0.1:8050"


def _listen(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:8050`` for IPv6)."""
    host, sep, number = text.rpartition(":")
    if not sep or not host:
        raise argparse.ArgumentTypeError(f"'{text}' is not HOST:PORT")
    return host.strip("[]"), port(0)(number)


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "ui", help="serve the web operator station for the benches seen over Zenoh"
    )
    parser.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"gateway or router endpoint, repeatable (default {DEFAULT_CONNECT})",
    )
    parser.add_argument(
        "--listen",
        type=_listen,
        default=_listen(DEFAULT_LISTEN),
        metavar="HOST:PORT",
        help=f"address to serve on (default {DEFAULT_LISTEN}; another address needs --token)",
    )
    parser.add_argument(
        "--read-only", action="store_true", help="show everything, offer and accept no command"
    )
    parser.add_argument(
        "--token",
        default=os.environ.get("HILGW_UI_TOKEN"),
        help="access token (default: $HILGW_UI_TOKEN); open /?token=... once per browser",
    )
    parser.add_argument("--prefix", default="hilgw", help="the benches' Zenoh key prefix")
    parser.add_argument(
        "--results",
        action="append",
        type=Path,
        default=[],
        metavar="DIR",
        help="run folders (written by --out) or folders of them, for the protocol pages",
    )
    parser.add_argument(
        "--nice",
        type=integer(0, 19),
        default=0,
        metavar="N",
        help="lower the station's CPU priority by N (hilgw run --ui uses 10: on the bench's "
        "own machine the 1 kHz cycle comes first)",
    )
    parser.add_argument("--tls-cert", type=Path, default=None, metavar="PEM")
    parser.add_argument("--tls-key", type=Path, default=None, metavar="PEM")
    add_security_argument(
        parser,
        "joining the hall as --identity (observer: read-only, its commands would be refused)",
    )
    add_identity_argument(parser, "observer")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import asyncio
    import logging
    import ssl

    from hilgw.endpoints.zenoh.session import open_session
    from hilgw.errors import ConfigError
    from hilgw.security.zenoh_access import tool_params
    from hilgw.ui.hall import Hall
    from hilgw.ui.security import check_listen
    from hilgw.ui.server import UiSettings, serve

    host, listen_port = args.listen
    check_listen(host, args.token)
    context = None
    if (args.tls_cert is None) != (args.tls_key is None):
        raise ConfigError("give both --tls-cert and --tls-key, or neither", field="--tls-cert")
    if args.tls_cert is not None:
        context = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
        try:
            context.load_cert_chain(args.tls_cert, args.tls_key)
        except (OSError, ssl.SSLError) as exc:
            raise ConfigError(
                f"cannot load the TLS certificate: {exc}", field="--tls-cert"
            ) from exc
    for folder in args.results:
        if not folder.is_dir():
            raise ConfigError(f"'{folder}' is not a folder", field="--results")
    if args.nice:
        os.nice(args.nice)
    logging.basicConfig(level=logging.INFO, format="hilgw ui: %(message)s")
    connect = args.connect or [DEFAULT_CONNECT]
    identity = args.identity or "observer"
    zenoh_params = tool_params(connect, args.security, identity)
    # the hall lets an observer watch only: offering commands it would refuse misleads
    read_only = args.read_only or (args.security is not None and identity == "observer")
    settings = UiSettings(
        host=host,
        port=listen_port,
        read_only=read_only,
        token=args.token,
        results=tuple(args.results),
        scheme="https" if context else "http",
    )
    hall = Hall(lambda: open_session(zenoh_params), prefix=args.prefix)
    hall.start()

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        shown = f"[{host}]" if ":" in host else host
        print(
            f"hilgw ui: serving {settings.scheme}://{shown}:{listen_port}/ "
            f"({'read-only' if read_only else 'commands enabled'})",
            flush=True,
        )
        await serve(hall, settings, stop, ssl=context)

    try:
        asyncio.run(main())
    except OSError as exc:  # the address is in use
        print(f"hilgw ui: error: cannot listen on {host}:{listen_port}: {exc}", file=sys.stderr)
        return 2
    finally:
        hall.close()
    return 0
