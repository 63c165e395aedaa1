"""Zenoh key expressions, generated from the channel registry (pure: no session).

``<prefix>/<bench>/scp/<channel>`` for SCP analog and discrete channels,
``<prefix>/<bench>/rcp/<channel>`` for RCP blocks, ``<prefix>/<bench>/cmd/<command>`` for
commands, plus ``status``, ``events``, the ``op`` queryable (operator requests) and the
``meta/...`` queryables. A channel may give
its own key; every key is checked against Zenoh's key-expression rules.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from hilgw.channels.registry import ChannelRegistry, ChannelSpec
from hilgw.endpoints.zenoh.params import ZenohParams

GROUP_SEGMENT = {"scp": "scp", "discrete": "scp", "rcp": "rcp", "command": "cmd"}
CHUNK = re.compile(r"^[^*$?#/]+$")
FIXED_KEYS = (
    "status",
    "events",
    "op",
    "meta/channels",
    "meta/profile",
    "meta/health",
    "meta/audit",
    "latest/**",
)


def key_problem(key: str) -> str | None:
    """Why ``key`` is not a valid concrete Zenoh key (None when it is)."""
    if not key:
        return "empty key"
    if key.startswith("/") or key.endswith("/"):
        return f"'{key}' starts or ends with '/'"
    for chunk in key.split("/"):
        if not chunk:
            return f"'{key}' has an empty chunk ('//')"
        if not CHUNK.match(chunk):
            return f"'{key}' has a wildcard or reserved character (* $ ? #) in '{chunk}'"
    return None


@dataclass(frozen=True, slots=True)
class KeyEntry:
    channel: ChannelSpec | None
    key: str
    kind: str  # publication, subscription or queryable


def bench_root(params: ZenohParams, bench_id: str) -> str:
    return f"{params.prefix}/{bench_id}"


def build_keys(
    registry: ChannelRegistry, params: ZenohParams, bench_id: str
) -> tuple[list[KeyEntry], list[tuple[str, str]]]:
    """Every key, and the problems found (invalid or duplicate keys)."""
    root = bench_root(params, bench_id)
    entries: list[KeyEntry] = []
    problems: list[tuple[str, str]] = []
    for spec in registry.on("zenoh"):
        key = spec.zenoh_key or f"{root}/{GROUP_SEGMENT[spec.group]}/{spec.name}"
        kind = "subscription" if spec.group == "command" else "publication"
        entries.append(KeyEntry(spec, key, kind))
    entries.append(KeyEntry(None, f"{root}/scp/snapshot", "publication"))
    entries.append(KeyEntry(None, f"{root}/scp/overview", "publication"))
    for fixed in FIXED_KEYS:
        kind = "publication" if fixed in ("status", "events") else "queryable"
        entries.append(KeyEntry(None, f"{root}/{fixed}", kind))
    seen: dict[str, str] = {}
    for entry in entries:
        field = entry.channel.field + ".zenoh" if entry.channel else "endpoints.zenoh.prefix"
        problem = key_problem(entry.key.removesuffix("/**"))
        if problem:
            problems.append((field, problem))
        if entry.key in seen:
            problems.append((field, f"key '{entry.key}' is used twice (also {seen[entry.key]})"))
        seen.setdefault(entry.key, entry.channel.name if entry.channel else entry.key)
    return entries, problems
