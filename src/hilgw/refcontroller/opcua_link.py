"""The reference controller's OPC UA link: the server's address space and asyncua, only.

It finds the bench as a third party would: it browses ``Objects`` for the bench's
``SCP``, ``Discrete`` and ``Commands`` folders (so the node ids come from the server, not
from the profile), subscribes to the measured channels (publishing interval
``period_s``: every change arrives, nothing is polled) and writes each period's commands
in one Write request, which the gateway applies at one cycle boundary. The heartbeat is
one of those commands, like on the other fieldbuses.
"""

from __future__ import annotations

import threading
from typing import Any

#: the folders the measured channels and the commands are found in
MEASUREMENT_FOLDERS = ("SCP", "Discrete")
COMMAND_FOLDER = "Commands"


class OpcUaLink:
    """Measurements by subscription and commands by Write, through asyncua's sync client."""

    name = "opcua"

    def __init__(self, url: str, measured: tuple[str, ...], period_s: float = 0.01) -> None:
        from asyncua import ua
        from asyncua.sync import Client

        self._ua = ua
        self.client = Client(url, timeout=10.0)
        self.client.connect()
        self.latest: dict[str, float] = {}
        self.sent = 0
        self.errors = 0
        self._lock = threading.Lock()
        self._incoming: dict[str, float] = {}
        folders = self._bench_folders()
        if COMMAND_FOLDER not in folders:
            self.client.disconnect()
            raise ConnectionError(f"no bench with a {COMMAND_FOLDER} folder at {url}")
        measured_nodes: dict[Any, str] = {}
        for folder in MEASUREMENT_FOLDERS:
            for node in folders[folder].get_children() if folder in folders else []:
                name = node.read_browse_name().Name
                if name in measured:
                    measured_nodes[node] = name
        self.commands: dict[str, Any] = {}
        for node in folders[COMMAND_FOLDER].get_children():
            if node.read_node_class() == ua.NodeClass.Variable:
                self.commands[node.read_browse_name().Name] = node
        self.carries = frozenset(self.commands)
        self._types = {
            name: node.read_data_type_as_variant_type() for name, node in self.commands.items()
        }
        by_id = {node.nodeid: name for node, name in measured_nodes.items()}
        link = self

        class Handler:
            def datachange_notification(self, node: Any, value: Any, data: Any) -> None:
                name = by_id.get(node.nodeid)
                if name is not None and isinstance(value, bool | int | float):
                    with link._lock:
                        link._incoming[name] = float(value)

        self.subscription = self.client.create_subscription(max(period_s, 0.01) * 1000.0, Handler())
        if measured_nodes:
            self.subscription.subscribe_data_change(list(measured_nodes))

    def _bench_folders(self) -> dict[str, Any]:
        """The folders under the first object of Objects that has a Commands folder."""
        for bench in self.client.nodes.objects.get_children():
            folders = {child.read_browse_name().Name: child for child in bench.get_children()}
            if COMMAND_FOLDER in folders:
                return folders
        return {}

    def receive(self, timeout_s: float = 0.0) -> dict[str, float]:
        with self._lock:
            self.latest.update(self._incoming)
            self._incoming.clear()
        return self.latest

    def send(self, values: dict[str, float]) -> None:
        """All of this period's commands in one Write request (applied together)."""
        ua = self._ua
        nodes: list[Any] = []
        variants: list[Any] = []
        for name, value in values.items():
            node = self.commands.get(name)
            if node is None:
                continue
            vtype = self._types[name]
            if vtype == ua.VariantType.Boolean:
                typed: Any = value >= 0.5
            elif vtype in (ua.VariantType.Double, ua.VariantType.Float):
                typed = float(value)
            else:
                typed = round(value)
            nodes.append(node)
            variants.append(ua.DataValue(ua.Variant(typed, vtype)))
        if not nodes:
            return
        try:
            self.client.write_values(nodes, variants)
        except Exception:  # a refused value (BadOutOfRange ...) raises: counted, not fatal
            self.errors += 1
        self.sent += 1

    def close(self) -> None:
        try:
            self.subscription.delete()
        finally:
            self.client.disconnect()
