"""What the whole-body controller tracks at one instant: the planner's CoM, pelvis and feet (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.contract import FOOT_KEYS as LEG_KEYS  # = robot_model.LEG_KEYS, without pinocchio
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.validation import finite_array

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
        norm = float(np.linalg.norm(quaternion))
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
