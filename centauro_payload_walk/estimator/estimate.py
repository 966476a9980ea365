"""What the CoM estimator outputs every period (ROS-free, frozen, finite by construction)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import HAND_FRAMES, LEG_KEYS
from centauro_payload_walk.validation import finite_array

_VECTOR_SIZES = {
    "com_m": 3,
    "com_nominal_m": 3,
    "com_offset_m": 3,
    "com_velocity_mps": 3,
    "com_acceleration_mps2": 3,
    "cop_m": 3,
    "pelvis_position_m": 3,
    "pelvis_orientation_xyzw": 4,
    "base_linear_velocity_mps": 3,
    "base_angular_velocity_radps": 3,
}


@dataclass(frozen=True)
class ComEstimate:
    """One estimator step, world frame unless noted. Legs keyed "lf", "rf", "lh", "rh"."""

    stamp_s: float
    com_m: np.ndarray = field(repr=False)  # (3,) estimated true CoM: c_hat + c_e_hat (xy), z = nominal CoM height
    com_nominal_m: np.ndarray = field(repr=False)  # (3,) filtered nominal-model CoM c_hat (xy), z = nominal height
    com_offset_m: np.ndarray = field(repr=False)  # (3,) c_e_hat, z = 0
    com_velocity_mps: np.ndarray = field(repr=False)  # (3,) c'_hat, z = 0
    # (3,) measured nominal CoM acceleration c'' (the pelvis IMU, gravity removed, plus the CoM-from-IMU lever term;
    # the Kalman filter's xy measurement), z included
    com_acceleration_mps2: np.ndarray = field(repr=False)
    cop_m: np.ndarray = field(repr=False)  # (3,) force-weighted mean of the stance contact points
    contact_force_n: Mapping[str, np.ndarray] = field(repr=False)  # leg -> (3,) ground force on the foot; 0 in swing
    in_stance: Mapping[str, bool]
    pelvis_position_m: np.ndarray = field(repr=False)  # (3,) world_T_pelvis translation (leg odometry)
    pelvis_orientation_xyzw: np.ndarray = field(repr=False)  # (4,) world_R_pelvis (from the IMU)
    base_linear_velocity_mps: np.ndarray = field(repr=False)  # (3,) pelvis origin velocity, world frame
    base_angular_velocity_radps: np.ndarray = field(repr=False)  # (3,) pelvis angular velocity, pelvis frame
    covariance_trace: float
    # side ("left", "right") -> (3,) hand centre (payload attachment point) minus the pelvis origin, world axes,
    # nominal model at the measured joints and IMU orientation
    hand_position_m: Mapping[str, np.ndarray] = field(repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        for name, size in _VECTOR_SIZES.items():  # copies: the estimate owns its data
            object.__setattr__(self, name, finite_array(f"estimate field {name}", getattr(self, name), (size,)))
        if set(self.contact_force_n) != set(LEG_KEYS) or set(self.in_stance) != set(LEG_KEYS):
            raise InputError(f"contact forces and stance flags need the legs {LEG_KEYS}")
        forces = {leg: finite_array(f"estimate field contact_force_n[{leg}]", self.contact_force_n[leg], (3,))
                  for leg in LEG_KEYS}
        object.__setattr__(self, "contact_force_n", forces)
        object.__setattr__(self, "in_stance", {leg: bool(self.in_stance[leg]) for leg in LEG_KEYS})
        if self.hand_position_m and set(self.hand_position_m) != set(HAND_FRAMES):
            raise InputError(f"hand positions need the sides {tuple(HAND_FRAMES)}")
        hands = {side: finite_array(f"estimate field hand_position_m[{side}]", value, (3,))
                 for side, value in self.hand_position_m.items()}
        object.__setattr__(self, "hand_position_m", hands)
        if not (math.isfinite(self.stamp_s) and math.isfinite(self.covariance_trace)):
            raise InputError("estimate stamp or covariance trace is not finite")

