"""Every core type -> ROS message conversion. Callers guarantee finite values (core never emits NaN)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Point32, PointStamped, PolygonStamped, Vector3, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Header

from centauro_payload_walk.sensor_samples import ImuSample, JointCommand, JointStateSample


def time_msg(stamp_s: float) -> Time:
    total_ns = int(round(stamp_s * 1e9))
    return Time(sec=total_ns // 1_000_000_000, nanosec=total_ns % 1_000_000_000)


def header(stamp_s: float, frame_id: str = "") -> Header:
    return Header(stamp=time_msg(stamp_s), frame_id=frame_id)


def joint_state(sample: JointStateSample) -> JointState:
    return JointState(
        header=header(sample.stamp_s),
        name=list(sample.names),
        position=sample.position_rad.tolist(),
        velocity=sample.velocity_radps.tolist(),
        effort=sample.effort_nm.tolist(),
    )


def joint_command(command: JointCommand) -> JointState:
    return JointState(
        header=header(command.stamp_s),
        name=list(command.names),
        position=command.position_rad.tolist(),
        velocity=command.velocity_radps.tolist(),
    )


def imu(sample: ImuSample, frame_id: str) -> Imu:
    msg = Imu(header=header(sample.stamp_s, frame_id))
    x, y, z, w = sample.orientation_xyzw.tolist()
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = x, y, z, w
    msg.angular_velocity = vector3(sample.angular_velocity_radps)
    msg.linear_acceleration = vector3(sample.linear_acceleration_mps2)
    return msg


def vector3(values: np.ndarray) -> Vector3:
    x, y, z = (float(v) for v in values[:3])
    return Vector3(x=x, y=y, z=z)


def point(values: np.ndarray) -> Point:
    x, y, z = (float(v) for v in values[:3])
    return Point(x=x, y=y, z=z)


def point_stamped(stamp_s: float, frame_id: str, values: np.ndarray) -> PointStamped:
    return PointStamped(header=header(stamp_s, frame_id), point=point(values))


def vector3_stamped(stamp_s: float, frame_id: str, values: np.ndarray) -> Vector3Stamped:
    return Vector3Stamped(header=header(stamp_s, frame_id), vector=vector3(values))


def wrench_stamped(stamp_s: float, frame_id: str, force_n: np.ndarray) -> WrenchStamped:
    msg = WrenchStamped(header=header(stamp_s, frame_id))
    msg.wrench.force = vector3(force_n)
    return msg


def polygon_stamped(stamp_s: float, frame_id: str, vertices: Sequence[np.ndarray]) -> PolygonStamped:
    msg = PolygonStamped(header=header(stamp_s, frame_id))
    msg.polygon.points = [
        Point32(x=float(v[0]), y=float(v[1]), z=float(v[2]) if len(v) > 2 else 0.0) for v in vertices
    ]
    return msg


def odometry(
    stamp_s: float,
    frame_id: str,
    child_frame_id: str,
    position_m: np.ndarray,
    orientation_xyzw: np.ndarray,
    linear_velocity_mps: np.ndarray,
    angular_velocity_radps: np.ndarray,
) -> Odometry:
    msg = Odometry(header=header(stamp_s, frame_id), child_frame_id=child_frame_id)
    msg.pose.pose.position = point(position_m)
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in orientation_xyzw)
    msg.twist.twist.linear = vector3(linear_velocity_mps)
    msg.twist.twist.angular = vector3(angular_velocity_radps)
    return msg
