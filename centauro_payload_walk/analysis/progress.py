"""One progress line for long work (bag reads, renders, node-graph runs, benchmarks): done / total, rate, ETA.

Shown only on a terminal: when stdout or the progress stream (stderr) is not a TTY (CI, logs, pipes) it prints
nothing, so logs stay readable. Quiet for work that finishes within `quiet_for_s`; redrawn at most 4 times a second.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def on_terminal(stream: TextIO | None = None) -> bool:
    """True if stdout and `stream` (default stderr) are both terminals."""
    stream = stream if stream is not None else sys.stderr
    return _isatty(sys.stdout) and _isatty(stream)


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # replaced or closed streams
        return False


def _clock(seconds: float) -> str:
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes // 60}:{minutes % 60:02d}:{secs:02d}" if minutes >= 60 else f"{minutes}:{secs:02d}"


class StderrProgress:
    """`update(done, total)` (also callable as bag_reader's progress callback); `finish()` ends the line.

    `unit` names what is counted after scaling by `scale` (bytes read as "MB": scale 1e-6; sim time: "s", 1).
    """

    def __init__(
        self,
        what: str,
        stream: TextIO | None = None,
        quiet_for_s: float = 1.0,
        unit: str = "MB",
        scale: float = 1e-6,
        enabled: bool | None = None,
    ) -> None:
        self._what = what
        self._stream = stream if stream is not None else sys.stderr
        self._enabled = on_terminal(self._stream) if enabled is None else enabled
        self._unit = unit
        self._scale = scale
        self._started_s = time.monotonic()
        self._next_s = self._started_s + quiet_for_s
        self._printed = False

    @property
    def enabled(self) -> bool:
        return self._enabled

    def __call__(self, done: float, total: float) -> None:
        self.update(done, total)

    def update(self, done: float, total: float) -> None:
        if not self._enabled:
            return
        now = time.monotonic()
        if now < self._next_s:
            return
        self._next_s = now + 0.25
        self._stream.write("\r" + self.line(done, total, now - self._started_s) + "\x1b[K")
        self._stream.flush()
        self._printed = True

    def line(self, done: float, total: float, elapsed_s: float) -> str:
        """The text shown: what, done / total unit (percent), rate per wall second, ETA."""
        done_u, total_u = done * self._scale, total * self._scale
        percent = 100.0 * done / total if total > 0 else 0.0
        text = f"{self._what}: {done_u:.1f} / {total_u:.1f} {self._unit} ({percent:3.0f}%)"
        if elapsed_s > 0.0 and done > 0.0:
            rate = done_u / elapsed_s
            text += f", {rate:.2f} {self._unit}/s"
            if total > done:
                text += f", ETA {_clock((total_u - done_u) / rate)}"
        return text

    def finish(self) -> None:
        if self._printed:
            self._stream.write("\n")
            self._stream.flush()
            self._printed = False
