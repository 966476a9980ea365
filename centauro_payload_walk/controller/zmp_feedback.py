"""ZMP feedback, a stabilizer: the CoM reference moved after the measured CoP's lead over the plan's ZMP (ROS-free).

The controller tracks the planned CoM kinematically, and the body on its stiff position-controlled legs sways
about it: in test-2's tip the true ZMP ran 3-6 cm ahead of the plan's (~3 Hz) while the swing leg's diagonal
partner unloaded (docs/tracking_history.md, "test-2 reactive's largest sample"). Each tick this compares the CoP of
the base state's eq. (9) forces over its stance feet (at their anchors; the real robot's force estimates, never the
ground truth) with the plan's ZMP, c_ref - h / g c''_ref (LIPM, h the CoM above the CoP, c''_ref from the
reference's velocity across planner steps), and moves an offset of the CoM reference (x, y) at gain x that error,
leaking back to 0. The error is high-passed: its slow part is the payload offset (nominal mode plans without it;
reactive mode's plan has only the estimate of it) and the drift between the base state's frame and the planner's,
which this must not compensate, or nominal mode would no longer be the paper's uncompensated controller. At the
sway's ~3 Hz the offset is the error's integral, a quarter period behind the sway (p = c - h / g c'' runs in phase
with the body's displacement): a damping on the forces. Fed back in proportion instead (the CoM task's velocity at
gain x error, which the task's own gain pulls back) it acts in phase, softening the legs: test-1 reactive fell at
gain 3 /s (8.6 s) and tipped more at 1 /s (docs/tracking_history.md, "ZMP feedback").
"""

from __future__ import annotations

import math

import numpy as np

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.estimator.contact_forces import center_of_pressure
from centauro_payload_walk.validation import finite_array

GRAVITY_MPS2 = 9.81


class ZmpFeedback:
    """`step` once per control tick while tracking; `reset` when tracking stops or restarts."""

    def __init__(self, gain_per_s: float, highpass_s: float, control_period_s: float) -> None:
        for name, value in (
            ("gain_per_s", gain_per_s),
            ("highpass_s", highpass_s),
            ("control_period_s", control_period_s),
        ):
            if not math.isfinite(value) or value < 0.0:
                raise InputError(f"ZmpFeedback {name} must be finite and >= 0, got {value!r}")
        if highpass_s < control_period_s or control_period_s <= 0.0:
            raise InputError(
                f"ZmpFeedback highpass_s {highpass_s:g} s must be at least one control period "
                f"{control_period_s:g} s (> 0)"
            )
        self._gain_per_s = gain_per_s
        self._highpass_s = highpass_s
        self._period_s = control_period_s
        self.reset()

    def reset(self) -> None:
        self._last_stamp_s: float | None = None  # the planner step whose velocity was last seen
        self._last_velocity_mps = np.zeros(3)
        self._acceleration_mps2 = np.zeros(3)  # c''_ref, held between planner steps
        self._slow_error_m: np.ndarray | None = None  # the error's low-passed part (None before the first)
        self._error_m = np.zeros(2)  # last high-passed error (x, y)
        self._offset_m = np.zeros(3)  # the CoM reference's offset (x, y; z 0)

    @property
    def error_m(self) -> np.ndarray:
        """(2,) the last high-passed error, measured CoP - planned ZMP (x, y) [m]."""
        return self._error_m.copy()

    @property
    def offset_m(self) -> np.ndarray:
        """(3,) the CoM reference's offset now (x, y; z 0) [m]."""
        return self._offset_m.copy()

    def planned_zmp_xy_m(
        self, stamp_s: float, com_position_m: np.ndarray, com_velocity_mps: np.ndarray, cop_height_m: float
    ) -> np.ndarray:
        """(2,) the plan's LIPM ZMP for the reference of `stamp_s`: its CoM acceleration is the change of its
        velocity since the last planner step (the controller's reference is a staircase of planner steps)."""
        velocity = np.asarray(com_velocity_mps, dtype=float)
        if self._last_stamp_s is None:
            self._last_stamp_s, self._last_velocity_mps = stamp_s, velocity.copy()
        elif stamp_s > self._last_stamp_s + 1e-9:
            self._acceleration_mps2 = (velocity - self._last_velocity_mps) / (stamp_s - self._last_stamp_s)
            self._last_stamp_s, self._last_velocity_mps = stamp_s, velocity.copy()
        height_m = max(float(com_position_m[2]) - cop_height_m, 0.0)
        return np.asarray(com_position_m[:2] - height_m / GRAVITY_MPS2 * self._acceleration_mps2[:2], dtype=float)

    def step(
        self,
        stamp_s: float,
        com_position_m: np.ndarray,
        com_velocity_mps: np.ndarray,
        anchor_m: np.ndarray,
        contact_force_n: np.ndarray,
        in_stance: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(offset [m], its rate [m/s]), both (3,) world, z 0: the CoM reference's offset after this tick, which
        moves at gain x the high-passed (measured CoP - planned ZMP) and leaks back to 0 at 1 / highpass_s (an
        offset that outlived the sway it answered would hold the CoM off the plan). `com_*` the reference's CoM
        (3,) of planner step `stamp_s`; `anchor_m`, `contact_force_n` (4, 3) and `in_stance` (4,) the base state's.
        While nothing is loaded the offset only leaks. Raises InputError on misshaped or non-finite input, before
        anything changes."""
        com = finite_array("com_position_m", com_position_m, (3,))
        velocity = finite_array("com_velocity_mps", com_velocity_mps, (3,))
        anchors = finite_array("anchor_m", anchor_m, (4, 3))
        forces = finite_array("contact_force_n", contact_force_n, (4, 3))
        stance = np.asarray(in_stance, dtype=bool)
        if stance.shape != (4,) or not math.isfinite(stamp_s):
            raise InputError(f"in_stance must be (4,) and the stamp finite, got {stance.shape}, {stamp_s!r}")
        cop = center_of_pressure(anchors, forces[:, 2], stance)
        rate = -self._offset_m / self._highpass_s
        if cop is not None:
            error = cop[:2] - self.planned_zmp_xy_m(stamp_s, com, velocity, float(cop[2]))
            if self._slow_error_m is None:
                self._slow_error_m = error.copy()
            self._slow_error_m += self._period_s / self._highpass_s * (error - self._slow_error_m)
            self._error_m = error - self._slow_error_m
            rate[:2] += self._gain_per_s * self._error_m
        self._offset_m = self._offset_m + rate * self._period_s
        return self._offset_m.copy(), rate
