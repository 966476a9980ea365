"""sim_bridge over real DDS in lockstep with a stand commander (tier 2)."""

from __future__ import annotations

import functools
import math

import numpy as np
import pinocchio as pin
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt32

from centauro_payload_walk.contract import FOOT_KEYS, topic, topic_name
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import GRAVITY_MPS2, HAND_FRAMES, load_robot_model
from centauro_payload_walk.ros.from_msg import header_stamp_s
from centauro_payload_walk.ros.stand_commander_node import StandCommander
from sim_bridge.bridge_node import SimBridgeNode
from sim_bridge.command_latency import MAX_LATENCY_TICKS
from sim_bridge.lockstep import COMMAND
from sim_bridge.simulation import THINNED_GROUND_TRUTH_KEYS


class Recorder(Node):
    """Keeps what the bridge publishes, keyed by sim time."""

    def __init__(self) -> None:
        super().__init__("bridge_test_recorder")
        self.joint_stamps: list[float] = []
        self.joint_states: list[JointState] = []
        self.com: list[tuple[float, np.ndarray]] = []
        self.odom: list[tuple[float, np.ndarray]] = []
        self.forces: dict[str, list[tuple[float, float]]] = {leg: [] for leg in FOOT_KEYS}
        self.non_foot: list[int] = []
        self.diagnostics: list[dict[str, str]] = []
        self.create_subscription(JointState, topic_name("joint_states"), self._on_joints, 100)
        self.create_subscription(PointStamped, topic_name("gt_com"), self._on_com, 100)
        self.create_subscription(Odometry, topic_name("gt_odom"), self._on_odom, 100)
        self.create_subscription(UInt32, topic_name("gt_non_foot_contacts"),
                                 lambda m: self.non_foot.append(m.data), 100)
        for leg in FOOT_KEYS:
            self.create_subscription(WrenchStamped, topic_name(f"gt_contact_force_{leg}"),
                                     lambda m, leg=leg: self.forces[leg].append((_t(m), m.wrench.force.z)), 100)
        self.create_subscription(DiagnosticArray, topic_name("diagnostics"), self._on_diagnostics, 10)
        self.command_publisher = self.create_publisher(JointState, topic_name("joint_command"), 10)

    def _on_joints(self, msg: JointState) -> None:
        self.joint_stamps.append(_t(msg))
        self.joint_states.append(msg)

    def _on_com(self, msg: PointStamped) -> None:
        self.com.append((_t(msg), np.array([msg.point.x, msg.point.y, msg.point.z])))

    def _on_odom(self, msg: Odometry) -> None:
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        self.odom.append((_t(msg), np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w])))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith("sim_bridge"):
                self.diagnostics.append({kv.key: kv.value for kv in status.values})

    def latest_time(self) -> float:
        return self.joint_stamps[-1] if self.joint_stamps else -1.0


def _t(msg: object) -> float:
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return stamp.sec + 1e-9 * stamp.nanosec


@pytest.fixture
def bridge_graph(spinner):  # type: ignore[no-untyped-def]
    bridge = spinner.add(SimBridgeNode(parameter_overrides=[Parameter("command_timeout", value=0.2),
                                                          Parameter("lockstep_outputs", value=[COMMAND])]))
    recorder = spinner.add(Recorder())
    commander = spinner.add(StandCommander())
    client = AsyncParameterClient(recorder, "sim_bridge")
    assert client.wait_for_services(timeout_sec=10.0)
    return bridge, recorder, commander, client


def test_standing_with_payload_lockstep(bridge_graph, spinner) -> None:  # type: ignore[no-untyped-def]
    _bridge, recorder, _commander, client = bridge_graph
    robot = load_robot_model()
    spinner.wait_for(lambda: recorder.latest_time() >= 1.0, 60.0, "1 s of sim time")

    # Payload-free CoM and configuration at t ~ 1 s, then add 2 x 10 kg through the parameter service.
    t_before, com_before = recorder.com[-1]
    q_before = _configuration(robot, recorder, t_before)
    results = spinner.set_parameters(client, payload_mass_left=10.0, payload_mass_right=10.0)
    assert all(r.successful for r in results)
    t_added = recorder.latest_time()
    spinner.wait_for(lambda: recorder.latest_time() >= t_added + 10.0, 120.0, "10 s of sim time with payload")

    # Point masses at the hand frames, as pinocchio predicts them at the measured configuration.
    t_check = recorder.latest_time() - 0.5
    q = _configuration(robot, recorder, t_check)
    data = robot.model.createData()
    com_nominal = pin.centerOfMass(robot.model, data, q)
    pin.framesForwardKinematics(robot.model, data, q)
    hands = sum(data.oMf[robot.frame_id(f)].translation for f in HAND_FRAMES.values())
    predicted = (robot.total_mass_kg * com_nominal + 10.0 * hands) / (robot.total_mass_kg + 20.0)
    com_after = _at(recorder.com, t_check)
    np.testing.assert_allclose(com_after, predicted, atol=5e-3)
    assert com_after[0] - com_before[0] > 0.03  # forward

    # Pelvis height within 2 cm of the start; no contact but the feet.
    start_height = recorder.odom[0][1][2]
    heights = np.array([p[2] for t, p in recorder.odom if t >= t_added])
    assert np.max(np.abs(heights - start_height)) < 0.02
    assert max(recorder.non_foot) == 0

    # 200 joint states per sim second (+-1), counted by stamp over whole seconds.
    stamps = np.array(recorder.joint_stamps)
    for second in range(2, 6):
        count = int(np.sum((stamps >= t_added + second) & (stamps < t_added + second + 1)))
        assert abs(count - 200) <= 1, (second, count)

    # Vertical ground reaction forces carry the total weight (2 %).
    total = sum(_at(recorder.forces[leg], t_check) for leg in FOOT_KEYS)
    assert total == pytest.approx((robot.total_mass_kg + 20.0) * GRAVITY_MPS2, rel=0.02)
    assert q_before is not None


def test_bad_commands_and_parameters_are_rejected(bridge_graph, spinner) -> None:  # type: ignore[no-untyped-def]
    bridge, recorder, _commander, client = bridge_graph
    spinner.wait_for(lambda: recorder.latest_time() >= 0.2, 60.0, "sim running")
    names = ["knee_pitch_1", "knee_pitch_2"]
    bad = [
        JointState(name=["no_such_joint"], position=[0.0]),
        JointState(name=names, position=[0.1, math.nan]),
        JointState(name=names, position=[0.1]),
        JointState(name=names, position=[0.1, 0.2], velocity=[math.inf, 0.0]),
    ]
    for msg in bad:
        recorder.command_publisher.publish(msg)
    spinner.wait_for(lambda: bridge.diagnostics.stats.rejected_inputs >= 4, 10.0, "4 rejected commands")
    progressed = recorder.latest_time()
    spinner.wait_for(lambda: recorder.latest_time() > progressed + 0.5, 30.0, "sim still running")
    spinner.wait_for(lambda: any(d.get("rejected_inputs") == "4" for d in recorder.diagnostics), 5.0,
                     "rejections on /diagnostics")

    results = spinner.set_parameters(client, payload_mass_left=40.0)
    assert not results[0].successful
    results = spinner.set_parameters(client, atomic=True, payload_mass_left=5.0, control_period=0.0055)  # both rejected
    assert not results[0].successful and "control_period" in results[0].reason
    assert bridge.sim.payload_mass_kg == (0.0, 0.0)
    assert bridge.get_parameter("payload_mass_left").value == 0.0
    descriptor = bridge.describe_parameter("payload_mass_left")
    assert descriptor.type == ParameterType.PARAMETER_DOUBLE
    assert descriptor.floating_point_range[0].to_value == 30.0
    for latency in (MAX_LATENCY_TICKS + 1, 1):  # out of range, and read-only (the controller read it at start too)
        results = spinner.set_parameters(client, command_latency_ticks=latency)
        assert not results[0].successful and bridge.get_parameter("command_latency_ticks").value == 0
    assert bridge.describe_parameter("command_latency_ticks").integer_range[0].to_value == MAX_LATENCY_TICKS
    round_trip = bridge._diagnostic_values()  # the stand commander answered every tick: the loop's round trip
    assert 0.0 < round_trip["command_round_trip_p50_ms"] <= round_trip["command_round_trip_p99_ms"]


def _at(series: list, t: float):  # type: ignore[no-untyped-def]
    return min(series, key=lambda item: abs(item[0] - t))[1]


def _configuration(robot, recorder: Recorder, t: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    pose = _at(recorder.odom, t)
    joints = min(recorder.joint_states, key=lambda m: abs(_t(m) - t))
    positions = dict(zip(joints.name, joints.position))
    return np.concatenate([pose, [positions[n] for n in robot.joint_names]])


class FakeEstimator(Node):
    """Answers every 10 ms tick with /com_estimator/com_offset stamped for it, while `alive`."""

    def __init__(self) -> None:
        super().__init__("bridge_test_fake_estimator")
        self.alive = True
        self.answered: list[float] = []
        self._publisher = self.create_publisher(Vector3Stamped, topic_name("est_com_offset"), 10)
        self.create_subscription(JointState, topic_name("joint_states"), self._on_joints, 10)

    def _on_joints(self, msg: JointState) -> None:
        t = _t(msg)
        if self.alive and round(t / 0.005) % 2 == 0 and (not self.answered or t > self.answered[-1]):
            self._publisher.publish(Vector3Stamped(header=msg.header))
            self.answered.append(t)


def test_lockstep_waits_for_an_awaited_output_and_goes_on_without_a_silent_one(spinner) -> None:  # type: ignore[no-untyped-def]
    estimator = spinner.add(FakeEstimator())
    spinner.add(StandCommander())
    bridge = spinner.add(SimBridgeNode(parameter_overrides=[
        Parameter("command_timeout", value=1.0), Parameter("lockstep_outputs", value=[COMMAND, "est_com_offset"])]))
    spinner.wait_for(lambda: bridge.sim.time_s >= 0.5, 60.0, "0.5 s of sim time")
    # every 10 ms tick was answered before the next one went out: no tick stepped without the estimate
    answered = np.array(estimator.answered)
    assert np.allclose(np.diff(answered[answered <= 0.45]), 0.01)
    assert bridge._barrier.outputs["est_com_offset"].misses == 0

    estimator.alive = False  # the estimator goes silent: one timeout, then the simulator no longer waits
    silent_at = bridge.sim.time_s
    spinner.wait_for(lambda: bridge.sim.time_s >= silent_at + 0.5, 30.0, "sim time goes on without the estimate")
    output = bridge._barrier.outputs["est_com_offset"]
    assert not output.present and output.misses == 1
    assert bridge._diagnostic_values()["absent_est_com_offset"] is True

    estimator.alive = True  # back: waited for again
    spinner.wait_for(lambda: output.present, 10.0, "estimator present again")
    back_at = bridge.sim.time_s
    spinner.wait_for(lambda: bridge.sim.time_s >= back_at + 0.3, 30.0, "sim time with the estimator back")
    assert output.misses == 1 and bridge.missed_ticks == 0


def test_header_stamp_is_read_from_the_raw_bytes() -> None:
    from rclpy.serialization import serialize_message

    msg = Vector3Stamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 12, 345_000_000, "world"
    assert header_stamp_s(serialize_message(msg)) == pytest.approx(12.345, abs=1e-9)
    with pytest.raises(InputError):
        header_stamp_s(b"\x00\x07")


PER_TICK_TRUTH = ("gt_cop", "gt_zmp", "gt_support_polygon")  # and gt_non_foot_contacts (no header): every tick


class GroundTruthProbe(Node):
    """Raw subscriptions to every ground-truth topic: the header stamps of the stamped ones, a count of all."""

    def __init__(self) -> None:
        import importlib

        super().__init__("bridge_test_ground_truth_probe")
        keys = (*THINNED_GROUND_TRUTH_KEYS, *PER_TICK_TRUTH, "gt_non_foot_contacts")
        self.stamps: dict[str, list[float]] = {key: [] for key in keys}
        self.counts = dict.fromkeys(keys, 0)
        self.joint_stamps: list[float] = []
        for key in keys:
            package, _, name = topic(key).type.split("/")
            msg_type = getattr(importlib.import_module(f"{package}.msg"), name)
            self.create_subscription(msg_type, topic_name(key), functools.partial(self._on_truth, key), 100, raw=True)
        self.create_subscription(JointState, topic_name("joint_states"), lambda m: self.joint_stamps.append(_t(m)),
                                 100)

    def _on_truth(self, key: str, data: bytes) -> None:
        self.counts[key] += 1
        if key not in ("gt_payload_mass", "gt_non_foot_contacts"):  # the two without a header
            self.stamps[key].append(header_stamp_s(data))

    def ticks_since(self, t_s: float, keys: tuple[str, ...] = THINNED_GROUND_TRUTH_KEYS) -> np.ndarray:
        """The ticks (stamp / 5 ms) after t_s of the stamped topics of `keys`."""
        stamps = np.array([t for key in keys for t in self.stamps.get(key, []) if t > t_s])
        return np.unique(np.round(stamps / 0.005).astype(int))


def test_ground_truth_rate_thins_the_ground_truth_it_names_and_rejects_a_rate_off_the_tick_grid(spinner) -> None:  # type: ignore[no-untyped-def]
    bridge = spinner.add(SimBridgeNode(parameter_overrides=[Parameter("lockstep", value=False)]))
    probe = spinner.add(GroundTruthProbe())
    client = AsyncParameterClient(probe, "sim_bridge")
    assert client.wait_for_services(timeout_sec=10.0)
    spinner.wait_for(lambda: all(n >= 10 for n in probe.counts.values()), 60.0, "every ground-truth topic")
    # the default (config/sim_bridge.yaml) 100 Hz: every other tick, on the estimator's 10 ms grid; the rest and the
    # sensors every tick
    assert bridge.get_parameter("ground_truth_rate_hz").value == 100.0
    ticks = probe.ticks_since(0.0)
    assert len(ticks) >= 10 and set(ticks % 2) == {0} and set(np.diff(ticks)) == {2}
    assert set(np.diff(probe.ticks_since(0.0, PER_TICK_TRUTH))) == {1}
    assert probe.counts["gt_non_foot_contacts"] > 1.5 * probe.counts["gt_payload_mass"]

    for rate in (30.0, 300.0, 1001.0):  # off the tick grid, above the control rate, out of the range
        results = spinner.set_parameters(client, ground_truth_rate_hz=rate)
        assert not results[0].successful and "ground_truth_rate_hz" in results[0].reason, results[0].reason
    assert "200 Hz divided by a whole number" in spinner.set_parameters(client, ground_truth_rate_hz=30.0)[0].reason
    assert bridge.get_parameter("ground_truth_rate_hz").value == 100.0  # unchanged, and so is what it publishes
    since = probe.joint_stamps[-1]
    spinner.wait_for(lambda: len(probe.ticks_since(since)) >= 10, 30.0, "ground truth after the rejections")
    assert set(np.diff(probe.ticks_since(since))) == {2}

    assert spinner.set_parameters(client, ground_truth_rate_hz=200.0)[0].successful
    since = probe.joint_stamps[-1] + 0.01
    spinner.wait_for(lambda: len(probe.ticks_since(since)) >= 10, 30.0, "ground truth at 200 Hz")
    assert set(np.diff(probe.ticks_since(since))) == {1}

    assert spinner.set_parameters(client, ground_truth_rate_hz=0.0)[0].successful  # off
    off_at = probe.joint_stamps[-1] + 0.01
    spinner.wait_for(lambda: probe.joint_stamps[-1] > off_at + 0.2, 30.0, "0.2 s of sim time")
    assert len(probe.ticks_since(off_at)) == 0 and len(probe.ticks_since(off_at, PER_TICK_TRUTH)) > 0
