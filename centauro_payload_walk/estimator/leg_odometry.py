"""Base position from stance-leg kinematics: stance feet stay where they touched down (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class LegOdometryState:
    base_position_m: np.ndarray = field(repr=False)  # (3,) world position of the pelvis origin
    anchors_m: np.ndarray = field(repr=False)  # (k, 3) world contact points; fixed while a foot stays in stance


def update_leg_odometry(
    state: LegOdometryState, foot_offsets_m: np.ndarray, kept_stance: np.ndarray
) -> LegOdometryState:
    """One step of leg odometry.

    foot_offsets_m: (k, 3) contact points minus pelvis origin, world axes (from measured joints + IMU orientation).
    kept_stance: (k,) feet in stance both at the previous and this step; only they constrain the base.
    Every other foot is re-anchored under the new base, so a foot that touches down is fixed where it landed.
    With no kept foot (airborne, or all feet just touched down) the base position is held.
    """
    if kept_stance.any():
        kept = state.anchors_m[kept_stance] - foot_offsets_m[kept_stance]
        base = kept.sum(axis=0) / len(kept)  # = np.mean(axis=0), bit for bit, at a third of its time
    else:
        base = state.base_position_m
    anchors = np.where(kept_stance[:, None], state.anchors_m, base + foot_offsets_m)
    return LegOdometryState(base_position_m=base, anchors_m=anchors)
