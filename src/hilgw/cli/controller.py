"""``hilgw controller``: the reference external controller, in its own process.

It reads the DBC (``--dbc FILE``, or the one exported from PROFILE) and talks python-can
on any interface, so it closes the loop exactly as a third party's controller would.
``--schedule "0:minimum,60:nominal"`` changes test modes at controller times.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hilgw.cli.common import add_profile_argument


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "controller", help="run the reference external controller (DBC + python-can only)"
    )
    add_profile_argument(parser)
    parser.add_argument("--dbc", type=Path, default=None, help="DBC file (default: exported)")
    parser.add_argument("--interface", default="socketcand")
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--host", default="127.0.0.1", help="socketcand server host")
    parser.add_argument("--port", type=int, default=29536, help="socketcand server port")
    parser.add_argument("--schedule", default="0:nominal", help='e.g. "0:minimum,60:nominal"')
    parser.add_argument("--duration", type=float, default=60.0, metavar="S")
    parser.add_argument("--period", type=float, default=0.01, metavar="S")
    parser.add_argument(
        "--lockstep-cycles",
        type=int,
        default=0,
        metavar="N",
        help="lockstep: grant N runtime cycles per period (0: real time)",
    )
    parser.add_argument(
        "--sync-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="lockstep: how long to wait for the bench per SYNC",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import can
    import cantools

    from hilgw.refcontroller.controller import ReferenceController, parse_schedule

    if args.dbc is not None:
        db = cantools.database.load_file(str(args.dbc))
    else:
        from hilgw.endpoints.can.dbc import dbc_text
        from hilgw.profile.artifacts import build_artifacts
        from hilgw.profile.loader import load_profile

        db = cantools.database.load_string(
            dbc_text(build_artifacts(load_profile(args.profile)).can), "dbc"
        )
    kwargs: dict[str, Any] = {}
    if args.interface == "socketcand":
        kwargs = {"host": args.host, "port": args.port, "tcp_tune": True}  # no Nagle delay
    bus = can.Bus(interface=args.interface, channel=args.channel, **kwargs)
    controller = ReferenceController(
        db,
        bus,
        parse_schedule(args.schedule),
        period_s=args.period,
        sync_timeout_s=args.sync_timeout,
        lockstep_cycles=args.lockstep_cycles,
    )
    try:
        controller.run(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        bus.shutdown()
    latest = controller.latest
    print(
        f"controller: {controller.frames_sent} frames sent; n_FR "
        f"{latest.get('n_fr_pickup_1_rpm', float('nan')):.0f} rpm, power "
        f"{latest.get('power_kw', float('nan')):.0f} kW",
        file=sys.stderr,
    )
    return 0
