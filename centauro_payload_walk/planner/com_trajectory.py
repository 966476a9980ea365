"""The planned CoM between solves: exact integration of the piecewise-constant jerk (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.planner.prediction import integrate_jerk


@dataclass(frozen=True)
class ComTrajectory:
    """From `initial_state` at `start_s`, jerk row k acts on [start + k T, start + (k + 1) T)."""

    start_s: float
    sample_time_s: float
    initial_state: np.ndarray = field(repr=False)  # (3, 2) rows c, c', c''; columns x, y
    jerk_mps3: np.ndarray = field(repr=False)  # (N, 2)
    knots: np.ndarray = field(init=False, repr=False)  # (N + 1, 3, 2) state at start + k T

    def __post_init__(self) -> None:
        # evaluation is then one exact step from the knot before
        knots = [np.asarray(self.initial_state, dtype=float)]
        for jerk in self.jerk_mps3:
            knots.append(integrate_jerk(knots[-1], jerk, self.sample_time_s))
        object.__setattr__(self, "knots", np.stack(knots))

    @property
    def end_s(self) -> float:
        return self.start_s + self.sample_time_s * len(self.jerk_mps3)

    def state(self, time_s: float) -> np.ndarray:
        """(3, 2) state at `time_s`; before the start the initial state, after the end the final position at rest."""
        knots = self.knots
        elapsed = time_s - self.start_s
        if elapsed <= 0.0:
            return knots[0].copy()
        n = len(self.jerk_mps3)
        k = int(elapsed // self.sample_time_s)
        if k >= n:
            if elapsed <= n * self.sample_time_s + 1e-9:
                return knots[n].copy()
            held = np.zeros((3, 2))
            held[0] = knots[n][0]
            return held
        return integrate_jerk(knots[k], self.jerk_mps3[k], elapsed - k * self.sample_time_s)
