"""Which CAN interface a run uses: the profile's, the command line's, or a fallback.

SocketCAN needs AF_CAN in the kernel. Where it is missing (these build machines, many
containers) a run on the default ``socketcan``/``vcan0`` falls back to python-can's
in-process ``virtual`` bus and says so; peers on other processes then join through the
socketcand server instead.
"""

from __future__ import annotations

import logging
import socket

log = logging.getLogger(__name__)


def socketcan_available(channel: str) -> bool:
    """True when this kernel offers AF_CAN and ``channel`` exists."""
    family = getattr(socket, "AF_CAN", None)
    if family is None:
        return False
    try:
        sock = socket.socket(family, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError:
        return False
    try:
        sock.bind((channel,))
    except OSError:
        return False
    finally:
        sock.close()
    return True


def choose_interface(interface: str, channel: str) -> tuple[str, str]:
    """(interface, channel) to open, falling back from SocketCAN to ``virtual``."""
    if interface == "socketcan" and not socketcan_available(channel):
        log.warning(
            "SocketCAN %s is not available here: using python-can's virtual bus "
            "'%s' (join from other processes through the socketcand server)",
            channel,
            channel,
        )
        return "virtual", channel
    return interface, channel
