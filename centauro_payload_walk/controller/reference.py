"""What the whole-body controller tracks at one instant: the planner's CoM, pelvis and feet (ROS-free)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.contract import FOOT_KEYS as LEG_KEYS  # = robot_model.LEG_KEYS, without pinocchio
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.validation import finite_array, quaternion_norm

# joint_names of /com_planner/reference (msg_defs/topics.yaml key planner_reference), in contract order
REFERENCE_ENTRIES = ("com", "pelvis", *(f"foot_{leg}" for leg in LEG_KEYS))


@dataclass(frozen=True)
class ControllerReference:
    """Planner reference for `stamp_s` (sim time), world frame; legs keyed by robot_model.LEG_KEYS.

    `com_position_m` is the nominal-model (payload-free) CoM. A leg with `in_contact` False is swinging and
    follows `foot_position_m`/`foot_velocity_mps`; a stance leg holds the point where it touched down.
    """

    stamp_s: float
    com_position_m: np.ndarray = field(repr=False)  # (3,)
    com_velocity_mps: np.ndarray = field(repr=False)  # (3,)
    pelvis_orientation_xyzw: np.ndarray = field(repr=False)  # (4,) world_R_pelvis
    pelvis_angular_velocity_radps: np.ndarray = field(repr=False)  # (3,) world frame
    foot_position_m: dict[str, np.ndarray] = field(repr=False)  # {leg: (3,)} contact point
    foot_velocity_mps: dict[str, np.ndarray] = field(repr=False)  # {leg: (3,)}
    in_contact: dict[str, bool] = field(repr=False)

    def __post_init__(self) -> None:
        if not np.isfinite(self.stamp_s):
            raise InputError("stamp_s is NaN or inf")
        object.__setattr__(self, "stamp_s", float(self.stamp_s))
        for name in ("com_position_m", "com_velocity_mps", "pelvis_angular_velocity_radps"):
            object.__setattr__(self, name, finite_array(name, getattr(self, name), (3,)))
        quaternion = finite_array("pelvis_orientation_xyzw", self.pelvis_orientation_xyzw, (4,))
        norm = quaternion_norm(quaternion)
        if abs(norm - 1.0) > 1e-3:
            raise InputError(f"pelvis_orientation_xyzw has norm {norm:.4f}, expected 1")
        quaternion = quaternion / norm
        quaternion.setflags(write=False)
        object.__setattr__(self, "pelvis_orientation_xyzw", quaternion)
        for name in ("foot_position_m", "foot_velocity_mps", "in_contact"):
            mapping = getattr(self, name)
            if set(mapping) != set(LEG_KEYS):
                raise InputError(f"{name} must have exactly the legs {LEG_KEYS}, got {sorted(mapping)}")
        object.__setattr__(
            self,
            "foot_position_m",
            {leg: finite_array(f"foot_position_m[{leg}]", self.foot_position_m[leg], (3,)) for leg in LEG_KEYS},
        )
        object.__setattr__(
            self,
            "foot_velocity_mps",
            {leg: finite_array(f"foot_velocity_mps[{leg}]", self.foot_velocity_mps[leg], (3,)) for leg in LEG_KEYS},
        )
        object.__setattr__(self, "in_contact", {leg: bool(self.in_contact[leg]) for leg in LEG_KEYS})


_STAMP_TOLERANCE = 1e-6
MAX_COMMAND_LATENCY_TICKS = 4  # the range of the shared parameter command_latency_ticks


def reference_stamp_s(tick_s: float, control_period_s: float, reference_period_s: float,
                      latency_ticks: int) -> float:
    """Stamp [s] of the planner reference the command computed at `tick_s` tracks, its command applied
    `latency_ticks` control periods later (sim_bridge/command_latency.py).

    Without latency: the last planner step at least one tick before (the headless runner's data flow). With it: the
    reference the tick that applies the command would use without latency, made as many whole planner periods older
    as it takes to have been published by `tick_s` - one tick. A whole number of periods, not the newest step
    available: the planner steps at 100 Hz, so the controller's reference is a staircase, and which of the two
    control ticks of a planner period gets the fresh step is part of the closed loop (the estimator samples every
    second tick). The newest available one, one tick less old, walked the other phase and tipped: headless test-1
    reactive, 20 s, 2026-12-16: one tick of latency 14.1 % true ZMP outside, 12.8 % on fewer than three loaded feet,
    model 27 cm off the robot; with this choice 1.7 / 1.4 % / 3.8 cm; no latency 1.4 / 1.1 % / 3.4 cm; nominal mode
    (no estimated offset in the plan) 4.1 % with 0, 1 or 2 ticks either way."""
    applied_s = tick_s + latency_ticks * control_period_s
    without_latency = math.floor((applied_s - control_period_s) / reference_period_s + _STAMP_TOLERANCE)
    periods_older = math.ceil(latency_ticks * control_period_s / reference_period_s - _STAMP_TOLERANCE)
    return (without_latency - periods_older) * reference_period_s
