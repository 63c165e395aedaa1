"""``hilgw controller``: the reference external controller, in its own process.

It knows the bench only through what the gateway publishes, as a third party's
controller would: over CAN the DBC (``--dbc FILE``, or the one exported from PROFILE) and
python-can on any interface; over Modbus the register map (``--register-map FILE``, or
the one exported from PROFILE) and pymodbus; over Zenoh the ``meta/channels`` queryable
and zenoh-python. ``--transport modbus,can`` uses both, each command on the first that
carries it. ``--schedule "0:minimum,60:nominal"`` changes test
modes at controller times.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, Literal

from hilgw.argtypes import integer, port
from hilgw.cli.common import (
    add_identity_argument,
    add_profile_argument,
    add_security_argument,
    positive,
)
from hilgw.limits import MAX_RUN_S

TRANSPORTS = ("can", "modbus", "zenoh", "opcua")


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "controller", help="run the reference external controller (DBC / register map only)"
    )
    add_profile_argument(parser)
    parser.add_argument(
        "--transport",
        default="can",
        help="can, modbus, zenoh, opcua, or several in order of preference (e.g. modbus,can)",
    )
    parser.add_argument("--dbc", type=Path, default=None, help="DBC file (default: exported)")
    parser.add_argument("--interface", default="socketcand")
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--host", default="127.0.0.1", help="socketcand server host")
    parser.add_argument("--port", type=port(), default=29536, help="socketcand server port")
    parser.add_argument(
        "--register-map",
        type=Path,
        default=None,
        help="Modbus register map CSV (default: exported)",
    )
    parser.add_argument("--modbus-host", default="127.0.0.1")
    parser.add_argument("--modbus-port", type=port(), default=5020)
    parser.add_argument(
        "--device-id",
        type=integer(0, 255),
        default=None,
        help="Modbus unit id (default: the profile's)",
    )
    parser.add_argument("--zenoh-connect", default="tcp/127.0.0.1:7447", metavar="ENDPOINT")
    parser.add_argument(
        "--zenoh-root",
        default=None,
        help="the bench's key prefix, e.g. hilgw/gpu12-hb (default: from PROFILE)",
    )
    parser.add_argument(
        "--opcua-url", default="opc.tcp://127.0.0.1:4840", help="the OPC UA server's endpoint"
    )
    parser.add_argument("--schedule", default="0:nominal", help='e.g. "0:minimum,60:nominal"')
    parser.add_argument("--duration", type=positive(MAX_RUN_S), default=60.0, metavar="S")
    parser.add_argument("--period", type=positive(60.0), default=0.01, metavar="S")
    parser.add_argument(
        "--lockstep-cycles",
        type=integer(0, 65535),
        default=0,
        metavar="N",
        help="lockstep: grant N runtime cycles per period (0: real time; needs CAN)",
    )
    parser.add_argument(
        "--sync-timeout",
        type=positive(3600.0),
        default=5.0,
        metavar="S",
        help="lockstep: how long to wait for the bench per SYNC",
    )
    add_security_argument(parser, "commanding the bench over Zenoh as its controller")
    add_identity_argument(parser, "controller-<bench id>")
    parser.set_defaults(run=run)


def _can_link(args: argparse.Namespace) -> Any:
    import can
    import cantools

    from hilgw.refcontroller.can_link import CanLink
    from hilgw.refcontroller.controller import MEASURED

    if args.dbc is not None:
        from hilgw.files import MAX_CONFIG_BYTES, read_text_file

        text = read_text_file(args.dbc, "DBC", MAX_CONFIG_BYTES, fallback="cp1252")
        try:
            db = cantools.database.load_string(text, "dbc")
        except Exception as exc:  # cantools raises its own parse errors, not one base class
            from hilgw.errors import ConfigError

            raise ConfigError(f"not a DBC file: {exc}", source=str(args.dbc)) from exc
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
    return CanLink(db, can.Bus(interface=args.interface, channel=args.channel, **kwargs), MEASURED)


def _modbus_link(args: argparse.Namespace) -> Any:
    from pymodbus.client import ModbusTcpClient

    from hilgw.refcontroller.controller import MEASURED
    from hilgw.refcontroller.modbus_link import ModbusLink, read_register_map

    device_id = args.device_id
    if args.register_map is not None:
        from hilgw.files import MAX_CONFIG_BYTES, read_text_file

        text = read_text_file(args.register_map, "register map", MAX_CONFIG_BYTES)
    else:
        from hilgw.endpoints.modbus.register_map import register_map_csv
        from hilgw.profile.artifacts import build_artifacts
        from hilgw.profile.loader import load_profile

        register_map = build_artifacts(load_profile(args.profile)).modbus
        text = register_map_csv(register_map)
        device_id = register_map.params.device_id if device_id is None else device_id
    try:
        rows = read_register_map(text)
    except (KeyError, ValueError) as exc:
        from hilgw.errors import ConfigError

        source = str(args.register_map or "<exported register map>")
        raise ConfigError(f"not a register map CSV: {exc!r}", source=source) from exc
    client: Any = ModbusTcpClient(args.modbus_host, port=args.modbus_port, timeout=2.0, retries=1)
    if not client.connect():
        raise SystemExit(
            f"hilgw controller: no Modbus server at {args.modbus_host}:{args.modbus_port}"
        )
    return ModbusLink(rows, client, MEASURED, 1 if device_id is None else device_id)


def _zenoh_link(args: argparse.Namespace) -> Any:
    from hilgw.endpoints.zenoh.session import open_session
    from hilgw.refcontroller.controller import MEASURED
    from hilgw.refcontroller.zenoh_link import ZenohLink
    from hilgw.security.zenoh_access import tool_params

    root = args.zenoh_root
    if root is None:
        from hilgw.endpoints.zenoh.keys import bench_root
        from hilgw.profile.loader import load_profile

        profile = load_profile(args.profile)
        root = bench_root(profile.endpoints.zenoh, profile.bench.id)
    bench = root.rsplit("/", 1)[-1]
    identity = args.identity or f"controller-{bench}"
    # secured: a client, as every tool of a hall (Zenoh's access control passed a peer's
    # queries on to no queryable: meta/channels went unanswered)
    mode: Literal["client", "peer"] = "client" if args.security else "peer"
    session = open_session(tool_params([args.zenoh_connect], args.security, identity, mode))
    return ZenohLink(session, root, MEASURED)


def _opcua_link(args: argparse.Namespace) -> Any:
    from hilgw.refcontroller.controller import MEASURED
    from hilgw.refcontroller.opcua_link import OpcUaLink

    return OpcUaLink(args.opcua_url, MEASURED, args.period)


LINKS = {"can": _can_link, "modbus": _modbus_link, "zenoh": _zenoh_link, "opcua": _opcua_link}


def run(args: argparse.Namespace) -> int:
    from hilgw.refcontroller.controller import ReferenceController, parse_schedule

    transports = [t.strip() for t in args.transport.split(",") if t.strip()]
    unknown = [t for t in transports if t not in TRANSPORTS]
    if unknown or not transports:
        print(
            f"hilgw controller: --transport {args.transport}: use can, modbus, zenoh and/or opcua",
            file=sys.stderr,
        )
        return 2
    try:
        schedule = parse_schedule(args.schedule)
    except ValueError as exc:
        print(f"hilgw controller: --schedule {args.schedule}: {exc}", file=sys.stderr)
        return 2
    if not all(math.isfinite(entry.at_s) and entry.at_s >= 0.0 for entry in schedule):
        print(
            f"hilgw controller: --schedule {args.schedule}: times must be finite and >= 0 s",
            file=sys.stderr,
        )
        return 2
    links = [LINKS[t](args) for t in transports]
    try:
        controller = ReferenceController(
            links,
            schedule,
            period_s=args.period,
            sync_timeout_s=args.sync_timeout,
            lockstep_cycles=args.lockstep_cycles,
        )
    except ValueError as exc:
        for link in links:
            link.close()
        print(f"hilgw controller: {exc}", file=sys.stderr)
        return 2
    try:
        controller.run(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        controller.close()
    latest = controller.latest
    sent = ", ".join(f"{link.name} {link.sent}" for link in links)
    print(
        f"controller: {controller.periods_commanded} periods commanded ({sent} sent); n_FR "
        f"{latest.get('n_fr_pickup_1_rpm', float('nan')):.0f} rpm, power "
        f"{latest.get('power_kw', float('nan')):.0f} kW",
        file=sys.stderr,
    )
    return 0
