"""Base position from stance-leg kinematics: stance feet stay where they touched down (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class LegOdometryState:
    base_position_m: np.ndarray = field(repr=False)  # (3,) world position of the pelvis origin
    anchors_m: np.ndarray = field(repr=False)  # (k, 3) world contact points; fixed while a foot stays in stance


def update_leg_odometry(
    state: LegOdometryState, foot_offsets_m: np.ndarray, kept_stance: np.ndarray, weights: np.ndarray | None = None
) -> LegOdometryState:
    """One step of leg odometry.

    foot_offsets_m: (k, 3) contact points minus pelvis origin, world axes (from measured joints + IMU orientation).
    kept_stance: (k,) feet in stance both at the previous and this step; only they constrain the base.
    Every other foot is re-anchored under the new base, so a foot that touches down is fixed where it landed.
    With no kept foot (airborne, or all feet just touched down) the base position is held.
    weights: (k,) in [0, 1], how firmly each kept foot stands (None: all fully): it counts in the base by its weight
    (all kept feet 0: alike), and its anchor moves (1 - weight) of the way to where the new base puts it, so a
    weight-0 foot is re-anchored as one not kept and a weight-1 foot stays fixed. Weighting the base alone, the
    slide of a light foot came back into it once the foot was loaded again (replay of test-3: no better).
    """
    kept_count = np.count_nonzero(kept_stance)
    weights_array = None if weights is None else np.asarray(weights, dtype=float)
    kept_weights = None if weights_array is None or not kept_count else weights_array[kept_stance]
    if kept_weights is not None and (total := kept_weights.sum()) > 0.0:
        votes = state.anchors_m[kept_stance] - foot_offsets_m[kept_stance]
        base = kept_weights @ votes / total
    elif kept_count:
        kept = state.anchors_m[kept_stance] - foot_offsets_m[kept_stance]
        base = kept.sum(axis=0) / kept_count  # = np.mean(axis=0), bit for bit, at a third of its time
    else:
        base = state.base_position_m
    placed = base + foot_offsets_m  # where the new base puts each foot
    anchors = np.where(kept_stance[:, None], state.anchors_m, placed)
    if weights_array is not None:
        loose = np.where(kept_stance, 1.0 - weights_array.clip(0.0, 1.0), 0.0)[:, None]  # = np.clip, less wrapping
        anchors = anchors + loose * (placed - anchors)
    return LegOdometryState(base_position_m=base, anchors_m=anchors)
