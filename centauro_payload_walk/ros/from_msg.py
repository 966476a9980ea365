"""Every ROS message -> core type conversion. Raises InputError on malformed content; never returns NaN."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import Imu, JointState

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.sensor_samples import ImuSample, JointCommand, JointStateSample


def stamp_s(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def joint_state(msg: JointState, known_names: frozenset[str] | None = None) -> JointStateSample:
    names = tuple(msg.name)
    _check_names(names, known_names)
    n = len(names)
    return JointStateSample(
        stamp_s=stamp_s(msg.header.stamp),
        names=names,
        position_rad=np.asarray(msg.position, dtype=float),
        velocity_radps=np.asarray(msg.velocity, dtype=float) if len(msg.velocity) else np.zeros(n),
        effort_nm=np.asarray(msg.effort, dtype=float) if len(msg.effort) else np.zeros(n),
    )


def joint_command(msg: JointState, known_names: frozenset[str]) -> JointCommand:
    """Position references (required) and velocity feed-forward (optional, empty = zero) by joint name."""
    names = tuple(msg.name)
    _check_names(names, known_names)
    if len(msg.position) != len(names):
        raise InputError(f"{len(msg.position)} positions for {len(names)} joint names")
    velocity = np.asarray(msg.velocity, dtype=float) if len(msg.velocity) else np.zeros(len(names))
    return JointCommand(
        stamp_s=stamp_s(msg.header.stamp),
        names=names,
        position_rad=np.asarray(msg.position, dtype=float),
        velocity_radps=velocity,
    )


def imu(msg: Imu) -> ImuSample:
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return ImuSample(
        stamp_s=stamp_s(msg.header.stamp),
        orientation_xyzw=np.array([o.x, o.y, o.z, o.w]),
        angular_velocity_radps=np.array([w.x, w.y, w.z]),
        linear_acceleration_mps2=np.array([a.x, a.y, a.z]),
    )


def vector3(msg: object) -> np.ndarray:
    """geometry_msgs Point or Vector3 -> (3,), rejecting NaN/inf."""
    values = np.array([msg.x, msg.y, msg.z], dtype=float)  # type: ignore[attr-defined]
    if not np.all(np.isfinite(values)):
        raise InputError("vector contains NaN or inf")
    return values


def finite_float(value: float, what: str) -> float:
    if not math.isfinite(value):
        raise InputError(f"{what} is NaN or inf")
    return float(value)


def _check_names(names: tuple[str, ...], known_names: frozenset[str] | None) -> None:
    if not names:
        raise InputError("no joint names")
    if known_names is not None:
        unknown = [n for n in names if n not in known_names]
        if unknown:
            raise InputError(f"unknown joint names {unknown[:5]}")
