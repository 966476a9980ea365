"""The arm pose the controller steers to: a commanded target reached smoothly under a joint-velocity cap."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from centauro_payload_walk.errors import InputError

ARRIVAL_TIME_CONSTANT_S = 0.2  # the last part of a move decays exponentially instead of stopping dead


class ArmTarget:
    """Smoothed target of `joint_names`: moves toward the goal along a straight line in joint space.

    Rate = (goal - position) * min(1 / ARRIVAL_TIME_CONSTANT_S, cap / max|goal - position|): the fastest joint
    runs at the cap, all joints arrive together, and the end of the move is a smooth exponential approach.
    """

    def __init__(
        self, joint_names: Sequence[str], lower_rad: np.ndarray, upper_rad: np.ndarray, position_rad: np.ndarray
    ) -> None:
        self.joint_names = tuple(joint_names)
        self._lower = np.asarray(lower_rad, dtype=float)  # (m,)
        self._upper = np.asarray(upper_rad, dtype=float)  # (m,)
        self.position_rad = np.clip(np.asarray(position_rad, dtype=float), self._lower, self._upper)  # (m,)
        self.velocity_radps = np.zeros(len(self.joint_names))  # (m,)
        self.goal_rad = self.position_rad.copy()  # (m,)

    def set_goal(self, names: Sequence[str], positions_rad: Sequence[float] | np.ndarray) -> None:
        """Change the goal of the named joints (others keep theirs); raises InputError and changes nothing if bad."""
        names = tuple(names)
        values = np.asarray(positions_rad, dtype=float)
        if not names or values.shape != (len(names),):
            raise InputError(f"{values.size} positions for {len(names)} arm joint names")
        if len(set(names)) != len(names):
            raise InputError("arm joint names are not unique")
        unknown = [n for n in names if n not in self.joint_names]
        if unknown:
            raise InputError(f"not arm joints: {unknown}; expected a subset of {self.joint_names}")
        if not np.isfinite(values).all():
            raise InputError("arm target contains NaN or inf")
        indices = [self.joint_names.index(n) for n in names]
        outside = [n for n, i, v in zip(names, indices, values) if not self._lower[i] <= v <= self._upper[i]]
        if outside:
            raise InputError(f"arm target outside the joint limits for {outside}")
        self.goal_rad[indices] = values

    def advance(self, dt_s: float, cap_radps: float) -> None:
        """Move `position_rad` one period toward the goal; `velocity_radps` is the rate used."""
        remaining = self.goal_rad - self.position_rad
        largest = float(np.abs(remaining).max())
        if largest < 1e-12:
            self.position_rad = self.goal_rad.copy()
            self.velocity_radps = np.zeros_like(remaining)
            return
        rate = min(1.0 / ARRIVAL_TIME_CONSTANT_S, cap_radps / largest)
        self.velocity_radps = remaining * rate
        self.position_rad = self.position_rad + self.velocity_radps * dt_s
