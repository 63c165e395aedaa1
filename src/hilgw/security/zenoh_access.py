"""Zenoh settings of a secured hall: mutual TLS on every link, access control by name.

:func:`secure` turns a node's :class:`ZenohParams` into the secured ones: every ``tcp/``
endpoint becomes ``tls/`` (same address), the node presents its certificate and checks
the other end's against the hall's CA (``enable_mtls``), and the node's access control
(:func:`router_rules`, :func:`bench_rules`) says who may do what, by common name.

Where the rules act: Zenoh applies access control on the node that has it, to messages
crossing each of its links, by the certificate of the link's other end. So a hall's
router is where a controller's or an observer's messages are judged; the bench judges
again what reaches it directly (a peer dialling the bench) or from the router. A message
Zenoh refuses is dropped inside Zenoh: the application never sees it, so a refused put is
not counted by the bench (Zenoh logs it at the router, at debug level:
``RUST_LOG=zenoh::net::routing::interceptor::access_control=debug``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from hilgw.endpoints.zenoh.params import ZenohParams
from hilgw.errors import ConfigError
from hilgw.security.pki import CA_FILE, certificate_path, common_name, key_path
from hilgw.security.roles import ROUTER, Identity, parse_identity

#: every message kind Zenoh's access control knows (zenoh 1.x)
ALL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
)
#: what watching takes: subscribing, and querying the meta and latest-value queryables
WATCH_IN = ("declare_subscriber", "declare_liveliness_subscriber", "liveliness_query")
#: what a watcher is sent: the publications and the answers to its queries
WATCH_OUT = ("put", "delete", "reply", "liveliness_token", "declare_queryable")
BOTH = ["ingress", "egress"]
#: bench keys an observer may query (never ``op``: operator requests are commands)
QUERYABLE_TO_WATCHERS = ("meta/**", "latest/**")


@dataclass(frozen=True, slots=True)
class Hall:
    """A hall's PKI folder as a node of it uses it."""

    directory: Path

    @classmethod
    def open(cls, directory: Path) -> Hall:
        if not (directory / CA_FILE).is_file():
            raise ConfigError(
                f"no {CA_FILE} here: make the hall's certificates with "
                f"'hilgw security init {directory}'",
                source=str(directory),
                field="--security",
            )
        return cls(directory)

    @property
    def ca(self) -> Path:
        return self.directory / CA_FILE

    def credentials(self, identity: Identity) -> tuple[Path, Path]:
        """The certificate and key of ``identity``; ConfigError naming the fix if absent,
        or if the certificate was issued to another name (a renamed file)."""
        cert, key = (
            certificate_path(self.directory, identity.name),
            key_path(self.directory, identity.name),
        )
        for path in (cert, key):
            if not path.is_file():
                hint = f" --bench {identity.bench}" if identity.bench else ""
                raise ConfigError(
                    f"no {path.name}: add it with 'hilgw security init {self.directory}{hint}'",
                    source=str(self.directory),
                    field="--security",
                )
        found = common_name(cert)
        if found != identity.name:
            raise ConfigError(
                f"{cert.name} was issued to '{found}', not '{identity.name}'", source=str(cert)
            )
        return cert, key

    def benches(self) -> list[str]:
        """The bench ids the hall has certificates for (the router grants by them)."""
        found = []
        for path in sorted(self.directory.glob("bench-*.pem")):
            if path.name.endswith("-key.pem"):
                continue
            try:
                found.append(parse_identity(path.stem).bench)
            except ConfigError:
                continue  # not one of ours
        return found

    def tls(self, identity: Identity) -> dict[str, Any]:
        """Zenoh's ``transport/link/tls``: present ``identity``'s certificate on every
        link, both ways, and accept only the hall CA's, checking the dialled name."""
        cert, key = self.credentials(identity)
        return {
            "root_ca_certificate": str(self.ca),
            "listen_certificate": str(cert),
            "listen_private_key": str(key),
            "connect_certificate": str(cert),
            "connect_private_key": str(key),
            "enable_mtls": True,
            "verify_name_on_connect": True,
        }


def tls_endpoints(endpoints: Sequence[str], field: str) -> list[str]:
    """``tcp/`` endpoints as ``tls/`` ones; other protocols are refused (UDP has no TLS
    in Zenoh, and a secured hall has no plain link)."""
    out = []
    for endpoint in endpoints:
        protocol, sep, address = endpoint.partition("/")
        if not sep or protocol not in ("tcp", "tls"):
            raise ConfigError(
                f"'{endpoint}': a secured hall speaks tls/ (or tcp/, made tls/) only",
                field=field,
            )
        out.append(f"tls/{address}")
    return out


def secure(
    params: ZenohParams, hall: Hall, identity: Identity, acl: dict[str, Any] | None = None
) -> ZenohParams:
    """``params`` of a node that is ``identity`` in ``hall``, with access control ``acl``
    (None for a tool's session: it listens to nobody, so what it sends and receives is
    judged by the router or the bench it dials)."""
    return params.model_copy(
        update={
            "listen": tls_endpoints(params.listen, "endpoints.zenoh.listen"),
            "connect": tls_endpoints(params.connect, "endpoints.zenoh.connect"),
            "tls": hall.tls(identity),
            "access_control": acl,
        }
    )


def _rule(
    rule_id: str, messages: Sequence[str], flows: list[str], keys: list[str]
) -> dict[str, Any]:
    return {
        "id": rule_id,
        "messages": list(messages),
        "flows": flows,
        "permission": "allow",
        "key_exprs": keys,
    }


def _under(root: str) -> list[str]:
    """Key expressions for ``root`` and everything below it."""
    return [root, f"{root}/**"]


def _acl(
    rules: list[dict[str, Any]], grants: list[tuple[str, list[str], list[str]]]
) -> dict[str, Any]:
    """Zenoh's ``access_control``: deny by default; ``grants`` are (subject id, common
    names, rule ids)."""
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": sid, "cert_common_names": names} for sid, names, _ in grants],
        "policies": [
            {"id": f"{sid}-policy", "rules": ids, "subjects": [sid]} for sid, _, ids in grants
        ],
    }


def _watch_rules(prefix: str) -> list[dict[str, Any]]:
    return [
        _rule("watch-in", WATCH_IN, ["ingress"], [f"{prefix}/**"]),
        _rule(
            "watch-query",
            ["query"],
            ["ingress"],
            [f"{prefix}/*/{k}" for k in QUERYABLE_TO_WATCHERS],
        ),
        _rule("watch-out", WATCH_OUT, ["egress"], [f"{prefix}/**"]),
    ]


def _interest_rules(prefix: str, flow: str) -> list[dict[str, Any]]:
    """What a bench must hear of the hall's watchers (``flow``: egress at the router,
    ingress at the bench): their subscriptions and queries as they were declared, with
    wildcards. A rule on the bench's root alone does not admit ``hilgw/*/status`` (wider
    than it), the bench never learnt of the subscriber, and its publishers, which send
    only where a subscriber was declared, sent nothing to the operator station."""
    return [
        _rule(f"interest-{flow}", WATCH_IN, [flow], [f"{prefix}/**"]),
        _rule(
            f"interest-query-{flow}",
            ["query"],
            [flow],
            [f"{prefix}/*/{k}" for k in QUERYABLE_TO_WATCHERS],
        ),
    ]


def _command_rules(prefix: str, bench: str) -> list[dict[str, Any]]:
    root = f"{prefix}/{bench}"
    return [
        # the controller's frame is one JSON object on <root>/cmd, which a rule on cmd/**
        # does not admit (access control's ** matches one chunk or more, not zero)
        _rule(f"command-{bench}", ["put", "delete"], ["ingress"], _under(f"{root}/cmd")),
        # a declared publisher sends only where it has heard of a subscriber: without the
        # bench's subscription passed on, the controller's frames never left its process
        _rule(f"command-{bench}-routes", ["declare_subscriber"], ["egress"], _under(f"{root}/cmd")),
        _rule(f"operate-{bench}", ["query"], ["ingress"], [f"{root}/op"]),
    ]


def router_rules(prefix: str, benches: Sequence[str]) -> dict[str, Any]:
    """The router's access control: each bench publishes and answers under its own root
    only (a bench cannot pose as another), each bench's controller commands that bench
    only, observers and controllers watch the whole hall, everyone else nothing."""
    rules = [*_watch_rules(prefix), *_interest_rules(prefix, "egress")]
    grants: list[tuple[str, list[str], list[str]]] = [
        ("observers", ["observer"], ["watch-in", "watch-query", "watch-out"])
    ]
    for bench in benches:
        rules.append(_rule(f"bench-{bench}", ALL_MESSAGES, BOTH, _under(f"{prefix}/{bench}")))
        rules += _command_rules(prefix, bench)
        grants.append(
            (
                f"bench-{bench}",
                [f"bench-{bench}"],
                [f"bench-{bench}", "interest-egress", "interest-query-egress"],
            )
        )
        grants.append(
            (
                f"controller-{bench}",
                [f"controller-{bench}"],
                [
                    f"command-{bench}",
                    f"command-{bench}-routes",
                    f"operate-{bench}",
                    "watch-in",
                    "watch-query",
                    "watch-out",
                ],
            )
        )
    return _acl(rules, grants)


def bench_rules(prefix: str, bench: str) -> dict[str, Any]:
    """A bench's own access control: what arrives from the router (already judged
    there) under the bench's root; from a direct peer, commands only from the bench's
    controller and watching for observers."""
    root = f"{prefix}/{bench}"
    rules = [
        _rule("via-router", ALL_MESSAGES, BOTH, _under(root)),
        *_interest_rules(prefix, "ingress"),
        *_command_rules(prefix, bench),
        *_watch_rules(prefix),
    ]
    watch = ["watch-in", "watch-query", "watch-out"]
    grants = [
        ("router", [ROUTER.name], ["via-router", "interest-ingress", "interest-query-ingress"]),
        (
            f"controller-{bench}",
            [f"controller-{bench}"],
            [f"command-{bench}", f"command-{bench}-routes", f"operate-{bench}", *watch],
        ),
        ("observers", ["observer"], watch),
    ]
    return _acl(rules, grants)


def secure_bench(params: ZenohParams, hall: Hall, bench: str) -> ZenohParams:
    """A bench's session: its own certificate, and its own access control."""
    from hilgw.security.roles import bench_identity

    return secure(params, hall, bench_identity(bench), bench_rules(params.prefix, bench))


def secure_router(params: ZenohParams, hall: Hall) -> ZenohParams:
    """The router's session, granting every bench the hall has a certificate for."""
    return secure(params, hall, ROUTER, router_rules(params.prefix, hall.benches()))


def secure_client(
    connect: Sequence[str],
    hall: Hall,
    identity: Identity,
    mode: Literal["client", "peer"] = "client",
) -> ZenohParams:
    """A tool's session (watch, controller, station) as ``identity``: no listener."""
    params = ZenohParams(mode=mode, listen=[], connect=list(connect))
    return secure(params, hall, identity)


def tool_params(
    connect: Sequence[str],
    security: Path | None,
    identity: str,
    mode: Literal["client", "peer"] = "client",
) -> ZenohParams:
    """A tool's session settings: plain, or as ``identity`` of the hall in ``security``."""
    if security is None:
        return ZenohParams(mode=mode, listen=[], connect=list(connect))
    return secure_client(connect, Hall.open(security), parse_identity(identity), mode)
