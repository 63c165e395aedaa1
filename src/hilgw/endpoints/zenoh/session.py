"""A Zenoh session from the profile's settings (the only place that imports zenoh).

Listen and connect endpoints, mode and scouting come from :class:`ZenohParams`; scouting
is off unless the profile turns it on, and the defaults listen on loopback only.
"""

from __future__ import annotations

import json
from typing import Any

from hilgw.endpoints.zenoh.params import ZenohParams


def session_config(params: ZenohParams) -> Any:
    """The ``zenoh.Config`` for these settings."""
    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(params.mode))
    if params.mode != "client":
        config.insert_json5("listen/endpoints", json.dumps(params.listen))
    config.insert_json5("connect/endpoints", json.dumps(params.connect))
    config.insert_json5("scouting/multicast/enabled", json.dumps(params.multicast_scouting))
    config.insert_json5("scouting/gossip/enabled", json.dumps(params.gossip_scouting))
    if params.tls is not None:
        config.insert_json5("transport/link/tls", json.dumps(params.tls))
    if params.access_control is not None:
        config.insert_json5("access_control", json.dumps(params.access_control))
    for key, value in params.config.items():
        config.insert_json5(key, json.dumps(value))
    return config


def open_session(params: ZenohParams) -> Any:
    """An open ``zenoh.Session``."""
    import zenoh

    return zenoh.open(session_config(params))


def client_session(connect: list[str]) -> Any:
    """A client session to ``connect`` with scouting off and no listener (tools, tests)."""
    return open_session(ZenohParams(mode="client", listen=[], connect=connect))
