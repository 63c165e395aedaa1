"""``hilgw watch``: subscribe to a gateway's Zenoh keys and show what arrives, live.

Per key the latest value, unit (from the gateway's ``meta/channels`` queryable), message
count and rate; for RCP blocks the block RMS, sample rate and lost blocks (gaps in the
block sequence); status records and events as text; undecodable payloads counted. On a
terminal the table is redrawn four times a second; otherwise events are printed as they
arrive and the table once at the end. ``--output`` records to CSV or JSON Lines
(:mod:`hilgw.cli.watch_output`). Ctrl-C, SIGTERM or ``--duration`` end it with exit 0.
Statistics and formatting: :mod:`hilgw.cli.watch_view`; this module is the session.
"""

from __future__ import annotations

import argparse
import shutil
import signal
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hilgw.cli.common import add_identity_argument, add_security_argument

if TYPE_CHECKING:
    from hilgw.cli.watch_output import Recorder

DEFAULT_KEYEXPR = "hilgw/**"
DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
REDRAW_PERIOD_S = 0.25
ONCE_TIMEOUT_S = 10.0
META_TIMEOUT_S = 2.0
META_RETRY_S = 5.0
META_WAIT_S = 1.0
IDLE_WAIT_S = 0.005
QUEUE = 1 << 16
BATCH = 4096
CLEAR_HOME = "\x1b[H\x1b[2J"


def _output_path(text: str) -> Path:
    """``--output``: a ``.csv`` or ``.jsonl`` path."""
    path = Path(text)
    if path.suffix.lower() not in (".csv", ".jsonl"):
        raise argparse.ArgumentTypeError(f"'{text}' must end in .csv or .jsonl")
    return path


def _positive_seconds(text: str) -> float:
    """``--duration``: seconds, more than 0."""
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} is not a positive number of seconds")
    return value


def add_parser(subparsers: Any) -> None:
    """Register ``hilgw watch``."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "watch", help="show a gateway's Zenoh publications live (values, rates, lost blocks)"
    )
    parser.add_argument(
        "keyexpr",
        nargs="?",
        default=DEFAULT_KEYEXPR,
        metavar="KEYEXPR",
        help=f"Zenoh key expression to subscribe to (default {DEFAULT_KEYEXPR})",
    )
    parser.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"gateway or router endpoint, repeatable (default {DEFAULT_CONNECT})",
    )
    parser.add_argument("--mode", choices=("client", "peer"), default="client")
    parser.add_argument(
        "--duration",
        type=_positive_seconds,
        default=None,
        metavar="S",
        help="stop after S seconds (default: until Ctrl-C or SIGTERM)",
    )
    parser.add_argument(
        "--output",
        type=_output_path,
        default=None,
        metavar="FILE",
        help="record what arrives: FILE.csv (SCP samples, RCP blocks) or FILE.jsonl (all)",
    )
    parser.add_argument(
        "--once",
        action="store_true",
        help="stop once every matching channel the gateway describes has been seen "
        f"(at most --duration, default {ONCE_TIMEOUT_S:g} s); exit 1 if nothing arrived",
    )
    add_security_argument(parser, "watching as an observer of the hall")
    add_identity_argument(parser, "observer")
    parser.set_defaults(run=run)


def _zenoh() -> Any:
    """The zenoh module, imported on first use (not when ``hilgw`` starts)."""
    import zenoh

    return zenoh


class _Watch:
    """The session side: subscriber and ``meta/channels`` query drained into the state."""

    def __init__(
        self, args: argparse.Namespace, session: Any, recorder: Recorder | None, interactive: bool
    ) -> None:
        from hilgw.cli.watch_view import WatchState

        zenoh = _zenoh()
        self.keyexpr = zenoh.KeyExpr(args.keyexpr)
        self.session = session
        self.interactive = interactive
        self.title = f"hilgw watch {args.keyexpr}"
        self.start_s = time.monotonic()
        self.state = WatchState()
        self.recorder = recorder
        self.subscriber = session.declare_subscriber(
            self.keyexpr, zenoh.handlers.FifoChannel(QUEUE)
        )
        self.meta_sent_s = time.monotonic()
        self.meta_replies: Any = self.query_meta()
        while self.meta_replies is not None and time.monotonic() - self.meta_sent_s < META_WAIT_S:
            self.poll_meta()  # units known before the first sample is recorded
            time.sleep(IDLE_WAIT_S)

    def query_meta(self) -> Any:
        """Ask every gateway under the key's first chunk for its channel list."""
        from hilgw.cli.watch_view import meta_selector

        self.meta_sent_s = time.monotonic()
        return self.session.get(meta_selector(str(self.keyexpr)), timeout=META_TIMEOUT_S)

    def poll_meta(self) -> None:
        """Take the ``meta/channels`` replies that arrived; re-ask for unknown channels."""
        from hilgw.cli.watch_view import parse_meta

        zenoh = _zenoh()
        if self.meta_replies is None:
            if time.monotonic() - self.meta_sent_s > META_RETRY_S and self.state.needs_meta():
                self.meta_replies = self.query_meta()
            return
        try:
            reply = self.meta_replies.try_recv()
        except zenoh.ZError:  # every queryable answered, or the timeout
            self.meta_replies = None
            self.state.expected = {
                m.key
                for m in self.state.meta.values()
                if m.kind == "publication" and self.keyexpr.intersects(m.key)
            }
            return
        if reply is None:
            return
        if reply.ok is None:
            print(f"hilgw watch: meta/channels: {reply.err.payload.to_string()}", file=sys.stderr)
            return
        try:
            self.state.add_meta(parse_meta(reply.ok.payload.to_bytes()))
        except ValueError as exc:  # UnicodeDecodeError and JSON errors as well
            print(f"hilgw watch: {reply.ok.key_expr}: not a channel list ({exc})", file=sys.stderr)

    def drain(self) -> int:
        """Decode, count and record the samples waiting (at most one batch)."""
        from hilgw.cli.watch_view import decode_message

        handler = self.subscriber.handler
        state, recorder = self.state, self.recorder
        taken = 0
        while taken < BATCH:
            sample = handler.try_recv()
            if sample is None:
                break
            taken += 1
            message = decode_message(str(sample.key_expr), sample.payload.to_bytes())
            stats = state.record(message, time.monotonic())
            if recorder is not None:
                recorder.write(message, stats.unit, time.time())
            if message.kind == "event" and not self.interactive:
                print(state.events[-1], flush=True)
        return taken

    def once_done(self) -> bool:
        """``--once``: the channel list is in and every matching channel was seen."""
        state = self.state
        return self.meta_replies is None and bool(state.keys) and state.all_expected_seen()

    def loop(self, stop: threading.Event, duration_s: float | None, once: bool) -> None:
        """Drain, count, record and redraw until stopped, the duration or ``--once``."""
        from hilgw.cli.watch_view import render

        start_s = self.start_s = time.monotonic()
        next_draw_s = start_s
        while not stop.is_set():
            taken = self.drain()
            self.poll_meta()
            now_s = time.monotonic()
            if now_s >= next_draw_s:
                next_draw_s = now_s + REDRAW_PERIOD_S
                if self.recorder is not None:
                    self.recorder.flush()
                if self.interactive:
                    rows = shutil.get_terminal_size().lines - 12
                    view = render(self.state, now_s, now_s - start_s, self.title, max_rows=rows)
                    sys.stdout.write(CLEAR_HOME + view + "\n")
                    sys.stdout.flush()
            if duration_s is not None and now_s - start_s >= duration_s:
                break
            if once and self.once_done():
                break
            if taken == 0:
                stop.wait(IDLE_WAIT_S)

    def final_table(self) -> str:
        """The whole table (no row limit), for the end of the run."""
        from hilgw.cli.watch_view import render

        now_s = time.monotonic()
        view = render(self.state, now_s, now_s - self.start_s, self.title)
        return (CLEAR_HOME if self.interactive else "") + view


def _open_recorder(path: Path | None) -> Recorder | None:
    """The ``--output`` recorder (None without one); a path it cannot write is an error."""
    from hilgw.cli.watch_output import open_recorder
    from hilgw.errors import HilgwError

    try:
        return open_recorder(path) if path is not None else None
    except OSError as exc:
        raise HilgwError(f"cannot write {path}: {exc.strerror}") from exc


def run(args: argparse.Namespace) -> int:
    """Watch until stopped; exit code 0 (1: ``--once`` and nothing arrived)."""
    from hilgw.endpoints.zenoh.session import open_session
    from hilgw.errors import ConfigError, EndpointError
    from hilgw.security.zenoh_access import tool_params

    zenoh = _zenoh()
    connect = args.connect or [DEFAULT_CONNECT]
    try:
        zenoh.KeyExpr(args.keyexpr)
    except zenoh.ZError as exc:
        raise ConfigError(f"'{args.keyexpr}' is not a key expression: {exc}") from None
    recorder = _open_recorder(args.output)
    try:
        params = tool_params(connect, args.security, args.identity or "observer", args.mode)
        session = open_session(params)
    except zenoh.ZError as exc:
        if recorder is not None:
            recorder.close()
        raise EndpointError(f"Zenoh session ({args.mode}, connect {connect}): {exc}") from exc
    stop = threading.Event()
    previous = {
        sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)
    }
    interactive = sys.stdout.isatty() and not args.once
    print(f"hilgw watch: {args.mode} session to {', '.join(params.connect)}", file=sys.stderr)
    try:
        watch = _Watch(args, session, recorder, interactive)
        watch.loop(stop, args.duration or (ONCE_TIMEOUT_S if args.once else None), args.once)
        print(watch.final_table(), flush=True)
    finally:
        if recorder is not None:
            recorder.close()
        session.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if not watch.state.messages:
        print(f"hilgw watch: nothing arrived on {args.keyexpr}", file=sys.stderr)
        return 1 if args.once else 0
    return 0
