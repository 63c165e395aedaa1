"""``hilgw steady``: the static mode; print the steady state of an operating point as JSON."""

from __future__ import annotations

import argparse
import json
from typing import Any

from hilgw.cli.common import add_ambient_argument, add_profile_argument, number, positive
from hilgw.limits import MAX_ANGLE_DEG, MAX_POWER_KW, MAX_SPEED_RPM


def add_parser(subparsers: Any) -> None:
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "steady", help="solve the steady state for a speed and a power (or A_DIZ)"
    )
    add_profile_argument(parser)
    parser.add_argument(
        "--speed-rpm",
        type=positive(MAX_SPEED_RPM),
        default=None,
        metavar="N",
        help="free-turbine speed (may be left out for a field unit, eq. 8)",
    )
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--power-kw", type=number(0.0, MAX_POWER_KW), metavar="P", help="engine power"
    )
    what.add_argument(
        "--a-diz-deg", type=number(0.0, MAX_ANGLE_DEG), metavar="A", help="gas-regulator angle"
    )
    add_ambient_argument(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hilgw.plant.ambient import Ambient
    from hilgw.runtime.bench import Bench
    from hilgw.validation import check_profile

    profile = check_profile(args.profile, "steady")  # the pass ``profile check`` runs
    ambient = None
    if args.ambient_c is not None:
        ambient = Ambient(args.ambient_c, profile.ambient.pressure_kpa)
    bench = Bench(profile, ambient=ambient)
    state = bench.set_steady(
        speed_rpm=args.speed_rpm, power_kw=args.power_kw, a_diz_deg=args.a_diz_deg
    )
    print(json.dumps({key: round(value, 6) for key, value in state.items()}, indent=2))
    return 0
