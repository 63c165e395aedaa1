"""A recording's text file written from memory: rows are formatted into a buffer and
appended with one write per flush, so a kill leaves whole rows (candump's log,
audit.csv)."""

from __future__ import annotations

import io
import os
from pathlib import Path


class BufferedTextFile:
    """An open text file and the in-memory text not yet written to it."""

    def __init__(self, path: Path, encoding: str = "utf-8", newline: str = "") -> None:
        self._file = path.open("w", encoding=encoding, newline=newline)
        self._text = io.StringIO()

    @property
    def bytes_written(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        """Append what was formatted since the last flush, in one write."""
        text = self._text
        if text.tell():
            self._file.write(text.getvalue())
            text.seek(0)
            text.truncate()
        self._file.flush()

    def sync(self) -> None:
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self.flush()
        self.sync()
        self._release()
        self._file.close()

    def _release(self) -> None:
        """What a kind lets go of before the file closes (candump: its writer)."""
