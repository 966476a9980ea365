"""Every core type -> ROS message conversion. Callers guarantee finite values (core never emits NaN)."""

from __future__ import annotations

import array
import struct
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, TypeVar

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
    TransformStamped,
    Twist,
    Vector3,
    Vector3Stamped,
    WrenchStamped,
)
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import ColorRGBA, Float64MultiArray, Header, MultiArrayDimension, UInt8MultiArray, UInt32
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from centauro_payload_walk.contract import FOOT_KEYS
from centauro_payload_walk.controller.reference import REFERENCE_ENTRIES, ControllerReference
from centauro_payload_walk.ros.cdr_layout import CdrLayout, sec_nanosec
from centauro_payload_walk.sensor_samples import ImuSample, JointStateSample

if TYPE_CHECKING:  # annotations only: keeps pinocchio out of nodes that do not estimate
    from centauro_payload_walk.estimator.estimate import ComEstimate
    from centauro_payload_walk.estimator.payload_identification import PayloadEstimate
    from centauro_payload_walk.planner.reference import PlannerReference
    from centauro_payload_walk.robot_transforms import FrameTransforms

VERTEX_WEIGHT_BAR_M = 0.3  # /com_planner/markers: bar height of a vertex weight of 1


MsgT = TypeVar("MsgT")


def time_msg(stamp_s: float) -> Time:
    sec, nanosec = sec_nanosec(stamp_s)
    return Time(sec=sec, nanosec=nanosec)


def set_time(msg: Time, stamp_s: float) -> None:
    """Fill a preallocated stamp: re-filling a message costs a few field sets, building one costs ~20x more."""
    msg.sec, msg.nanosec = sec_nanosec(stamp_s)


def set_xyz(msg: object, values: np.ndarray) -> None:
    """Fill a preallocated Point / Vector3 (x, y, z) from (3,)."""
    msg.x, msg.y, msg.z = float(values[0]), float(values[1]), float(values[2])  # type: ignore[attr-defined]


def float64_sequence(values: np.ndarray) -> array.array:
    """A float64[] field value: the generated setter takes array('d') without a per-element check, and it
    serialises as one block (half the time of a list, measured)."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def clock(stamp_s: float, out: Clock | None = None) -> Clock:
    msg = out if out is not None else Clock()
    set_time(msg.clock, stamp_s)
    return msg


def header(stamp_s: float, frame_id: str = "") -> Header:
    return Header(stamp=time_msg(stamp_s), frame_id=frame_id)


def _stamped(msg: MsgT, stamp_s: float, frame_id: str) -> MsgT:
    """`msg` (new, or one to fill again) with its header set."""
    set_time(msg.header.stamp, stamp_s)  # type: ignore[attr-defined]
    if msg.header.frame_id != frame_id:  # type: ignore[attr-defined]
        msg.header.frame_id = frame_id  # type: ignore[attr-defined]
    return msg


def joint_state(sample: JointStateSample, out: JointState | None = None) -> JointState:
    """`out`: a message to fill again."""
    return _joints(out, sample.stamp_s, sample.names, sample.position_rad, sample.velocity_radps, sample.effort_nm)


def _joints(out: JointState | None, stamp_s: float, names: tuple[str, ...], position: np.ndarray,
            velocity: np.ndarray, effort: np.ndarray | None = None) -> JointState:
    msg = _stamped(out if out is not None else JointState(), stamp_s, "")
    if tuple(msg.name) != names:  # a refilled message keeps its names
        msg.name = list(names)
    msg.position = float64_sequence(position)
    msg.velocity = float64_sequence(velocity)
    if effort is not None:
        msg.effort = float64_sequence(effort)
    return msg


def imu(sample: ImuSample, frame_id: str, out: Imu | None = None) -> Imu:
    return _imu(out, sample.stamp_s, frame_id, np.concatenate(imu_values(sample)))


def imu_values(sample: ImuSample) -> tuple[np.ndarray, ...]:
    """The numbers of an Imu message in imu_layout's order: orientation xyzw, gyro, specific force."""
    return sample.orientation_xyzw, sample.angular_velocity_radps, sample.linear_acceleration_mps2


def _imu(out: Imu | None, stamp_s: float, frame_id: str, values: np.ndarray) -> Imu:
    msg = _stamped(out if out is not None else Imu(), stamp_s, frame_id)
    x, y, z, w = values[:4].tolist()
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = x, y, z, w
    set_xyz(msg.angular_velocity, values[4:7])
    set_xyz(msg.linear_acceleration, values[7:10])
    return msg


# --- fixed layouts (CdrLayout) of the topics published every tick, for Publisher.publish(bytes) -------------------
def clock_layout() -> CdrLayout:
    return CdrLayout(lambda t, x: clock(t), 0)


def joint_state_layout(names: tuple[str, ...]) -> CdrLayout:
    """JointState of `names` with positions, velocities and efforts: values concatenated in that order."""
    n = len(names)
    return CdrLayout(lambda t, x: _joints(None, t, names, x[:n], x[n:2 * n], x[2 * n:]), 3 * n)


def joint_command_layout(names: tuple[str, ...]) -> CdrLayout:
    """JointState of `names` with positions and velocities, concatenated."""
    n = len(names)
    return CdrLayout(lambda t, x: _joints(None, t, names, x[:n], x[n:]), 2 * n)


def imu_layout(frame_id: str) -> CdrLayout:
    """Imu with the numbers of imu_values."""
    return CdrLayout(lambda t, x: _imu(None, t, frame_id, x), 10)


def xyz_layout(convert: Callable[..., object], frame_id: str) -> CdrLayout:
    """A stamped message of 3 numbers: point_stamped, vector3_stamped or wrench_stamped (force)."""
    return CdrLayout(lambda t, x: convert(t, frame_id, x), 3)


def odometry_layout(frame_id: str, child_frame_id: str) -> CdrLayout:
    """Odometry: position, orientation xyzw, linear velocity, angular velocity, concatenated."""
    return CdrLayout(lambda t, x: odometry(t, frame_id, child_frame_id, x[:3], x[3:7], x[7:10], x[10:]), 13)


def float64_array_layout(size: int) -> CdrLayout:
    """Float64MultiArray of `size` numbers without a layout description (no stamp)."""
    return CdrLayout(lambda t, x: float64_multi_array(x), size)


def vector3(values: np.ndarray) -> Vector3:
    x, y, z = (float(v) for v in values[:3])
    return Vector3(x=x, y=y, z=z)


def point(values: np.ndarray) -> Point:
    x, y, z = (float(v) for v in values[:3])
    return Point(x=x, y=y, z=z)


def point_stamped(stamp_s: float, frame_id: str, values: np.ndarray, out: PointStamped | None = None) -> PointStamped:
    msg = _stamped(out if out is not None else PointStamped(), stamp_s, frame_id)
    set_xyz(msg.point, values)
    return msg


def vector3_stamped(
    stamp_s: float, frame_id: str, values: np.ndarray, out: Vector3Stamped | None = None
) -> Vector3Stamped:
    msg = _stamped(out if out is not None else Vector3Stamped(), stamp_s, frame_id)
    set_xyz(msg.vector, values)
    return msg


def wrench_stamped(
    stamp_s: float, frame_id: str, force_n: np.ndarray, out: WrenchStamped | None = None
) -> WrenchStamped:
    msg = _stamped(out if out is not None else WrenchStamped(), stamp_s, frame_id)
    set_xyz(msg.wrench.force, force_n)
    return msg


def polygon_stamped(
    stamp_s: float, frame_id: str, vertices: Sequence[np.ndarray], out: PolygonStamped | None = None
) -> PolygonStamped:
    msg = _stamped(out if out is not None else PolygonStamped(), stamp_s, frame_id)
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
    out: Odometry | None = None,
) -> Odometry:
    msg = _stamped(out if out is not None else Odometry(), stamp_s, frame_id)
    if msg.child_frame_id != child_frame_id:
        msg.child_frame_id = child_frame_id
    set_xyz(msg.pose.pose.position, position_m)
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in orientation_xyzw)
    set_xyz(msg.twist.twist.linear, linear_velocity_mps)
    set_xyz(msg.twist.twist.angular, angular_velocity_radps)
    return msg


def float64_multi_array(values: Sequence[float], out: Float64MultiArray | None = None) -> Float64MultiArray:
    msg = out if out is not None else Float64MultiArray()
    msg.data = float64_sequence(np.asarray(values, dtype=float))
    return msg


def uint32(value: int, out: UInt32 | None = None) -> UInt32:
    msg = out if out is not None else UInt32()
    msg.data = int(value)
    return msg


def com_estimate_layouts(frame_id: str, child_frame_id: str) -> dict[str, CdrLayout]:
    """The com_estimator's outputs (est_com, ..., est_base_odom, est_contact_force_*), keyed by contract topic key,
    as fixed layouts of com_estimate_values."""
    layouts = {
        "est_com": xyz_layout(point_stamped, frame_id),
        "est_com_offset": xyz_layout(vector3_stamped, frame_id),
        "est_com_velocity": xyz_layout(vector3_stamped, frame_id),
        "est_cop": xyz_layout(point_stamped, frame_id),
        "est_base_odom": odometry_layout(frame_id, child_frame_id),
    }
    layouts.update({f"est_contact_force_{leg}": xyz_layout(wrench_stamped, frame_id) for leg in FOOT_KEYS})
    return layouts


def com_estimate_values(estimate: ComEstimate) -> dict[str, np.ndarray]:
    """The numbers of each com_estimate_layouts message."""
    values = {
        "est_com": estimate.com_m,
        "est_com_offset": estimate.com_offset_m,
        "est_com_velocity": estimate.com_velocity_mps,
        "est_cop": estimate.cop_m,
        "est_base_odom": np.concatenate([estimate.pelvis_position_m, estimate.pelvis_orientation_xyzw,
                                         estimate.base_linear_velocity_mps, estimate.base_angular_velocity_radps]),
    }
    values.update({f"est_contact_force_{leg}": force for leg, force in estimate.contact_force_n.items()})
    return values


def labelled_array(labels: Sequence[str], values: Sequence[float]) -> Float64MultiArray:
    """A Float64MultiArray whose one layout dimension names its entries ("left,right")."""
    msg = Float64MultiArray(data=[float(v) for v in values])
    msg.layout.dim = [MultiArrayDimension(label=",".join(labels), size=len(labels), stride=len(labels))]
    return msg


def _inertia_stamped(stamp_s: float, frame_id: str, mass_kg: float, com_m: np.ndarray) -> InertiaStamped:
    msg = InertiaStamped(header=header(stamp_s, frame_id))
    msg.inertia.m = float(mass_kg)
    msg.inertia.com = vector3(com_m)
    return msg


def payload_estimate_layouts(frame_id: str, hand_sides: Sequence[str]) -> dict[str, CdrLayout]:
    """The identified payload (topics.yaml est_payload_*), keyed by contract topic key, as fixed layouts of
    payload_estimate_values; `hand_sides`: the order of PayloadEstimate.hand_mass_kg."""
    labels = tuple(hand_sides)
    return {
        "est_payload_mass": CdrLayout(lambda t, x: _inertia_stamped(t, frame_id, x[0], x[1:]), 4),
        "est_payload_location": xyz_layout(point_stamped, frame_id),
        "est_payload_hands": CdrLayout(lambda t, x: labelled_array(labels, x), len(labels)),
        "est_payload_confidence": CdrLayout(lambda t, x: labelled_array(("mass", "location"), x), 2),
    }


def payload_estimate_values(estimate: PayloadEstimate) -> dict[str, np.ndarray]:
    """The numbers of each payload_estimate_layouts message."""
    return {
        "est_payload_mass": np.concatenate([[estimate.mass_kg], estimate.location_m]),
        "est_payload_location": estimate.location_m,
        "est_payload_hands": np.array(list(estimate.hand_mass_kg.values()), dtype=float),
        "est_payload_confidence": np.array([estimate.mass_confidence, estimate.location_confidence]),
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


_IDENTITY_XYZW = np.array([0.0, 0.0, 0.0, 1.0])
_REFERENCE_POINTS = len(REFERENCE_ENTRIES)  # com, pelvis, 4 feet: 7 numbers per transform, 6 per twist


def planner_reference_layout(frame_id: str) -> CdrLayout:
    """/com_planner/reference with planner_reference_values: the same message as planner_reference."""
    n = _REFERENCE_POINTS

    def build(stamp_s: float, x: np.ndarray) -> MultiDOFJointTrajectory:
        poses, rest = x[:7 * n].reshape(n, 7), x[7 * n:].reshape(2, n, 6)
        transforms = [Transform(translation=vector3(p[:3]), rotation=Quaternion(x=p[3], y=p[4], z=p[5], w=p[6]))
                      for p in poses]
        velocities, accelerations = ([Twist(linear=vector3(t[:3]), angular=vector3(t[3:])) for t in twists]
                                     for twists in rest)
        point = MultiDOFJointTrajectoryPoint(transforms=transforms, velocities=velocities,
                                             accelerations=accelerations)
        return MultiDOFJointTrajectory(header=header(stamp_s, frame_id), joint_names=list(REFERENCE_ENTRIES),
                                       points=[point])

    return CdrLayout(build, 19 * n)


def planner_reference_values(reference: PlannerReference) -> np.ndarray:
    """The numbers of planner_reference_layout: 6 poses (xyz, xyzw), 6 velocity twists, 6 acceleration twists."""
    zero = np.zeros(3)
    feet = [(reference.foot_position_m[leg], reference.foot_velocity_mps[leg], reference.foot_acceleration_mps2[leg])
            for leg in FOOT_KEYS]
    poses = [reference.com_position_m, _IDENTITY_XYZW, reference.pelvis_position_m, reference.pelvis_orientation_xyzw]
    velocities = [reference.com_velocity_mps, zero, zero, reference.pelvis_angular_velocity_radps]
    accelerations = [reference.com_acceleration_mps2, zero, zero, zero]
    for position, velocity, acceleration in feet:
        poses += [position, _IDENTITY_XYZW]
        velocities += [velocity, zero]
        accelerations += [acceleration, zero]
    return np.concatenate(poses + velocities + accelerations)


def path(stamp_s: float, frame_id: str, times_s: np.ndarray, positions_m: np.ndarray) -> Path:
    """A nav_msgs/Path with one pose (identity orientation) per row of positions_m (N, 3), stamped times_s (N,)."""
    msg = Path(header=header(stamp_s, frame_id))
    msg.poses = [
        PoseStamped(header=header(float(t), frame_id), pose=Pose(position=point(p)))
        for t, p in zip(times_s, positions_m)
    ]
    return msg


def _marker(
    header_now: Header, ns: str, marker_id: int, kind: int, rgba: tuple[float, float, float, float], size: float
) -> Marker:
    m = Marker(header=header_now, ns=ns, id=marker_id, type=kind, action=Marker.ADD)
    m.pose.orientation.w = 1.0
    m.scale = Vector3(x=size, y=size, z=size)
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    return m


def _closed_line(marker: Marker, vertices: Sequence[np.ndarray]) -> Marker:
    marker.points = [point(v) for v in [*vertices, *vertices[:1]]]
    return marker


def planner_markers(reference: PlannerReference, frame_id: str) -> MarkerArray:
    """/com_planner/markers: support polygon, planned ZMP and CoM, current CoM, footholds, vertex weights."""
    header_now = header(reference.stamp_s, frame_id)
    ground_z = float(np.mean(reference.support_polygon_m[:, 2])) if len(reference.support_polygon_m) else 0.0
    ns = "com_planner"
    polygon = _closed_line(_marker(header_now, ns, 0, Marker.LINE_STRIP, (0.1, 0.8, 0.1, 1.0), 0.01),
                           list(reference.support_polygon_m))
    com = _marker(header_now, ns, 3, Marker.SPHERE, (0.1, 0.3, 1.0, 1.0), 0.05)
    com.pose.position = point(reference.com_position_m)
    zmp = _marker(header_now, ns, 1, Marker.LINE_STRIP, (1.0, 0.2, 0.1, 1.0), 0.008)
    com_plan = _marker(header_now, ns, 2, Marker.LINE_STRIP, (0.1, 0.3, 1.0, 0.8), 0.008)
    footholds = _marker(header_now, ns, 4, Marker.SPHERE_LIST, (1.0, 0.7, 0.0, 0.9), 0.04)
    markers = [polygon, zmp, com_plan, com, footholds]
    plan = reference.plan
    if plan is not None:
        zmp.points = [point(np.array([x, y, ground_z])) for x, y in plan.zmp_xy_m]
        com_plan.points = [point(np.array([x, y, plan.com_height_m])) for x, y in plan.com_xy_m]
        footholds.points = [point(f.position_m) for f in plan.footholds]
        # eq. (5)'s weights of the first horizon step: a bar on each foot, 0.3 m tall for weight 1
        for index, (leg, weight) in enumerate(zip(FOOT_KEYS, plan.vertex_weights[0])):
            bar = _marker(header_now, "vertex_weights", index, Marker.CYLINDER, (0.6, 0.1, 0.8, 0.8), 0.04)
            height = max(float(weight), 0.0) * VERTEX_WEIGHT_BAR_M
            bar.scale.z = max(height, 1e-3)
            bar.pose.position = point(reference.foot_position_m[leg] + np.array([0.0, 0.0, 0.5 * height]))
            label = _marker(header_now, "vertex_weight_labels", index, Marker.TEXT_VIEW_FACING,
                            (1.0, 1.0, 1.0, 1.0), 0.05)
            label.text = f"{leg} {weight:.2f}"
            label.pose.position = point(reference.foot_position_m[leg] + np.array([0.0, 0.0, height + 0.05]))
            markers += [bar, label]
    return MarkerArray(markers=markers)


def ground_truth_markers(
    stamp_s: float, frame_id: str, support_polygon_m: np.ndarray, com_m: np.ndarray, zmp_m: np.ndarray | None
) -> MarkerArray:
    """/sim/ground_truth/markers (evaluation only): true support polygon, ZMP, CoM and its ground projection."""
    header_now = header(stamp_s, frame_id)
    ns = "ground_truth"
    ground_z = float(np.mean(support_polygon_m[:, 2])) if len(support_polygon_m) else 0.0
    polygon = _closed_line(_marker(header_now, ns, 0, Marker.LINE_STRIP, (0.0, 0.9, 0.9, 1.0), 0.012),
                           list(support_polygon_m))
    com = _marker(header_now, ns, 1, Marker.SPHERE, (1.0, 1.0, 0.0, 1.0), 0.06)
    com.pose.position = point(com_m)
    projection = _marker(header_now, ns, 2, Marker.CYLINDER, (1.0, 1.0, 0.0, 1.0), 0.06)
    projection.scale.z = 0.005
    projection.pose.position = point(np.array([com_m[0], com_m[1], ground_z]))
    drop = _marker(header_now, ns, 3, Marker.LINE_LIST, (1.0, 1.0, 0.0, 0.6), 0.005)
    drop.points = [point(com_m), point(np.array([com_m[0], com_m[1], ground_z]))]
    zmp = _marker(header_now, ns, 4, Marker.SPHERE, (1.0, 0.0, 1.0, 1.0), 0.05)
    if zmp_m is None:  # no foot touches: no ZMP
        zmp.action = Marker.DELETE
    else:
        zmp.pose.position = point(zmp_m)
    return MarkerArray(markers=[polygon, com, projection, drop, zmp])


def tf_message(stamp_s: float, transforms: Sequence[FrameTransforms]) -> TFMessage:
    """/tf or /tf_static: one TransformStamped per parent -> child transform."""
    stamp = time_msg(stamp_s)
    items = []
    for group in transforms:
        for parent, child, (tx, ty, tz), (qx, qy, qz, qw) in zip(
            group.parent_frames, group.child_frames, group.translation_m.tolist(), group.rotation_xyzw.tolist()
        ):
            items.append(TransformStamped(
                header=Header(stamp=stamp, frame_id=parent),
                child_frame_id=child,
                transform=Transform(translation=Vector3(x=tx, y=ty, z=tz), rotation=Quaternion(x=qx, y=qy, z=qz, w=qw)),
            ))
    return TFMessage(transforms=items)


class TfMessageEncoder:
    """/tf as CDR bytes for Publisher.publish, for a fixed list of parent -> child frames.

    Building 40 TransformStamped objects and having rclpy convert them costs ~6 ms a message on this machine
    (bench/bench_tf.py); the frames never change, so the CDR image (XCDR1 little endian, as rmw_fastrtps
    serializes) is laid out once and each message only writes the stamps and the 7 doubles per transform.
    """

    def __init__(self, parent_frames: Sequence[str], child_frames: Sequence[str]) -> None:
        image = bytearray(b"\x00\x01\x00\x00")  # encapsulation: CDR little endian; body offsets count from 4

        def align(size: int) -> None:
            image.extend(b"\x00" * (-(len(image) - 4) % size))

        def string(text: str) -> None:
            data = text.encode() + b"\x00"
            align(4)
            image.extend(struct.pack("<I", len(data)) + data)

        image.extend(struct.pack("<I", len(child_frames)))
        stamps, values = [], []
        for parent, child in zip(parent_frames, child_frames, strict=True):
            align(4)
            stamps.append(len(image))
            image.extend(b"\x00" * 8)  # int32 sec, uint32 nanosec
            string(parent)
            string(child)
            align(8)
            values.append(len(image))
            image.extend(b"\x00" * 56)  # translation xyz, rotation xyzw: float64
        self._image = image
        self._stamp_words = np.array(stamps, dtype=np.intp) // 4  # stamps are 4-aligned like the image start
        self._value_words = (np.array(values, dtype=np.intp) - 4)[:, None] // 8 + np.arange(7)  # (n, 7)

    def encode(self, stamp_s: float, translation_m: np.ndarray, rotation_xyzw: np.ndarray) -> bytes:
        """CDR of the TFMessage with every transform stamped `stamp_s`; translation (n, 3), rotation (n, 4)."""
        buffer = bytearray(self._image)
        words = np.frombuffer(buffer, dtype="<u4", count=len(buffer) // 4)
        doubles = np.frombuffer(buffer, dtype="<f8", offset=4, count=(len(buffer) - 4) // 8)
        total_ns = int(round(stamp_s * 1e9))
        words[self._stamp_words] = total_ns // 1_000_000_000
        words[self._stamp_words + 1] = total_ns % 1_000_000_000
        doubles[self._value_words] = np.concatenate([translation_m, rotation_xyzw], axis=1)
        return bytes(buffer)
