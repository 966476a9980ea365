"""Every core type -> ROS message conversion. Callers guarantee finite values (core never emits NaN)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import (
    InertiaStamped,
    Point,
    Point32,
    PointStamped,
    PolygonStamped,
    Pose,
    PoseStamped,
    Quaternion,
    Transform,
    Twist,
    Vector3,
    Vector3Stamped,
    WrenchStamped,
)
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import ColorRGBA, Float64MultiArray, Header, MultiArrayDimension, UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from centauro_payload_walk.contract import FOOT_KEYS
from centauro_payload_walk.controller.reference import REFERENCE_ENTRIES, ControllerReference
from centauro_payload_walk.sensor_samples import ImuSample, JointCommand, JointStateSample

if TYPE_CHECKING:  # annotations only: keeps pinocchio out of nodes that do not estimate
    from centauro_payload_walk.estimator.estimate import ComEstimate
    from centauro_payload_walk.estimator.payload_identification import PayloadEstimate
    from centauro_payload_walk.planner.reference import PlannerReference


def time_msg(stamp_s: float) -> Time:
    total_ns = int(round(stamp_s * 1e9))
    return Time(sec=total_ns // 1_000_000_000, nanosec=total_ns % 1_000_000_000)


def clock(stamp_s: float) -> Clock:
    return Clock(clock=time_msg(stamp_s))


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


def com_estimate(estimate: ComEstimate, frame_id: str, child_frame_id: str) -> dict[str, object]:
    """The com_estimator's outputs, keyed by contract topic key (est_com, ..., est_base_odom)."""
    t = estimate.stamp_s
    messages: dict[str, object] = {
        "est_com": point_stamped(t, frame_id, estimate.com_m),
        "est_com_offset": vector3_stamped(t, frame_id, estimate.com_offset_m),
        "est_com_velocity": vector3_stamped(t, frame_id, estimate.com_velocity_mps),
        "est_cop": point_stamped(t, frame_id, estimate.cop_m),
        "est_base_odom": odometry(
            t, frame_id, child_frame_id, estimate.pelvis_position_m, estimate.pelvis_orientation_xyzw,
            estimate.base_linear_velocity_mps, estimate.base_angular_velocity_radps,
        ),
    }
    for leg, force in estimate.contact_force_n.items():
        messages[f"est_contact_force_{leg}"] = wrench_stamped(t, frame_id, force)
    return messages


def labelled_array(labels: Sequence[str], values: Sequence[float]) -> Float64MultiArray:
    """A Float64MultiArray whose one layout dimension names its entries ("left,right")."""
    msg = Float64MultiArray(data=[float(v) for v in values])
    msg.layout.dim = [MultiArrayDimension(label=",".join(labels), size=len(labels), stride=len(labels))]
    return msg


def payload_estimate(estimate: PayloadEstimate, frame_id: str) -> dict[str, object]:
    """The identified payload (topics.yaml est_payload_*), keyed by contract topic key."""
    t = estimate.stamp_s
    mass = InertiaStamped(header=header(t, frame_id))
    mass.inertia.m = float(estimate.mass_kg)
    mass.inertia.com = vector3(estimate.location_m)
    return {
        "est_payload_mass": mass,
        "est_payload_location": point_stamped(t, frame_id, estimate.location_m),
        "est_payload_hands": labelled_array(tuple(estimate.hand_mass_kg), tuple(estimate.hand_mass_kg.values())),
        "est_payload_confidence": labelled_array(("mass", "location"),
                                                 (estimate.mass_confidence, estimate.location_confidence)),
    }


def controller_reference(reference: ControllerReference, pelvis_position_m: np.ndarray) -> MultiDOFJointTrajectory:
    """/com_planner/reference (topics.yaml planner_reference); the pelvis translation is informative only."""
    identity = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    x, y, z, w = (float(v) for v in reference.pelvis_orientation_xyzw)
    transforms = [
        Transform(translation=vector3(reference.com_position_m), rotation=identity),
        Transform(translation=vector3(pelvis_position_m), rotation=Quaternion(x=x, y=y, z=z, w=w)),
    ] + [Transform(translation=vector3(reference.foot_position_m[leg]), rotation=identity) for leg in FOOT_KEYS]
    velocities = [
        Twist(linear=vector3(reference.com_velocity_mps)),
        Twist(angular=vector3(reference.pelvis_angular_velocity_radps)),
    ] + [Twist(linear=vector3(reference.foot_velocity_mps[leg])) for leg in FOOT_KEYS]
    point = MultiDOFJointTrajectoryPoint(transforms=transforms, velocities=velocities)
    return MultiDOFJointTrajectory(
        header=header(reference.stamp_s, "world"), joint_names=list(REFERENCE_ENTRIES), points=[point]
    )


def contact_flags(in_contact: dict[str, bool]) -> UInt8MultiArray:
    """/com_planner/contacts: 1 = stance per foot, in the order lf, rf, lh, rh."""
    msg = UInt8MultiArray(data=[int(bool(in_contact[leg])) for leg in FOOT_KEYS])
    msg.layout.dim = [MultiArrayDimension(label=",".join(FOOT_KEYS), size=len(FOOT_KEYS), stride=len(FOOT_KEYS))]
    return msg


def planner_reference(reference: PlannerReference) -> MultiDOFJointTrajectory:
    """/com_planner/reference from the planner core: controller_reference's layout plus the accelerations."""
    msg = controller_reference(reference.controller_reference(), reference.pelvis_position_m)
    msg.points[0].accelerations = [Twist(linear=vector3(reference.com_acceleration_mps2)), Twist()] + [
        Twist(linear=vector3(reference.foot_acceleration_mps2[leg])) for leg in FOOT_KEYS
    ]
    return msg


def path(stamp_s: float, frame_id: str, times_s: np.ndarray, positions_m: np.ndarray) -> Path:
    """A nav_msgs/Path with one pose (identity orientation) per row of positions_m (N, 3), stamped times_s (N,)."""
    msg = Path(header=header(stamp_s, frame_id))
    msg.poses = [
        PoseStamped(header=header(float(t), frame_id), pose=Pose(position=point(p)))
        for t, p in zip(times_s, positions_m)
    ]
    return msg


def planner_markers(reference: PlannerReference, frame_id: str) -> MarkerArray:
    """/com_planner/markers: support polygon, planned ZMP and CoM, current CoM, footholds (RViz / Foxglove)."""
    header_now = header(reference.stamp_s, frame_id)
    ground_z = float(np.mean(reference.support_polygon_m[:, 2])) if len(reference.support_polygon_m) else 0.0

    def marker(marker_id: int, kind: int, rgba: tuple[float, float, float, float], size: float) -> Marker:
        m = Marker(header=header_now, ns="com_planner", id=marker_id, type=kind, action=Marker.ADD)
        m.pose.orientation.w = 1.0
        m.scale = Vector3(x=size, y=size, z=size)
        m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
        return m

    polygon = marker(0, Marker.LINE_STRIP, (0.1, 0.8, 0.1, 1.0), 0.01)
    vertices = list(reference.support_polygon_m)
    polygon.points = [point(v) for v in vertices + vertices[:1]]
    com = marker(3, Marker.SPHERE, (0.1, 0.3, 1.0, 1.0), 0.05)
    com.pose.position = point(reference.com_position_m)
    zmp = marker(1, Marker.LINE_STRIP, (1.0, 0.2, 0.1, 1.0), 0.008)
    com_plan = marker(2, Marker.LINE_STRIP, (0.1, 0.3, 1.0, 0.8), 0.008)
    footholds = marker(4, Marker.SPHERE_LIST, (1.0, 0.7, 0.0, 0.9), 0.04)
    plan = reference.plan
    if plan is not None:
        zmp.points = [point(np.array([x, y, ground_z])) for x, y in plan.zmp_xy_m]
        com_plan.points = [point(np.array([x, y, plan.com_height_m])) for x, y in plan.com_xy_m]
        footholds.points = [point(f.position_m) for f in plan.footholds]
    return MarkerArray(markers=[polygon, zmp, com_plan, com, footholds])
