"""A progress line on stderr for long bag reads (quiet for reads that finish within a second)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class StderrProgress:
    """Callable as bag_reader's progress callback: (bytes read, bytes in total)."""

    def __init__(self, what: str, stream: TextIO | None = None, quiet_for_s: float = 1.0) -> None:
        self._what = what
        self._stream = stream if stream is not None else sys.stderr
        self._tty = self._stream.isatty()
        self._interval_s = 0.25 if self._tty else 5.0  # a log file gets a line every few seconds, not a flood
        self._started_s = time.monotonic()
        self._next_s = self._started_s + quiet_for_s
        self._printed = False

    def __call__(self, done_bytes: int, total_bytes: int) -> None:
        now = time.monotonic()
        if now < self._next_s:
            return
        self._next_s = now + self._interval_s
        percent = 100.0 * done_bytes / max(total_bytes, 1)
        line = f"reading {self._what}: {percent:5.1f}% ({done_bytes / 1e6:.1f} of {total_bytes / 1e6:.1f} MB)"
        self._stream.write(("\r" + line) if self._tty else (line + "\n"))
        self._stream.flush()
        self._printed = True

    def finish(self) -> None:
        if self._printed and self._tty:
            self._stream.write("\n")
            self._stream.flush()
