"""Every ROS message -> core type conversion. Raises InputError on malformed content; never returns NaN, nor a
number of a magnitude no measurement or command of this robot has (`MAX_ABS_VALUE`)."""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, Pose, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from centauro_payload_walk.contract import FOOT_KEYS
from centauro_payload_walk.controller.reference import REFERENCE_ENTRIES, ControllerReference
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.planner.velocity_command import VelocityCommand
from centauro_payload_walk.recording.topic_info import OfferedQos
from centauro_payload_walk.ros import to_msg
from centauro_payload_walk.ros.cdr_layout import CdrLayout, sec_nanosec
from centauro_payload_walk.sensor_samples import ImuSample, JointCommand, JointStateSample
from centauro_payload_walk.validation import quaternion_norm

_CDR_STAMP = {0: struct.Struct(">iI"), 1: struct.Struct("<iI")}  # encapsulation byte 1: 0 big, 1 little endian
# No number the robot measures or is sent comes near it: positions within metres and radians, its weight ~1.2 kN
# the largest force, joint velocities and torques in the hundreds. A larger finite value is a broken publisher's;
# in a core it overflows (1e308 joint efforts: the estimator's contact-force least squares came out inf and was
# refused only there, 19 times in 1000 fuzz cases; docs/faults_history.md). Squares of 1e6 stay far from float's
# 1.8e308.
MAX_ABS_VALUE = 1e6
_Sample = TypeVar("_Sample")


def stamp_s(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def header_stamp_s(data: bytes) -> float:
    """The stamp of a serialised message whose first field is a std_msgs/Header or a builtin_interfaces/Time
    (rosgraph_msgs/Clock), read from the CDR bytes (either byte order) without deserialising [s]."""
    if len(data) < 12 or data[1] not in _CDR_STAMP:
        raise InputError(f"not a CDR message with a header ({len(data)} bytes)")
    sec, nanosec = _CDR_STAMP[data[1]].unpack_from(data, 4)
    return sec + 1e-9 * nanosec


def physical(sample: _Sample) -> _Sample:
    """`sample` (a frozen dataclass whose arrays its constructor checked finite) if none of its numbers is larger
    in magnitude than MAX_ABS_VALUE."""
    for name in sample.__dataclass_fields__:  # type: ignore[attr-defined]
        value = getattr(sample, name)
        for array in value.values() if isinstance(value, dict) else (value,):
            if isinstance(array, np.ndarray):
                bounded(array, name)
    return sample


def bounded(values: np.ndarray, what: str) -> np.ndarray:
    """`values` if no entry is larger in magnitude than MAX_ABS_VALUE (NaN passes: the finite checks' business)."""
    largest = float(np.abs(values).max()) if values.size else 0.0
    if largest > MAX_ABS_VALUE:
        raise InputError(f"{what} holds a value of magnitude {largest:.3g} > {MAX_ABS_VALUE:.0e} (not physical)")
    return values


def joint_state(msg: JointState, known_names: frozenset[str] | None = None) -> JointStateSample:
    names = tuple(msg.name)
    _check_names(names, known_names)
    n = len(names)
    return physical(JointStateSample(
        stamp_s=stamp_s(msg.header.stamp),
        names=names,
        position_rad=np.asarray(msg.position, dtype=float),
        velocity_radps=np.asarray(msg.velocity, dtype=float) if len(msg.velocity) else np.zeros(n),
        effort_nm=np.asarray(msg.effort, dtype=float) if len(msg.effort) else np.zeros(n),
    ))


def joint_command(msg: JointState, known_names: frozenset[str]) -> JointCommand:
    """Position references (required) and velocity feed-forward (optional, empty = zero) by joint name."""
    names = tuple(msg.name)
    _check_names(names, known_names)
    if len(msg.position) != len(names):
        raise InputError(f"{len(msg.position)} positions for {len(names)} joint names")
    velocity = np.asarray(msg.velocity, dtype=float) if len(msg.velocity) else np.zeros(len(names))
    return physical(JointCommand(
        stamp_s=stamp_s(msg.header.stamp),
        names=names,
        position_rad=np.asarray(msg.position, dtype=float),
        velocity_radps=velocity,
    ))


def imu(msg: Imu) -> ImuSample:
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return physical(ImuSample(
        stamp_s=stamp_s(msg.header.stamp),
        orientation_xyzw=np.array([o.x, o.y, o.z, o.w]),
        angular_velocity_radps=np.array([w.x, w.y, w.z]),
        linear_acceleration_mps2=np.array([a.x, a.y, a.z]),
    ))


def vector3(msg: object) -> np.ndarray:
    """geometry_msgs Point or Vector3 -> (3,), rejecting NaN/inf."""
    values = np.array([msg.x, msg.y, msg.z], dtype=float)  # type: ignore[attr-defined]
    if not np.all(np.isfinite(values)):
        raise InputError("vector contains NaN or inf")
    return bounded(values, "vector")


def pose(msg: Pose) -> np.ndarray:
    """geometry_msgs Pose -> (7,) x, y, z [m], quaternion x, y, z, w; rejects NaN/inf and a non-unit quaternion."""
    p, q = msg.position, msg.orientation
    return checked_pose(np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=float))


def checked_pose(values: np.ndarray) -> np.ndarray:
    """(7,) x, y, z [m], quaternion x, y, z, w, as `pose` checks it (the quaternion first)."""
    quaternion = values[3:7]
    if not np.all(np.isfinite(quaternion)) or abs(quaternion_norm(quaternion) - 1.0) > 1e-3:
        raise InputError("orientation is not a finite unit quaternion")
    if not np.all(np.isfinite(values[:3])):
        raise InputError("vector contains NaN or inf")
    bounded(values[:3], "position")
    return values


def finite_float(value: float, what: str) -> float:
    if not math.isfinite(value):
        raise InputError(f"{what} is NaN or inf")
    return float(value)


def offered_qos(profile: QoSProfile) -> OfferedQos:
    """A discovered publisher's QoS (rclpy endpoint info) -> what a bag records for it."""
    return OfferedQos(
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline_ns=int(profile.deadline.nanoseconds),
        lifespan_ns=int(profile.lifespan.nanoseconds),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration_ns=int(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def contact_flags(msg: UInt8MultiArray) -> dict[str, bool]:
    """/com_planner/contacts: one flag per foot in the order lf, rf, lh, rh; 1 = stance, 0 = swing."""
    values = list(msg.data)
    if len(values) != len(FOOT_KEYS) or any(v not in (0, 1) for v in values):
        raise InputError(f"contact flags must be {len(FOOT_KEYS)} values of 0 or 1, got {values}")
    return {leg: bool(v) for leg, v in zip(FOOT_KEYS, values)}


def controller_reference(
    msg: MultiDOFJointTrajectory, in_contact: dict[str, bool] | None = None
) -> ControllerReference:
    """/com_planner/reference -> ControllerReference; without contact flags every foot is in stance."""
    names = list(msg.joint_names)
    missing = [n for n in REFERENCE_ENTRIES if n not in names]
    if missing:
        raise InputError(f"reference lacks entries {missing}; joint_names {names}")
    if not msg.points:
        raise InputError("reference has no points")
    point = msg.points[0]
    if len(point.transforms) != len(names):
        raise InputError(f"{len(point.transforms)} transforms for {len(names)} joint names")
    if point.velocities and len(point.velocities) != len(names):
        raise InputError(f"{len(point.velocities)} velocities for {len(names)} joint names")

    def translation(entry: str) -> np.ndarray:
        return vector3(point.transforms[names.index(entry)].translation)

    def velocity(entry: str, angular: bool = False) -> np.ndarray:
        if not point.velocities:
            return np.zeros(3)
        twist = point.velocities[names.index(entry)]
        return vector3(twist.angular if angular else twist.linear)

    rotation = point.transforms[names.index("pelvis")].rotation
    duration = point.time_from_start
    return physical(ControllerReference(
        stamp_s=stamp_s(msg.header.stamp) + duration.sec + 1e-9 * duration.nanosec,
        com_position_m=translation("com"),
        com_velocity_mps=velocity("com"),
        pelvis_orientation_xyzw=np.array([rotation.x, rotation.y, rotation.z, rotation.w], dtype=float),
        pelvis_angular_velocity_radps=velocity("pelvis", angular=True),
        foot_position_m={leg: translation(f"foot_{leg}") for leg in FOOT_KEYS},
        foot_velocity_mps={leg: velocity(f"foot_{leg}") for leg in FOOT_KEYS},
        in_contact=dict(in_contact) if in_contact is not None else dict.fromkeys(FOOT_KEYS, True),
    ))


class RawJointStates:
    """Serialised JointState messages (raw subscriptions) -> core samples, the names decoded once per layout.

    A message with the layout of the last one accepted (same names, frame and sequence lengths: CdrLayout) is read
    straight from its bytes, ~20x cheaper than rclpy's deserialising plus joint_state (bench: README "Timing of
    the node graph"); any other message is deserialised and checked as usual and its layout learnt.
    """

    def __init__(self, known_names: frozenset[str] | None = None) -> None:
        self._known_names = known_names
        self._layout: CdrLayout | None = None
        self.fast_reads = 0  # messages read straight from their bytes
        self._names: tuple[str, ...] = ()
        self._splits = (0, 0)  # the values are position | velocity | effort

    def sample(self, data: bytes) -> JointStateSample:
        stamp, names, position, velocity, effort = self._decode(data, require_positions=False)
        n = len(names)
        return physical(JointStateSample(stamp_s=stamp, names=names, position_rad=position,
                                         velocity_radps=velocity if len(velocity) else np.zeros(n),
                                         effort_nm=effort if len(effort) else np.zeros(n)))

    def command(self, data: bytes) -> JointCommand:
        """As joint_command: positions required, velocities optional (empty = zero), efforts ignored."""
        stamp, names, position, velocity, _ = self._decode(data, require_positions=True)
        return physical(JointCommand(stamp_s=stamp, names=names, position_rad=position,
                                     velocity_radps=velocity if len(velocity) else np.zeros(len(names))))

    def _decode(self, data: bytes, require_positions: bool) -> tuple[float, tuple[str, ...], np.ndarray, np.ndarray,
                                                                      np.ndarray]:
        decoded = self._layout.decode(data) if self._layout is not None else None
        if decoded is None:
            msg = deserialize(data, JointState)
            sample = joint_command(msg, self._known_names or frozenset(msg.name)) if require_positions else \
                joint_state(msg, self._known_names)
            self._learn(msg)
            return (sample.stamp_s, sample.names, sample.position_rad, np.asarray(msg.velocity, dtype=float),
                    np.asarray(msg.effort, dtype=float))
        self.fast_reads += 1
        stamp, values = decoded
        p, v = self._splits
        return float(stamp or 0.0), self._names, values[:p], values[p:v], values[v:]

    def _learn(self, msg: JointState) -> None:
        names, frame_id = list(msg.name), msg.header.frame_id
        p, v, e = len(msg.position), len(msg.velocity), len(msg.effort)

        def build(stamp_s: float, values: np.ndarray) -> JointState:
            out = JointState(name=names, position=values[:p].tolist(), velocity=values[p:p + v].tolist(),
                             effort=values[p + v:].tolist())
            out.header.frame_id = frame_id
            out.header.stamp.sec, out.header.stamp.nanosec = sec_nanosec(stamp_s)
            return out

        try:
            self._layout = CdrLayout(build, p + v + e)
        except ValueError:  # a layout CdrLayout cannot learn (e.g. repeated values): every message deserialised
            self._layout = None
        self._names, self._splits = tuple(names), (p, p + v)


class RawImu:
    """Serialised Imu messages -> ImuSample: the layout of the last accepted message (its frame) is read straight
    from the bytes; any other message is deserialised and checked as usual and its layout learnt."""

    def __init__(self) -> None:
        self._layout: CdrLayout | None = None
        self._frame: str | None = None
        self.fast_reads = 0  # messages read straight from their bytes

    def sample(self, data: bytes) -> ImuSample:
        decoded = self._layout.decode(data) if self._layout is not None else None
        if decoded is None:
            msg = deserialize(data, Imu)
            sample = imu(msg)
            if msg.header.frame_id != self._frame:  # else another layout of that frame (covariances): keep ours
                self._layout, self._frame = to_msg.imu_layout(msg.header.frame_id), msg.header.frame_id
            return sample
        self.fast_reads += 1
        stamp, values = decoded
        return physical(ImuSample(stamp_s=float(stamp or 0.0), orientation_xyzw=values[:4],
                                  angular_velocity_radps=values[4:7], linear_acceleration_mps2=values[7:]))


class RawControllerReference:
    """Serialised /com_planner/reference -> ControllerReference: the planner's layout
    (to_msg.planner_reference_layout) is read straight from the bytes; any other message is deserialised and
    checked (controller_reference). Both paths accept and reject the same messages: the values the controller
    uses are checked by ControllerReference itself, the others (e.g. the accelerations) by neither."""

    def __init__(self) -> None:
        self._layout: CdrLayout | None = None
        self._frame: str | None = None
        self.fast_reads = 0  # messages read straight from their bytes

    def reference(self, data: bytes, in_contact: dict[str, bool] | None = None) -> ControllerReference:
        decoded = self._layout.decode(data) if self._layout is not None else None
        if decoded is None:
            msg = deserialize(data, MultiDOFJointTrajectory)
            reference = controller_reference(msg, in_contact)
            if msg.header.frame_id != self._frame:
                self._layout, self._frame = to_msg.planner_reference_layout(msg.header.frame_id), msg.header.frame_id
            return reference
        self.fast_reads += 1
        stamp, values = decoded
        n = len(REFERENCE_ENTRIES)  # poses (xyz, xyzw) then velocity twists (linear, angular), in entry order
        poses, twists = values[:7 * n].reshape(n, 7), values[7 * n:13 * n].reshape(n, 6)
        entry = {name: i for i, name in enumerate(REFERENCE_ENTRIES)}
        return physical(ControllerReference(
            stamp_s=float(stamp or 0.0),
            com_position_m=poses[entry["com"], :3],
            com_velocity_mps=twists[entry["com"], :3],
            pelvis_orientation_xyzw=poses[entry["pelvis"], 3:],
            pelvis_angular_velocity_radps=twists[entry["pelvis"], 3:],
            foot_position_m={leg: poses[entry[f"foot_{leg}"], :3] for leg in FOOT_KEYS},
            foot_velocity_mps={leg: twists[entry[f"foot_{leg}"], :3] for leg in FOOT_KEYS},
            in_contact=dict(in_contact) if in_contact is not None else dict.fromkeys(FOOT_KEYS, True),
        ))


class _LearntLayout:
    """Reads a message straight from its bytes in the layout learnt from the last accepted message's frames
    (`make_layout(*frames)`); any other message is deserialised and checked by the caller, which then `learn`s."""

    def __init__(self, make_layout: Callable[..., CdrLayout]) -> None:
        self._make_layout = make_layout
        self._layout: CdrLayout | None = None
        self._frames: tuple[str, ...] | None = None
        self.fast_reads = 0  # messages read straight from their bytes

    def fast(self, data: bytes) -> tuple[float, np.ndarray] | None:
        decoded = self._layout.decode(data) if self._layout is not None else None
        if decoded is None:
            return None
        self.fast_reads += 1
        return float(decoded[0] or 0.0), decoded[1]

    def learn(self, frames: tuple[str, ...]) -> None:
        if frames != self._frames:  # else another layout of those frames (e.g. covariances): keep ours
            self._layout, self._frames = self._make_layout(*frames), frames


class RawOdometry(_LearntLayout):
    """Serialised Odometry -> (header stamp [s], pose (7,) as `pose` gives it), in to_msg.odometry_layout of its
    frames. Deserialising an Odometry into Python costs ~65 us, the layout ~3 us."""

    def __init__(self) -> None:
        super().__init__(to_msg.odometry_layout)

    def stamped_pose(self, data: bytes) -> tuple[float, np.ndarray]:
        fast = self.fast(data)
        if fast is not None:
            return fast[0], checked_pose(fast[1][:7])
        msg = deserialize(data, Odometry)
        result = stamp_s(msg.header.stamp), pose(msg.pose.pose)
        self.learn((msg.header.frame_id, msg.child_frame_id))
        return result


class RawXyz(_LearntLayout):
    """Serialised PointStamped or Vector3Stamped -> (header stamp [s], (3,) as `vector3` gives it), the same way
    as RawOdometry (to_msg.xyz_layout of its frame)."""

    def __init__(self, msg_type: type[PointStamped] | type[Vector3Stamped]) -> None:
        convert = to_msg.point_stamped if msg_type is PointStamped else to_msg.vector3_stamped
        super().__init__(lambda frame: to_msg.xyz_layout(convert, frame))
        self._type = msg_type

    def stamped_xyz(self, data: bytes) -> tuple[float, np.ndarray]:
        fast = self.fast(data)
        if fast is not None:
            if not np.all(np.isfinite(fast[1])):
                raise InputError("vector contains NaN or inf")
            return fast[0], bounded(fast[1], "vector")
        msg = deserialize(data, self._type)
        result = stamp_s(msg.header.stamp), vector3(msg.point if self._type is PointStamped else msg.vector)
        self.learn((msg.header.frame_id,))
        return result


def deserialize(data: bytes, msg_type: type) -> Any:
    """rclpy's deserialiser; bytes it cannot read raise InputError."""
    try:
        return deserialize_message(data, msg_type)
    except Exception as err:  # the C extension raises several kinds for bytes it cannot read
        raise InputError(f"cannot deserialise {len(data)} bytes as {msg_type.__name__}: {err}") from err


def joint_positions(sample: JointStateSample, joint_names: tuple[str, ...]) -> np.ndarray:
    """Positions (n,) in `joint_names` order; every one of those joints must be in the sample."""
    if sample.names == joint_names:
        return sample.position_rad
    unknown = sorted(set(sample.names) - set(joint_names))
    if unknown:
        raise InputError(f"unknown joint names {unknown[:5]}")
    if len(sample.names) != len(joint_names):
        missing = sorted(set(joint_names) - set(sample.names))
        raise InputError(f"joint state lacks {len(missing)} joints, e.g. {missing[:3]}")
    lookup = {name: i for i, name in enumerate(sample.names)}
    return sample.position_rad[[lookup[name] for name in joint_names]]


def velocity_command(msg: Twist, stamp_s: float) -> VelocityCommand:
    """/cmd_vel (body frame: linear.x forward, linear.y left, angular.z yaw rate) received at `stamp_s`."""
    command = VelocityCommand(stamp_s=stamp_s, vx_mps=msg.linear.x, vy_mps=msg.linear.y, yaw_rate_radps=msg.angular.z)
    bounded(np.array([command.vx_mps, command.vy_mps, command.yaw_rate_radps]), "velocity command")
    return command


def _check_names(names: tuple[str, ...], known_names: frozenset[str] | None) -> None:
    if not names:
        raise InputError("no joint names")
    if known_names is not None:
        unknown = [n for n in names if n not in known_names]
        if unknown:
            raise InputError(f"unknown joint names {unknown[:5]}")
