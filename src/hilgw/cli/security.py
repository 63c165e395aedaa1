"""``hilgw security init DIR``: the certificates of a test hall, and how to use them.

Makes (or completes) the hall's PKI (:mod:`hilgw.security.pki`) and prints which file is
whose and the profile snippet that puts a bench behind mutual TLS and access control
(what ``hilgw run --security DIR`` does without editing the profile).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hilgw.cli.common import bench_id


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "security", help="make the certificates of a secured test hall"
    )
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    init = actions.add_parser(
        "init", help="make a CA and certificates for router, benches, controllers, observer"
    )
    init.add_argument("directory", type=Path, metavar="DIR")
    init.add_argument(
        "--bench",
        action="append",
        type=bench_id,
        default=[],
        metavar="ID",
        help="a bench of the hall (repeatable): bench-ID and controller-ID certificates",
    )
    init.add_argument(
        "--san",
        action="append",
        default=None,
        metavar="NAME",
        help="a host name or address the router and benches are reached by (repeatable; "
        "default localhost and 127.0.0.1)",
    )
    init.add_argument("--days", type=int, default=None, metavar="N", help="leaf validity")
    init.add_argument(
        "--force", action="store_true", help="re-issue existing certificates (same CA)"
    )
    init.add_argument("--prefix", default="hilgw", help="the benches' Zenoh key prefix")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hilgw.security.pki import DEFAULT_DAYS, DEFAULT_SANS, init_hall

    issued = init_hall(
        args.directory,
        args.bench,
        sans=args.san or DEFAULT_SANS,
        days=DEFAULT_DAYS if args.days is None else args.days,
        force=args.force,
    )
    for item in issued:
        state = "made" if item.new else "kept"
        print(f"{state:5} {item.identity.name:24} {item.certificate}  {item.key}")
    print(
        f"\nThe CA's key {args.directory / 'ca-key.pem'} signs every certificate of the "
        "hall: keep it off the benches once they are made.",
        file=sys.stderr,
    )
    benches = [i.identity.bench for i in issued if i.identity.role == "bench"]
    if benches:
        print(snippet(args.directory, benches[0], args.prefix))
    return 0


def snippet(directory: Path, bench: str, prefix: str) -> str:
    """The profile YAML that makes ``bench`` a secured node of the hall in ``directory``:
    the same settings ``hilgw run --security DIR`` applies."""
    import yaml

    from hilgw.endpoints.zenoh.params import ZenohParams
    from hilgw.security.roles import bench_identity, controller_identity
    from hilgw.security.zenoh_access import Hall, secure_bench

    hall = Hall.open(directory.resolve())
    params = secure_bench(ZenohParams(prefix=prefix, connect=["tcp/localhost:7447"]), hall, bench)
    zenoh = params.model_dump(include={"listen", "connect", "tls", "access_control"})
    cert, key = hall.credentials(bench_identity(bench))
    # socketcand behind the same certificates: the bench's controller sends, the rest watch
    socketcand = {
        "tls": {
            "certificate": str(cert),
            "private_key": str(key),
            "ca": str(hall.ca),
            "senders": [controller_identity(bench).name],
        }
    }
    endpoints = {"zenoh": zenoh, "can": {"socketcand": socketcand}}
    body = yaml.safe_dump(
        {"endpoints": endpoints}, sort_keys=False, width=100, default_flow_style=None
    )
    return (
        f"# bench {bench} behind the hall's router, mutual TLS and access control "
        f"(Zenoh: or hilgw run --bench-id {bench} --security {directory}); socketcand "
        f"behind TLS (python-can reaches it through a client-side stunnel)\n{body}"
    )
