"""Where the MPC's cost, eq. (4), settles the pelvis over a given support (ROS-free).

At rest over a fixed support the jerk and c'' vanish, z = c + c_e, and eq. (4) is minimised by the CoM
    c* = (beta (z_ref - c_e) + gamma (c_p_ref - d)) / (beta + gamma)
(z_ref: centre of the stance feet, c_p_ref: centre of all four feet, d: CoM to the gamma term's pelvis point), so the
pelvis point settles beta / (beta + gamma) of the way from over c_p_ref to over z_ref - c_e + d. With a payload ahead
(c_e > 0) it stands back: in test-1 reactive ~5 cm behind where the legs are evenly stretched, ~10 cm at a front
touchdown (the support is then the hind triangle), measured 2026-12-16.

The planner checks a touchdown's reach from this pelvis rather than from its own plan: it depends on the commanded
body path, the estimated offset and the gains only, not on footholds already pulled in. A check from the planned
pelvis fed back on itself: a pulled-in foothold moves the feet centre back, the plan's pelvis follows, and the next
foothold was pulled in further (README, issue 14: 0.25 m walked of 0.80 m in 20 s).
"""

from __future__ import annotations

import numpy as np

from centauro_payload_walk.errors import InputError


def settled_pelvis_point_xy(
    stance_xy_m: np.ndarray,
    all_feet_xy_m: np.ndarray,
    com_offset_xy_m: np.ndarray,
    com_to_pelvis_point_xy_m: np.ndarray,
    beta: float,
    gamma: float,
) -> np.ndarray:
    """(2,) the gamma term's pelvis point (c + d) at eq. (4)'s minimum at rest over `stance_xy_m` (k, 2), with the
    four feet at `all_feet_xy_m` (4, 2), c_e `com_offset_xy_m` and d `com_to_pelvis_point_xy_m` (world, 2,)."""
    stance = np.asarray(stance_xy_m, dtype=float)
    feet = np.asarray(all_feet_xy_m, dtype=float)
    if stance.ndim != 2 or stance.shape[1] != 2 or len(stance) == 0 or feet.shape != (4, 2):
        raise InputError(f"stance must be (k, 2) with k >= 1 and all feet (4, 2), got {stance.shape}, {feet.shape}")
    if beta < 0.0 or gamma < 0.0 or beta + gamma <= 0.0:
        raise InputError(f"beta and gamma must be >= 0 and not both 0, got {beta}, {gamma}")
    offset = np.asarray(com_offset_xy_m, dtype=float)
    d = np.asarray(com_to_pelvis_point_xy_m, dtype=float)
    z_ref, c_p_ref = stance.mean(axis=0), feet.mean(axis=0)
    return np.asarray((beta * (z_ref - offset + d) + gamma * c_p_ref) / (beta + gamma))
