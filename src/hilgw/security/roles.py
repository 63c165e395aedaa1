"""Who is who in a secured test hall: the certificate common names and what they may do.

A name is the role, so Zenoh's access control (which matches certificate common names)
needs no table beside the certificates: ``router`` relays, ``bench-<id>`` publishes and
answers under its own key root only, ``controller-<id>`` commands that bench only (and
watches the hall), ``observer`` watches. Nobody else is let in.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from hilgw.errors import ConfigError
from hilgw.limits import BENCH_ID_PATTERN

Role = Literal["router", "bench", "controller", "observer"]
BENCH_ID = re.compile(BENCH_ID_PATTERN)


@dataclass(frozen=True, slots=True)
class Identity:
    """A certificate's common name read as a role (and the bench it belongs to)."""

    role: Role
    bench: str = ""

    @property
    def name(self) -> str:
        """The certificate's common name and its files' stem."""
        return f"{self.role}-{self.bench}" if self.bench else self.role

    @property
    def serves(self) -> bool:
        """Accepts links, so others check its certificate against the name they dialled."""
        return self.role in ("router", "bench")


ROUTER = Identity("router")


def observer() -> Identity:
    return Identity("observer")


def _bench(bench: str) -> str:
    if not BENCH_ID.fullmatch(bench):  # full: no trailing newline
        raise ConfigError(
            f"'{bench}' is not a bench id (1-32 of a-z, 0-9, _ and -, starting with a "
            "letter or digit)",
            field="--bench",
        )
    return bench


def bench_identity(bench: str) -> Identity:
    return Identity("bench", _bench(bench))


def controller_identity(bench: str) -> Identity:
    return Identity("controller", _bench(bench))


def parse_identity(name: str) -> Identity:
    """The identity a common name (or a file stem) stands for; ConfigError for any other."""
    if name == "router":
        return ROUTER
    if name == "observer":
        return observer()
    role, _, bench = name.partition("-")
    if role == "bench" and bench:
        return bench_identity(bench)
    if role == "controller" and bench:
        return controller_identity(bench)
    raise ConfigError(
        f"'{name}' is not a hall identity (router, observer, bench-<id>, controller-<id>)",
        field="--identity",
    )
