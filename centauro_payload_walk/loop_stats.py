"""Loop-time statistics every node reports on /diagnostics (ROS-free)."""

from __future__ import annotations

from collections import deque

import numpy as np


class LoopStats:
    """Rolling window of loop durations plus counters of deadline misses and rejected inputs."""

    def __init__(self, period_s: float, window: int = 2000) -> None:
        if period_s <= 0.0:
            raise ValueError(f"period_s must be positive, got {period_s}")
        self.period_s = period_s
        self._durations_s: deque[float] = deque(maxlen=window)
        self.iterations = 0
        self.deadline_misses = 0
        self.rejected_inputs = 0

    def record(self, duration_s: float) -> None:
        self._durations_s.append(duration_s)
        self.iterations += 1
        if duration_s > self.period_s:
            self.deadline_misses += 1

    def reject(self) -> None:
        self.rejected_inputs += 1

    def summary(self) -> dict[str, float]:
        """p50/p99/max loop time in ms over the window, and the counters."""
        if self._durations_s:
            durations_ms = 1e3 * np.fromiter(self._durations_s, dtype=float)
            p50, p99 = np.percentile(durations_ms, [50, 99])
            worst = float(durations_ms.max())
        else:
            p50 = p99 = worst = 0.0
        return {
            "loop_time_p50_ms": float(p50),
            "loop_time_p99_ms": float(p99),
            "loop_time_max_ms": worst,
            "period_ms": 1e3 * self.period_s,
            "iterations": float(self.iterations),
            "deadline_misses": float(self.deadline_misses),
            "rejected_inputs": float(self.rejected_inputs),
        }
