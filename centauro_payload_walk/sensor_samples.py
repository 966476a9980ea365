"""Frozen, validated samples of what the robot measures and what it is commanded (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.validation import finite_array, quaternion_norm


@dataclass(frozen=True)
class JointStateSample:
    """Measured joints at `stamp_s`: arrays (n,) in the order of `names`."""

    stamp_s: float
    names: tuple[str, ...]
    position_rad: np.ndarray = field(repr=False)
    velocity_radps: np.ndarray = field(repr=False)
    effort_nm: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        n = len(self.names)
        for label in ("position_rad", "velocity_radps", "effort_nm"):
            array = finite_array(label, getattr(self, label))
            if array.shape != (n,):
                raise InputError(f"{label} has {array.size} entries for {n} joint names")
            object.__setattr__(self, label, array)
        if len(set(self.names)) != n:
            raise InputError("joint names are not unique")


@dataclass(frozen=True)
class ImuSample:
    """Pelvis IMU at `stamp_s`: world_R_imu as quaternion (x, y, z, w), gyro and specific force in the IMU frame."""

    stamp_s: float
    orientation_xyzw: np.ndarray = field(repr=False)  # (4,)
    angular_velocity_radps: np.ndarray = field(repr=False)  # (3,)
    linear_acceleration_mps2: np.ndarray = field(repr=False)  # (3,) specific force (+g on z at rest)

    def __post_init__(self) -> None:
        for label, size in (("orientation_xyzw", 4), ("angular_velocity_radps", 3), ("linear_acceleration_mps2", 3)):
            array = finite_array(label, getattr(self, label))
            if array.shape != (size,):
                raise InputError(f"{label} must have {size} entries, got {array.size}")
            object.__setattr__(self, label, array)
        norm = quaternion_norm(self.orientation_xyzw)
        if abs(norm - 1.0) > 1e-3:
            raise InputError(f"orientation quaternion has norm {norm:.4f}, expected 1")


@dataclass(frozen=True)
class JointCommand:
    """Joint position references + velocity feed-forward for a subset of joints, for the tick at `stamp_s`."""

    stamp_s: float
    names: tuple[str, ...]
    position_rad: np.ndarray = field(repr=False)
    velocity_radps: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        n = len(self.names)
        for label in ("position_rad", "velocity_radps"):
            array = finite_array(label, getattr(self, label))
            if array.shape != (n,):
                raise InputError(f"{label} has {array.size} entries for {n} joint names")
            object.__setattr__(self, label, array)
        if len(set(self.names)) != n:
            raise InputError("joint names are not unique")
