"""The rest-to-rest quintic (zero velocity and acceleration at both ends) and a scalar transition built on it."""

from __future__ import annotations

from dataclasses import dataclass


def quintic_blend(tau: float) -> tuple[float, float, float]:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its first two derivatives, tau clamped to [0, 1]."""
    t = min(max(tau, 0.0), 1.0)
    s = t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
    ds = 30.0 * t * t * (1.0 - t) ** 2
    dds = 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)
    return s, ds, dds


@dataclass(frozen=True)
class ScalarTransition:
    """`start_value` until `start_s`, then a quintic to `end_value` over `duration_s`, then `end_value`."""

    start_value: float
    end_value: float
    start_s: float
    duration_s: float

    def state(self, time_s: float) -> tuple[float, float, float]:
        """Value, rate and second derivative at `time_s`."""
        s, ds, dds = quintic_blend((time_s - self.start_s) / self.duration_s)
        delta = self.end_value - self.start_value
        return self.start_value + s * delta, ds * delta / self.duration_s, dds * delta / self.duration_s**2
