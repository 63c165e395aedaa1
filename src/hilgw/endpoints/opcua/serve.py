"""Entry point of the OPC UA server process: ``python -m hilgw.endpoints.opcua.serve FD``.

The gateway starts it with :mod:`subprocess` (as the Modbus server: not
:mod:`multiprocessing`, whose spawn re-imports the caller's ``__main__``), writes the
pickled :class:`~hilgw.endpoints.opcua.server.ServerConfig` to its stdin and talks to it
over the inherited socket ``FD``.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
from multiprocessing.connection import Connection

#: how much lower the server's scheduling priority is than the gateway's
SERVER_NICE = 5


def main() -> None:
    from hilgw.endpoints.opcua.server import ServerConfig, serve

    # Ctrl-C reaches the whole process group; the gateway stops this server itself
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # a client's request may wait; the gateway's 1 kHz cycle may not: where both want the
    # same core, the scheduler gives it to the cycle first
    with contextlib.suppress(OSError):
        os.nice(SERVER_NICE)
    conn = Connection(int(sys.argv[1]))
    config = pickle.load(sys.stdin.buffer)
    if not isinstance(config, ServerConfig):
        raise SystemExit("hilgw opcua server: stdin is not a ServerConfig")
    serve(config, conn)


if __name__ == "__main__":
    main()
