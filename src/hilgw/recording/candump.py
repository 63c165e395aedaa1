"""The candump ``.log`` of one part: every CAN frame the gateway's CAN endpoint sent (T)
or received (R), through python-can's :class:`can.io.CanutilsLogWriter`.

Timestamps are ``start_epoch_s`` + bench time (so in real time they are wall-clock
times as candump writes them; bench time = timestamp - the TDMS root's
``start_epoch_s``). ``can.LogReader`` reads the file back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hilgw.recording.batch import Frame, yield_gil
from hilgw.recording.text_file import BufferedTextFile

FRAMES_PER_CHUNK = 200


class CandumpPart(BufferedTextFile):
    """One open candump log."""

    def __init__(self, path: Path, channel: str, start_epoch_s: float) -> None:
        import can

        super().__init__(path, encoding="ascii", newline="\n")  # a batch's lines, one write
        self._writer: Any = can.io.CanutilsLogWriter(self._text, channel=channel)
        self._message = can.Message
        self.start_epoch_s = start_epoch_s

    def write(self, frames: list[Frame]) -> None:
        message = self._message
        on_message = self._writer.on_message_received
        epoch = self.start_epoch_s
        for n, frame in enumerate(frames, 1):
            if n % FRAMES_PER_CHUNK == 0:
                yield_gil()
            on_message(
                message(
                    timestamp=epoch + frame.t_s,
                    arbitration_id=frame.arbitration_id,
                    data=frame.data,
                    is_extended_id=frame.is_extended_id,
                    is_error_frame=frame.is_error_frame,
                    is_remote_frame=frame.is_remote_frame,
                    is_rx=not frame.tx,
                    check=False,
                )
            )

    def _release(self) -> None:
        self._writer.stop()  # closes the in-memory text
