"""The raw (CDR bytes) paths equal the ordinary ones: fixed-layout encoding and decoding, the driver's lazy judging."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from centauro_payload_walk.analysis.run_log import RunLog
from centauro_payload_walk.contract import FOOT_KEYS
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.cdr_layout import CdrLayout
from centauro_payload_walk.sensor_samples import ImuSample, JointStateSample

NAMES = ("j_wheel_1", "hip_yaw_1", "knee_pitch_1", "torso_yaw")
rng = np.random.default_rng(7)


def _joint_state(stamp_s: float, x: np.ndarray) -> JointState:
    n = len(NAMES)
    return to_msg.joint_state(JointStateSample(stamp_s, NAMES, x[:n], x[n:2 * n], x[2 * n:]))


def _odometry(stamp_s: float, x: np.ndarray) -> Odometry:
    return to_msg.odometry(stamp_s, "world", "pelvis", x[:3], x[3:7], x[7:10], x[10:])


@pytest.mark.parametrize(("build", "n", "msg_type"), [
    (_joint_state, 3 * len(NAMES), JointState),
    (_odometry, 13, Odometry),
    (lambda t, x: to_msg.point_stamped(t, "world", x), 3, PointStamped),
])
def test_layout_encodes_and_decodes_what_the_serialiser_does(build, n, msg_type) -> None:  # type: ignore[no-untyped-def]
    layout = CdrLayout(build, n)
    for stamp_s in (0.0, 0.005, 12.345, 1234.56789):
        values = rng.normal(size=n)
        reference = serialize_message(build(stamp_s, values))
        encoded = layout.encode(stamp_s, values)
        assert len(encoded) <= len(reference)  # the serialiser may leave bytes of its size estimate at the end
        assert deserialize_message(encoded, msg_type) == build(stamp_s, values)
        for data in (encoded, reference):  # the serialiser's own bytes (arbitrary padding) decode too
            decoded = layout.decode(data)
            assert decoded is not None
            assert decoded[0] == pytest.approx(stamp_s, abs=1e-9)
            np.testing.assert_array_equal(decoded[1], values)


def test_layout_refuses_other_messages_and_converters_that_compute() -> None:
    layout = CdrLayout(lambda t, x: to_msg.point_stamped(t, "world", x), 3)
    other_frame = serialize_message(to_msg.point_stamped(1.0, "pelvi", np.ones(3)))  # same length, other bytes
    assert len(other_frame) == layout.size and layout.decode(other_frame) is None
    assert layout.decode(serialize_message(to_msg.point_stamped(1.0, "odom", np.ones(3)))) is None
    assert layout.decode(b"\x00\x01\x00\x00") is None
    with pytest.raises(ValueError, match="value slot"):
        CdrLayout(lambda t, x: to_msg.point_stamped(t, "world", 2.0 * x), 3)


def test_driver_judges_raw_samples_as_it_judged_messages() -> None:
    """JudgedSamples over raw CDR = the RunLog the typed subscriptions built: fast path, generic path, malformed,
    decoded in chunks smaller than the run."""
    from centauro_payload_walk.ros.judged_samples import JUDGED_TOPICS, JudgedSamples

    raw: dict[str, list[tuple[float, bytes]]] = {}
    expected = RunLog()
    for tick in range(5):
        t = 0.005 * tick
        com = rng.normal(size=3)
        odom = np.concatenate([rng.normal(size=3), [0.0, 0.0, 0.6, 0.8], rng.normal(size=6)])
        polygon = [rng.normal(size=3) for _ in range(3 + tick % 2)]
        messages = {
            "gt_com": to_msg.point_stamped(t, "world", com),
            "est_com": to_msg.point_stamped(t, "odom", com),  # not the contract's frame: the generic path
            "gt_odom": _odometry(t, odom),
            "gt_support_polygon": to_msg.polygon_stamped(t, "world", polygon),
            "gt_non_foot_contacts": to_msg.uint32(tick),
            "gt_payload_mass": to_msg.float64_multi_array([10.0, 2.5 * tick]),
        }
        for key, msg in messages.items():
            raw.setdefault(key, []).append((t + 0.001, serialize_message(msg)))
        stamp_s = from_msg.stamp_s(messages["gt_com"].header.stamp)  # what the typed subscriptions logged
        expected.add("gt_com", stamp_s, com)
        expected.add("est_com", stamp_s, com)
        expected.add("gt_odom", stamp_s, odom[:7])
        expected.add_polygon(stamp_s, np.array(polygon, dtype=np.float32).astype(float))
        expected.add("gt_non_foot_contacts", t + 0.001, [tick])  # no header: the arrival time
        expected.add("gt_payload_mass", t + 0.001, [10.0, 2.5 * tick])
    raw["gt_com"].append((1.0, b"\x00\x01\x00\x00\x01"))
    assert set(raw) <= set(JUDGED_TOPICS)
    judged = JudgedSamples(chunk=2)
    for key, samples in raw.items():
        for arrived_s, data in samples:
            judged.add(key, arrived_s, data)
    log = judged.flush()
    assert judged.malformed == 1
    got, want = log.run_data("raw"), expected.run_data("typed")
    assert set(got.series) == set(want.series) == set(raw) - {"gt_support_polygon"}
    for key, series in want.series.items():
        np.testing.assert_array_equal(got.series[key].stamp_s, series.stamp_s)
        np.testing.assert_array_equal(got.series[key].values, series.values)
    assert got.support_polygon is not None and want.support_polygon is not None
    for a, b in zip(got.support_polygon.vertices, want.support_polygon.vertices, strict=True):
        np.testing.assert_array_equal(a, b)


def test_raw_joint_states_and_imu_equal_the_typed_converters() -> None:
    """Fast path (the layout of the last message), generic path (a new layout) and malformed input."""
    decoder, commands, imus = from_msg.RawJointStates(frozenset(NAMES)), from_msg.RawJointStates(frozenset(NAMES)), \
        from_msg.RawImu()
    n = len(NAMES)
    for tick in range(4):
        msg = _joint_state(0.005 * tick, rng.normal(size=3 * n))
        if tick == 2:  # another layout: velocities and efforts left out (zero), another frame
            msg.velocity, msg.effort, msg.header.frame_id = [], [], "base"
        sample, typed = decoder.sample(serialize_message(msg)), from_msg.joint_state(msg, frozenset(NAMES))
        assert sample.stamp_s == typed.stamp_s and sample.names == typed.names
        for field in ("position_rad", "velocity_radps", "effort_nm"):
            np.testing.assert_array_equal(getattr(sample, field), getattr(typed, field))
        command, typed_command = commands.command(serialize_message(msg)), from_msg.joint_command(msg, frozenset(NAMES))
        np.testing.assert_array_equal(command.position_rad, typed_command.position_rad)
        np.testing.assert_array_equal(command.velocity_radps, typed_command.velocity_radps)
        imu = ImuSample(0.005 * tick, np.array([0.0, 0.0, 0.6, 0.8]), rng.normal(size=3), rng.normal(size=3))
        imu_msg = to_msg.imu(imu, "imu_link")
        raw_imu, typed_imu = imus.sample(serialize_message(imu_msg)), from_msg.imu(imu_msg)
        assert raw_imu.stamp_s == typed_imu.stamp_s
        np.testing.assert_array_equal(raw_imu.angular_velocity_radps, typed_imu.angular_velocity_radps)
    bad = _joint_state(1.0, rng.normal(size=3 * n))
    bad.position[1] = np.nan  # same layout as the last message: rejected on the fast path too
    with pytest.raises(InputError):
        decoder.sample(serialize_message(bad))
    unknown = JointState(name=["nope"], position=[0.0])
    for data in (serialize_message(unknown), b"\x00\x01\x00\x00\x05"):
        with pytest.raises(InputError):
            decoder.sample(data)
    with pytest.raises(InputError):
        imus.sample(b"\x00\x01")


def test_raw_odometry_and_xyz_equal_the_typed_converters() -> None:
    """The planner's raw inputs: fast path (the layout of the last message), generic path (other frames or
    covariances), and the same rejections on both (NaN, a non-unit quaternion, bytes that are no message)."""
    odometries, offsets = from_msg.RawOdometry(), from_msg.RawXyz(Vector3Stamped)
    for tick in range(4):
        x = rng.normal(size=13)
        x[3:7] /= np.linalg.norm(x[3:7])
        msg = _odometry(0.01 * tick, x)
        if tick == 2:  # another layout of the same frames: read the generic way, our layout kept
            msg.pose.covariance[0] = 0.5
        stamp, pose = odometries.stamped_pose(serialize_message(msg))
        assert stamp == from_msg.stamp_s(msg.header.stamp)
        np.testing.assert_array_equal(pose, from_msg.pose(msg.pose.pose))
        vector = to_msg.vector3_stamped(0.01 * tick, "world" if tick != 1 else "odom", x[:3])
        stamp, xyz = offsets.stamped_xyz(serialize_message(vector))
        assert stamp == from_msg.stamp_s(vector.header.stamp)
        np.testing.assert_array_equal(xyz, from_msg.vector3(vector.vector))
    assert odometries.fast_reads == 2 and offsets.fast_reads == 1  # ticks 1 and 3; tick 3 only (a frame came back)
    for broken in ("nan", "quaternion"):
        x = np.r_[rng.normal(size=3), 0.0, 0.0, 0.0, 1.0, np.zeros(6)]
        x[[1] if broken == "nan" else [6]] = np.nan if broken == "nan" else 2.0
        for data in (serialize_message(_odometry(1.0, x)),):  # the fast path: same layout as the last message
            with pytest.raises(InputError):
                odometries.stamped_pose(data)
            with pytest.raises(InputError):
                from_msg.pose(_odometry(1.0, x).pose.pose)
    with pytest.raises(InputError):
        offsets.stamped_xyz(serialize_message(to_msg.vector3_stamped(1.0, "world", np.array([0.0, np.inf, 0.0]))))
    for data in (b"\x00\x01\x00\x00\x05", b"\x00\x01"):
        with pytest.raises(InputError):
            odometries.stamped_pose(data)
        with pytest.raises(InputError):
            offsets.stamped_xyz(data)


def test_driver_judges_what_the_analysis_reads_without_the_true_contact_forces() -> None:
    from centauro_payload_walk.analysis.run_data import POLYGON_KEY, SERIES_KEYS
    from centauro_payload_walk.ros.judged_samples import JUDGED_TOPICS, NOT_JUDGED_LIVE

    assert set(JUDGED_TOPICS) <= {*SERIES_KEYS, POLYGON_KEY}
    assert set(NOT_JUDGED_LIVE) == {f"gt_contact_force_{leg}" for leg in FOOT_KEYS}
    assert not set(NOT_JUDGED_LIVE) & set(JUDGED_TOPICS)


@pytest.mark.parametrize("value", [1e300, -1e7, 1e308])
def test_a_finite_but_absurd_value_is_refused_on_both_paths(value: float) -> None:
    """A number larger in magnitude than from_msg.MAX_ABS_VALUE (1e6: no measurement or command of the robot comes
    near it) is refused with its reason by the typed converters and on the raw fast path (the layout of the last
    message) alike; up to the bound it is taken. Before, 1e308 efforts reached the estimator core and overflowed."""
    n = len(NAMES)
    decoder, odometries, offsets = from_msg.RawJointStates(frozenset(NAMES)), from_msg.RawOdometry(), \
        from_msg.RawXyz(Vector3Stamped)
    x = rng.normal(size=3 * n)
    decoder.sample(serialize_message(_joint_state(0.0, x)))  # learns the layout
    pose = np.r_[rng.normal(size=3), 0.0, 0.0, 0.0, 1.0, np.zeros(6)]
    odometries.stamped_pose(serialize_message(_odometry(0.0, pose)))
    offsets.stamped_xyz(serialize_message(to_msg.vector3_stamped(0.0, "world", pose[:3])))
    for index in (1, n + 1, 2 * n + 1):  # a position, a velocity, an effort
        bad = x.copy()
        bad[index] = value
        msg = _joint_state(0.005, bad)
        with pytest.raises(InputError, match="not physical"):
            decoder.sample(serialize_message(msg))
        with pytest.raises(InputError, match="not physical"):
            from_msg.joint_state(msg, frozenset(NAMES))
        if index < 2 * n:  # a command's efforts are not read
            with pytest.raises(InputError, match="not physical"):
                from_msg.joint_command(msg, frozenset(NAMES))
    far = pose.copy()
    far[0] = value
    with pytest.raises(InputError, match="not physical"):
        odometries.stamped_pose(serialize_message(_odometry(0.01, far)))
    with pytest.raises(InputError, match="not physical"):
        offsets.stamped_xyz(serialize_message(to_msg.vector3_stamped(0.01, "world", far[:3])))
    assert (decoder.fast_reads, odometries.fast_reads, offsets.fast_reads) == (3, 1, 1)  # refused on the fast path
    edge = x.copy()
    edge[2 * n + 1] = from_msg.MAX_ABS_VALUE
    assert decoder.sample(serialize_message(_joint_state(0.01, edge))).effort_nm[1] == from_msg.MAX_ABS_VALUE
