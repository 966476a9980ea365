"""whole_body_controller node over real DDS: parameters, hold and bad input alone; closed loop with sim_bridge.

Closed loop: sim_bridge (lockstep) + the controller node + a test node that publishes /com_planner/reference
(no planner), all in this process. Errors are measured on the bridge's ground-truth topics.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from controller_scenarios import ARM_POSE_2, hand_positions_in_pelvis, standing_reference
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PolygonStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from centauro_payload_walk.contract import topic_name
from centauro_payload_walk.controller.whole_body_controller import ARM_TARGET_JOINTS
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.ros import to_msg
from centauro_payload_walk.ros.whole_body_controller_node import WholeBodyControllerNode

SWAY_M, SWAY_HZ, SETTLE_S = 0.03, 0.2, 0.5


class Harness(Node):
    """Plays the planner (reference per joint state, optional CoM sway) and records commands and ground truth."""

    def __init__(self, sway_m: float = 0.0) -> None:
        super().__init__("controller_test_harness")
        self.sway_m = sway_m
        self.publish_references = True
        self.commands: list[JointState] = []
        self.joint_states: list[JointState] = []
        self.com: list[tuple[float, np.ndarray]] = []
        self.feet: list[tuple[float, np.ndarray]] = []  # (4, 3) contact points of the support polygon
        self.diagnostics: list[dict[str, str]] = []
        self.model_odom: list[Odometry] = []
        self.reference_publisher = self.create_publisher(MultiDOFJointTrajectory, topic_name("planner_reference"), 10)
        self.contacts_publisher = self.create_publisher(UInt8MultiArray, topic_name("planner_contacts"), 10)
        self.arm_publisher = self.create_publisher(JointState, topic_name("arm_reference"), 10)
        self.joint_publisher = self.create_publisher(JointState, topic_name("joint_states"), 10)
        self.create_subscription(JointState, topic_name("joint_command"), self.commands.append, 100)
        self.create_subscription(JointState, topic_name("joint_states"), self._on_joints, 100)
        self.create_subscription(PointStamped, topic_name("gt_com"), self._on_com, 100)
        self.create_subscription(PolygonStamped, topic_name("gt_support_polygon"), self._on_polygon, 100)
        self.create_subscription(DiagnosticArray, topic_name("diagnostics"), self._on_diagnostics, 10)
        self.create_subscription(Odometry, topic_name("wbc_model_odom"), self.model_odom.append, 100)

    def reference_at(self, t: float):  # type: ignore[no-untyped-def]
        return standing_reference(t, com_sway_m=self.sway_m, sway_hz=SWAY_HZ, sway_start_s=SETTLE_S)

    def _on_joints(self, msg: JointState) -> None:
        self.joint_states.append(msg)
        if self.publish_references:
            reference = self.reference_at(_t(msg))
            self.reference_publisher.publish(to_msg.controller_reference(reference, np.array([0.0, 0.0, 0.79])))

    def _on_com(self, msg: PointStamped) -> None:
        self.com.append((_t(msg), np.array([msg.point.x, msg.point.y, msg.point.z])))

    def _on_polygon(self, msg: PolygonStamped) -> None:
        if len(msg.polygon.points) == 4:
            self.feet.append((_t(msg), np.array([[p.x, p.y, p.z] for p in msg.polygon.points])))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith("whole_body_controller"):
                self.diagnostics.append({kv.key: kv.value for kv in status.values} | {"message": status.message})

    def latest_time(self) -> float:
        return _t(self.joint_states[-1]) if self.joint_states else -1.0


def _t(msg: object) -> float:
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return stamp.sec + 1e-9 * stamp.nanosec


def _standing_joint_state(t: float) -> JointState:
    robot = load_robot_model()
    msg = JointState(name=list(robot.joint_names), position=robot.q_standing[7:].tolist())
    msg.header.stamp = to_msg.time_msg(t)
    return msg


# --- the node alone -------------------------------------------------------------------------------------------------
def test_parameters_are_validated_and_atomic(spinner) -> None:  # type: ignore[no-untyped-def]
    node = spinner.add(WholeBodyControllerNode())
    client_node = spinner.add(Node("controller_param_client"))
    client = AsyncParameterClient(client_node, "whole_body_controller")
    assert client.wait_for_services(timeout_sec=10.0)

    def set_parameters(atomic: bool, **values: object):  # type: ignore[no-untyped-def]
        return spinner.set_parameters(client, atomic, **values)

    results = set_parameters(False, weight_upper_body=0.3, gain_com=15.0)
    assert all(r.successful for r in results)
    spinner.wait_for(lambda: node.core.config.gain_com == 15.0, 5.0, "config applied to the core")
    assert node.core.config.weight_upper_body == 0.3

    before = node.core.config
    rejected = [
        set_parameters(False, damping=2.0)[0],  # above its range
        set_parameters(False, velocity_limit_scale=-0.5)[0],
        set_parameters(False, weight_com="heavy")[0],  # wrong type
        set_parameters(False, control_period_s=0.01)[0],  # read-only
        set_parameters(True, gain_legs=30.0, reference_timeout_s=50.0)[0],  # one bad value spoils the set
    ]
    assert not any(r.successful for r in rejected)
    assert all(r.reason for r in rejected)
    assert node.core.config == before
    assert node.get_parameter("gain_legs").value == before.gain_legs
    descriptor = node.describe_parameter("velocity_limit_scale")
    assert descriptor.floating_point_range[0].from_value == pytest.approx(0.01)
    assert descriptor.floating_point_range[0].to_value == pytest.approx(1.0)

    # the node-only lockstep wait: range [0, 5] s, default from config/whole_body_controller.yaml
    assert node.get_parameter("input_wait_s").value == 0.2
    for bad in (-0.01, 5.01, math.nan, "long"):
        result = set_parameters(False, input_wait_s=bad)[0]
        assert not result.successful and result.reason, bad
    assert not set_parameters(True, input_wait_s=6.0, gain_legs=12.0)[0].successful
    assert node._wait.wait_s == 0.2 and node.core.config == before
    assert set_parameters(False, input_wait_s=0.0)[0].successful and node._wait.wait_s == 0.0


def test_holds_posture_and_drops_malformed_input(spinner) -> None:  # type: ignore[no-untyped-def]
    node = spinner.add(WholeBodyControllerNode())
    harness = spinner.add(Harness())
    harness.publish_references = False
    robot = load_robot_model()
    spinner.wait_for(lambda: node.count_subscribers(topic_name("joint_command")) > 0, 10.0, "discovery")
    spinner.wait_for(lambda: harness.count_subscribers(topic_name("joint_states")) > 1, 10.0, "discovery")

    bad_reference = to_msg.controller_reference(standing_reference(0.0), np.zeros(3))
    bad_reference.points[0].transforms[0].translation.x = math.nan
    short_reference = to_msg.controller_reference(standing_reference(0.0), np.zeros(3))
    short_reference.joint_names = ["com", "pelvis"]
    harness.reference_publisher.publish(bad_reference)
    harness.reference_publisher.publish(short_reference)
    harness.contacts_publisher.publish(UInt8MultiArray(data=[1, 1, 2]))
    harness.arm_publisher.publish(JointState(name=["knee_pitch_1"], position=[0.3]))  # not an arm joint
    harness.arm_publisher.publish(JointState(name=["j_arm1_2"], position=[10.0]))  # beyond its limit
    spinner.wait_for(lambda: node.diagnostics.stats.rejected_inputs >= 5, 10.0, "5 rejections")

    for k in range(20):
        count = len(harness.commands)
        harness.joint_publisher.publish(_standing_joint_state(k * 0.005))
        spinner.wait_for(lambda count=count: len(harness.commands) > count, 5.0, f"command {k}")
    stamps = [_t(m) for m in harness.commands]
    assert stamps == pytest.approx([k * 0.005 for k in range(20)], abs=1e-9)
    for msg in harness.commands:
        assert list(msg.name) == list(robot.joint_names)
        assert np.allclose(msg.position, robot.q_standing[7:], atol=1e-9)  # no reference: hold the posture
        assert np.all(np.isfinite(msg.velocity)) and np.abs(msg.velocity).max() < 1e-9
    assert not node.core.stats.tracking
    spinner.wait_for(lambda: any("holding" in d["message"] for d in harness.diagnostics), 5.0, "hold on /diagnostics")
    latest = harness.diagnostics[-1]
    assert latest["rejected_reference"] == "2" and latest["rejected_arm_reference"] == "2"
    assert latest["level1_status"] == "solved" and "active_velocity_limits" in latest
    assert latest["front_touchdowns"] == "0" and "front_touchdown_knee_min_rad" not in latest  # none yet: no bends
    # started with the robot: its model is placed, so its pose goes out on the planner's 10 ms steps
    spinner.wait_for(lambda: len(harness.model_odom) >= 10, 5.0, "the model's pose")


def test_a_controller_restarted_mid_walk_publishes_no_model_pose_before_it_is_placed(spinner) -> None:  # type: ignore[no-untyped-def]
    """Its first joint state comes 20 s into a run and no reference comes: the model stands at the standing pose,
    which is no estimate of where the robot is (it read 0.45-0.62 m off the robot in the judged model gap of
    respawn runs), so it commands the held posture but publishes no model pose."""
    node = spinner.add(WholeBodyControllerNode())
    harness = spinner.add(Harness())
    harness.publish_references = False
    spinner.wait_for(lambda: node.count_subscribers(topic_name("joint_command")) > 0, 10.0, "discovery")
    spinner.wait_for(lambda: harness.count_subscribers(topic_name("joint_states")) > 1, 10.0, "discovery")
    spinner.wait_for(lambda: harness.count_publishers(topic_name("wbc_model_odom")) > 0, 10.0, "discovery")
    for k in range(20):
        count = len(harness.commands)
        harness.joint_publisher.publish(_standing_joint_state(20.0 + k * 0.005))
        spinner.wait_for(lambda count=count: len(harness.commands) > count, 5.0, f"command {k}")
    time.sleep(0.5)  # a pose published by the last ticks would have arrived
    assert not node.core.model_placed and harness.model_odom == []


def _set_parameters_ok(node: Node, client_node: Node, spinner, **values: object) -> bool:  # type: ignore[no-untyped-def]
    client = AsyncParameterClient(client_node, node.get_name())
    assert client.wait_for_services(timeout_sec=10.0)
    return all(r.successful for r in spinner.set_parameters(client, **values))


def test_tick_waits_for_the_reference_of_the_previous_planner_step(spinner) -> None:  # type: ignore[no-untyped-def]
    node = spinner.add(WholeBodyControllerNode(parameter_overrides=[Parameter("input_wait_s", value=2.0)]))
    harness = spinner.add(Harness())
    harness.publish_references = False
    spinner.wait_for(lambda: node.count_subscribers(topic_name("joint_command")) > 0, 10.0, "discovery")
    spinner.wait_for(lambda: harness.count_subscribers(topic_name("joint_states")) > 1, 10.0, "discovery")

    def publish_reference(t: float) -> None:
        harness.reference_publisher.publish(to_msg.controller_reference(standing_reference(t), np.zeros(3)))

    def tick(k: int) -> None:
        count = len(harness.commands)
        harness.joint_publisher.publish(_standing_joint_state(k * 0.005))
        spinner.wait_for(lambda: len(harness.commands) > count, 5.0, f"command {k}")

    publish_reference(0.0)
    spinner.wait_for(lambda: node._reference is not None, 5.0, "reference received")
    for k in range(3):  # 0, 5 and 10 ms use the planner step of 0 ms
        tick(k)
    harness.joint_publisher.publish(_standing_joint_state(0.015))  # needs the planner step of 10 ms
    time.sleep(0.3)
    assert len(harness.commands) == 3, "ticked without the reference of 10 ms"
    publish_reference(0.01)
    spinner.wait_for(lambda: len(harness.commands) == 4, 2.0, "command after the late reference")
    assert node._wait.late_steps == 0 and node._reference.stamp_s == pytest.approx(0.01)

    assert _set_parameters_ok(node, harness, spinner, input_wait_s=0.3)
    tick(4)  # 20 ms: still the step of 10 ms
    sent = time.monotonic()
    tick(5)  # 25 ms: the step of 20 ms never comes
    assert time.monotonic() - sent >= 0.3 and node._wait.late_steps == 1
    assert _t(harness.commands[-1]) == pytest.approx(0.025)


def test_a_reference_that_overtakes_its_tick_is_not_used(spinner) -> None:  # type: ignore[no-untyped-def]
    node = spinner.add(WholeBodyControllerNode())
    harness = spinner.add(Harness())
    harness.publish_references = False
    spinner.wait_for(lambda: node.count_subscribers(topic_name("joint_command")) > 0, 10.0, "discovery")
    spinner.wait_for(lambda: harness.count_subscribers(topic_name("joint_states")) > 1, 10.0, "discovery")
    used: list[float | None] = []
    step = node.core.step

    def spy(time_s, reference, joints=None, imu=None):  # type: ignore[no-untyped-def]
        used.append(None if reference is None else reference.stamp_s)
        return step(time_s, reference, joints, imu)

    node.core.step = spy  # type: ignore[method-assign]
    for t in (0.0, 0.01, 0.02):  # the planner's step of 20 ms arrives before the tick of 20 ms
        harness.reference_publisher.publish(to_msg.controller_reference(standing_reference(t), np.zeros(3)))
    spinner.wait_for(lambda: len(node._references) == 3, 5.0, "references received")
    for k, t in enumerate((0.02, 0.025)):
        harness.joint_publisher.publish(_standing_joint_state(t))
        spinner.wait_for(lambda k=k: len(harness.commands) > k, 5.0, f"command at {t}")
    assert used == [pytest.approx(0.01), pytest.approx(0.02)]  # as the headless runner: the previous step's plan


def test_arm_goal_sent_before_the_first_joint_state_is_kept(spinner) -> None:  # type: ignore[no-untyped-def]
    node = spinner.add(WholeBodyControllerNode())
    harness = spinner.add(Harness())
    harness.publish_references = False
    robot = load_robot_model()
    spinner.wait_for(lambda: node.count_subscribers(topic_name("joint_command")) > 0, 10.0, "discovery")
    spinner.wait_for(lambda: harness.count_subscribers(topic_name("arm_reference")) > 0, 10.0, "discovery")
    elbow = robot.joint_index("j_arm1_4")
    goal = robot.q_standing[7 + elbow] + 0.3
    harness.arm_publisher.publish(JointState(name=["j_arm1_4"], position=[goal]))
    spinner.wait_for(lambda: node._pending_arm_goal is not None, 5.0, "arm goal received")
    for k in range(40):
        count = len(harness.commands)
        harness.joint_publisher.publish(_standing_joint_state(k * 0.005))
        spinner.wait_for(lambda count=count: len(harness.commands) > count, 5.0, f"command {k}")
    elbow_commands = np.array([m.position[elbow] for m in harness.commands])
    assert np.all(np.diff(elbow_commands) > 0) and elbow_commands[-1] < goal  # on its way, under the cap
    cap = node.core.config.arm_velocity_cap_radps
    assert np.diff(elbow_commands).max() <= 1.1 * cap * 0.005


# --- closed loop with the simulator ---------------------------------------------------------------------------------
@pytest.fixture
def closed_loop(spinner):  # type: ignore[no-untyped-def]
    from sim_bridge.bridge_node import SimBridgeNode
    from sim_bridge.lockstep import COMMAND

    def start(sway_m: float):  # type: ignore[no-untyped-def]
        controller = spinner.add(WholeBodyControllerNode())
        harness = spinner.add(Harness(sway_m))
        spinner.wait_for(lambda: harness.count_publishers(topic_name("joint_command")) > 0, 10.0, "controller")
        # 2 s: missed_ticks == 0 below means no tick went without its command, not that the machine was idle
        bridge = spinner.add(SimBridgeNode(parameter_overrides=[Parameter("command_timeout", value=2.0),
                                                                Parameter("lockstep_outputs", value=[COMMAND])]))
        return bridge, controller, harness

    return start


def test_standing_robot_tracks_com_sinusoid_over_dds(closed_loop, spinner) -> None:  # type: ignore[no-untyped-def]
    bridge, controller, harness = closed_loop(SWAY_M)
    end_s = SETTLE_S + 1.0 / SWAY_HZ
    spinner.wait_for(lambda: harness.latest_time() >= end_s, 120.0, f"{end_s} s of sim time")
    assert bridge.missed_ticks == 0

    errors = np.array([com - harness.reference_at(t).com_position_m for t, com in harness.com if t >= SETTLE_S])
    assert len(errors) > 0.9 * (end_s - SETTLE_S) * bridge.get_parameter("ground_truth_rate_hz").value  # true CoM
    assert np.sqrt(np.mean(np.sum(errors**2, axis=1))) < 0.01
    sway = np.array([com[1] for t, com in harness.com if t >= SETTLE_S])
    assert sway.max() - sway.min() > 1.8 * SWAY_M
    feet = [points for t, points in harness.feet if t >= SETTLE_S]
    # hull vertices come in any rotation of their order: pair each foot with its nearest vertex (feet are 0.7 m apart)
    drift = max(np.linalg.norm(points[:, None] - feet[0][None], axis=2).min(axis=0).max() for points in feet)
    assert drift < 0.005
    assert controller.qp_fallbacks == 0 and controller.core.stats.tracking


def test_arm_pose_change_over_dds(closed_loop, spinner) -> None:  # type: ignore[no-untyped-def]
    bridge, controller, harness = closed_loop(0.0)
    robot = load_robot_model()
    spinner.wait_for(lambda: harness.latest_time() >= SETTLE_S, 60.0, "settled")
    target = JointState(name=list(ARM_TARGET_JOINTS), position=[ARM_POSE_2[n] for n in ARM_TARGET_JOINTS])
    harness.arm_publisher.publish(target)
    t_sent = harness.latest_time()
    spinner.wait_for(lambda: harness.latest_time() >= t_sent + 3.0, 120.0, "3 s of sim time")
    assert bridge.missed_ticks == 0

    target_joints = robot.q_standing[7:].copy()
    for name, value in ARM_POSE_2.items():
        target_joints[robot.joint_index(name)] = value
    last = harness.joint_states[-1]
    measured = dict(zip(last.name, last.position))
    hands = hand_positions_in_pelvis(robot, np.array([measured[n] for n in robot.joint_names]))
    start = hand_positions_in_pelvis(robot, robot.q_standing[7:])
    goal = hand_positions_in_pelvis(robot, target_joints)
    for side in goal:
        assert np.linalg.norm(goal[side] - start[side]) > 0.1
        assert np.linalg.norm(hands[side] - goal[side]) < 0.015  # joint-impedance sag, see the ROS-free test
    com_reference = standing_reference(0.0).com_position_m
    errors = [np.linalg.norm(com - com_reference) for t, com in harness.com if t >= t_sent]
    assert max(errors) < 0.01
    assert controller.qp_fallbacks == 0
