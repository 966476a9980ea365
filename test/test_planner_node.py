"""com_planner over real DDS: parameter sets through a parameter client, the published reference stream, and the
lockstep wait for the estimate of the previous step."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped, Twist, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from centauro_payload_walk.contract import topic_name
from centauro_payload_walk.planner.com_planner import ComPlanner
from centauro_payload_walk.planner.config import JOIN_WAIT_FOR_ESTIMATE_S, default_config
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.com_planner_node import ComPlannerNode
from centauro_payload_walk.terrain import Terrain

ROBOT = load_robot_model()


class Probe(Node):
    """Plays the simulator and the estimator; keeps everything the planner publishes."""

    def __init__(self) -> None:
        super().__init__("planner_test_probe")
        self.references: list[MultiDOFJointTrajectory] = []
        self.contacts: list[UInt8MultiArray] = []
        self.plans: list[Path] = []
        self.zmp_plans: list[Path] = []
        self.polygons: list[PolygonStamped] = []
        self.markers: list[MarkerArray] = []
        self.diagnostics: list[dict[str, str]] = []
        subscriptions = [
            (MultiDOFJointTrajectory, "planner_reference", self.references),
            (UInt8MultiArray, "planner_contacts", self.contacts),
            (Path, "planner_plan", self.plans),
            (Path, "planner_zmp_plan", self.zmp_plans),
            (PolygonStamped, "planner_support_polygon", self.polygons),
            (MarkerArray, "planner_markers", self.markers),
        ]
        for msg_type, key, store in subscriptions:
            self.create_subscription(msg_type, topic_name(key), store.append, 100)
        self.create_subscription(DiagnosticArray, topic_name("diagnostics"), self._on_diagnostics, 10)
        self.joints = self.create_publisher(JointState, topic_name("joint_states"), 10)
        self.cmd_vel = self.create_publisher(Twist, topic_name("cmd_vel"), 10)
        self.com_offset = self.create_publisher(Vector3Stamped, topic_name("est_com_offset"), 10)
        self.odom = self.create_publisher(Odometry, topic_name("est_base_odom"), 10)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith("com_planner"):
                self.diagnostics.append({kv.key: kv.value for kv in status.values})

    def publish_joints(self, stamp_s: float, positions: np.ndarray | None = None) -> None:
        msg = JointState(name=list(ROBOT.joint_names))
        msg.position = (ROBOT.q_standing[7:] if positions is None else positions).tolist()
        msg.header.stamp.sec = int(stamp_s)
        msg.header.stamp.nanosec = int(round((stamp_s - int(stamp_s)) * 1e9))
        self.joints.publish(msg)

    def publish_offset(self, stamp_s: float, x_m: float) -> None:
        """What the estimator publishes for its step at `stamp_s`."""
        msg = Vector3Stamped()
        msg.header.stamp.sec = int(stamp_s)
        msg.header.stamp.nanosec = int(round((stamp_s - int(stamp_s)) * 1e9))
        msg.vector.x = x_m
        self.com_offset.publish(msg)


    def publish_pelvis(self, stamp_s: float, x_m: float, y_m: float) -> None:
        """The estimator's leg odometry of its step at `stamp_s`."""
        msg = Odometry()
        msg.header.stamp.sec = int(stamp_s)
        msg.header.stamp.nanosec = int(round((stamp_s - int(stamp_s)) * 1e9))
        msg.pose.pose.position.x, msg.pose.pose.position.y = x_m, y_m
        msg.pose.pose.orientation.w = 1.0
        self.odom.publish(msg)


def _stamp(msg: object) -> float:
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return stamp.sec + 1e-9 * stamp.nanosec


@pytest.fixture
def graph(spinner):  # type: ignore[no-untyped-def]
    planner = spinner.add(ComPlannerNode())
    probe = spinner.add(Probe())
    client = AsyncParameterClient(probe, "com_planner")
    assert client.wait_for_services(timeout_sec=10.0)
    spinner.wait_for(lambda: probe.joints.get_subscription_count() > 0, 10.0, "planner subscribed")
    return planner, probe, client


def _values(client: AsyncParameterClient, spinner, *names: str) -> list[object]:  # type: ignore[no-untyped-def]
    future = client.get_parameters(list(names))
    spinner.wait_for(future.done, 10.0, "parameter get")
    return [parameter_value_to_python(v) for v in future.result().values]  # type: ignore[attr-defined]


def test_parameter_sets_are_validated_atomically(graph, spinner) -> None:  # type: ignore[no-untyped-def]
    planner, _probe, client = graph
    results = spinner.set_parameters(client, atomic=True, alpha=2e-6, beta=2.0, horizon_steps=30)
    assert results[0].successful, results[0].reason
    assert (planner.core.config.alpha, planner.core.config.beta, planner.core.config.horizon_steps) == (2e-6, 2.0, 30)

    rejected = [
        ({"w_min": 0.3}, "w_min"),  # 4 w_min > 1
        ({"w_min": 0.05, "w_max": 0.3}, "w_max"),  # 3 w_max < 1
        ({"w_min": 0.5, "w_max": 0.5}, "w_min"),
        ({"alpha": 5e-6, "w_max": 0.2}, "w_max"),  # atomic: alpha must not change either
        ({"gamma": -1.0}, "gamma"),  # outside the descriptor range
        ({"horizon_steps": 4}, "horizon_steps"),
        ({"horizon_steps": 5, "sample_time_s": 0.05}, "horizon_steps"),  # 0.25 s horizon
        ({"sample_time_s": 0.7}, "sample_time_s"),
        ({"terrain_step_enabled": True}, "terrain_step_enabled"),  # read-only
    ]
    for values, culprit in rejected:
        result = spinner.set_parameters(client, atomic=True, **values)[0]
        assert not result.successful, values
        assert result.reason, values
        if culprit != "gamma":  # rclpy's range message does not name the parameter
            assert culprit in result.reason, (values, result.reason)
    assert _values(client, spinner, "alpha", "beta", "w_min", "w_max", "horizon_steps") == [2e-6, 2.0, 0.1, 0.8, 30]
    assert planner.core.config.alpha == 2e-6 and planner.core.config.w_max == 0.8

    # switching to nominal mode is a plain valid set
    assert spinner.set_parameters(client, use_estimated_offset=False)[0].successful
    assert not planner.core.config.use_estimated_offset


def test_reference_stream_follows_joint_state_stamps(graph, spinner) -> None:  # type: ignore[no-untyped-def]
    planner, probe, _client = graph
    twist = Twist()
    twist.linear.x = 0.06
    for i in range(0, 121):  # 0 .. 0.6 s at 200 Hz: one planner step per 10 ms boundary
        stamp = i * 0.005
        if i % 20 == 0:
            probe.cmd_vel.publish(twist)
        probe.publish_joints(stamp)
        if i % 2 == 0:
            probe.publish_offset(stamp, 0.05)  # as the estimator does for the step it just made
            spinner.wait_for(lambda s=stamp: bool(probe.references) and _stamp(probe.references[-1]) >= s - 1e-9,
                             10.0, f"reference at {stamp:.3f}")
    stamps = np.array([_stamp(m) for m in probe.references])
    np.testing.assert_allclose(stamps, 0.01 * np.arange(61), atol=1e-9)
    for msg in probe.references:
        assert list(msg.joint_names) == ["com", "pelvis", "foot_lf", "foot_rf", "foot_lh", "foot_rh"]
        point = msg.points[0]
        numbers = [getattr(t.translation, a) for t in point.transforms for a in "xyz"]
        numbers += [getattr(v.linear, a) for v in point.velocities + point.accelerations for a in "xyz"]
        assert all(math.isfinite(x) for x in numbers)
    first_com = probe.references[0].points[0].transforms[0].translation
    assert first_com.x == pytest.approx(0.126, abs=0.002) and first_com.z == pytest.approx(0.735, abs=0.002)
    spinner.wait_for(lambda: len(probe.plans) >= 7 and len(probe.markers) >= 7, 5.0, "plans at 10 Hz")
    assert [round(_stamp(p), 6) for p in probe.plans] == [round(0.1 * k, 6) for k in range(7)]
    assert len(probe.plans[-1].poses) == 20 and len(probe.zmp_plans[-1].poses) == 20
    # walking started at 0.0 s on four feet: LF lifts at 0.5 s
    assert [list(m.data) for m in probe.contacts[49:51]] == [[1, 1, 1, 1], [0, 1, 1, 1]]
    assert [len(m.polygon.points) for m in probe.polygons[49:51]] == [4, 3]
    assert planner.core.walking
    assert {m.id for m in probe.markers[-1].markers} == {0, 1, 2, 3, 4}

    # malformed input is counted and dropped; time going back restarts the planner
    bad = ROBOT.q_standing[7:].copy()
    bad[2] = math.nan
    probe.publish_joints(0.61, bad)
    spinner.wait_for(lambda: planner._rejected["joint_states"] == 1, 5.0, "NaN joint state rejected")
    count = len(probe.references)
    probe.publish_joints(0.0)
    spinner.wait_for(lambda: len(probe.references) > count, 5.0, "reference after the reset")
    assert _stamp(probe.references[-1]) == 0.0 and not planner.core.walking
    spinner.wait_for(lambda: any(d.get("rejected_joint_states") == "1" for d in probe.diagnostics), 5.0,
                     "the rejection on /diagnostics")
    diagnostics = next(d for d in reversed(probe.diagnostics) if "solve_status" in d)
    assert diagnostics["solve_status"] == "PROXQP_SOLVED" and diagnostics["rejected_joint_states"] == "1"
    assert diagnostics["mode"] == "reactive" and diagnostics["late_estimates"] == "0"


def _spy_on_offsets(planner: ComPlannerNode) -> dict[object, tuple[float, ...] | None]:
    """{step stamp: the CoM offset the node handed to the core at that step}."""
    used: dict[float, tuple[float, ...] | None] = {}
    step = planner.core.step

    def spy(time_s, command, com_offset_xy, joints, pelvis_pose=None):  # type: ignore[no-untyped-def]
        used[round(time_s, 6)] = None if com_offset_xy is None else tuple(float(v) for v in com_offset_xy)
        used[("pelvis", round(time_s, 6))] = None if pelvis_pose is None else tuple(float(v) for v in pelvis_pose)
        return step(time_s, command, com_offset_xy, joints, pelvis_pose)

    planner.core.step = spy  # type: ignore[method-assign]
    return used


def _first_step_spied(graph, spinner, input_wait_s: float) -> dict[object, tuple[float, ...] | None]:  # type: ignore[no-untyped-def]
    """Sets input_wait_s, spies on the core's inputs, and lets the first step (joints at 0.00 s) through."""
    planner, probe, client = graph
    assert spinner.set_parameters(client, input_wait_s=input_wait_s)[0].successful
    used = _spy_on_offsets(planner)
    probe.publish_joints(0.0)  # the first step has no previous estimate: it does not wait
    spinner.wait_for(lambda: len(probe.references) == 1, 5.0, "reference at 0.00")
    return used


def _reference_count_stays(probe: Probe, count: int, seconds: float) -> bool:
    time.sleep(seconds)
    return len(probe.references) == count


def test_step_waits_for_the_late_estimate_of_the_previous_step(graph, spinner) -> None:  # type: ignore[no-untyped-def]
    planner, probe, client = graph
    assert spinner.set_parameters(client, input_wait_s=2.0)[0].successful
    used = _spy_on_offsets(planner)

    def reference_at(k: int) -> None:
        spinner.wait_for(lambda: bool(probe.references) and _stamp(probe.references[-1]) >= 0.01 * k - 1e-9,
                         5.0, f"reference at {0.01 * k:.2f}")

    probe.publish_joints(0.0)  # the first step has no previous estimate: it does not wait
    reference_at(0)
    probe.publish_joints(0.01)
    assert _reference_count_stays(probe, 1, 0.3), "stepped without the estimate of 0.00 s"
    probe.publish_offset(0.0, 0.04)  # 0.3 s late, well within the 2 s wait
    reference_at(1)
    # the estimate of the current step overtakes its joint state: it is not the one this step waits for
    probe.publish_offset(0.02, 0.09)
    probe.publish_joints(0.02)
    assert _reference_count_stays(probe, 2, 0.3), "stepped with the estimate of its own step"
    probe.publish_offset(0.01, 0.05)
    reference_at(2)
    probe.publish_joints(0.03)  # its estimate (0.02 s) is already there
    reference_at(3)
    for k in range(4, 10):
        probe.publish_offset(0.01 * (k - 1), 0.0)
        probe.publish_joints(0.01 * k)
        reference_at(k)
    probe.publish_joints(0.1)  # a replanning step: its plan must use the late estimate
    assert _reference_count_stays(probe, 10, 0.3)
    probe.publish_offset(0.09, 0.08)
    reference_at(10)
    assert [used[round(0.01 * k, 6)] for k in range(5)] == [None, (0.04, 0.0), (0.05, 0.0), (0.09, 0.0), (0.0, 0.0)]
    assert used[0.1] == (0.08, 0.0) and planner._wait.late_steps == 0
    problem = planner.core.last_problem[0]  # the MPC instance solved at 0.1 s
    np.testing.assert_allclose(problem.com_offset_xy_m, [0.08, 0.0])
    spinner.wait_for(lambda: len(probe.plans) >= 2, 5.0, "the plan of 0.1 s")
    end_x = [p.poses[-1].pose.position.x for p in probe.plans[:2]]  # standing still: only c_e changed the plan
    assert abs(end_x[1] - end_x[0]) > 0.01, end_x


def test_the_estimated_pelvis_of_the_estimate_step_reaches_the_core(graph, spinner) -> None:  # type: ignore[no-untyped-def]
    planner, probe, _ = graph
    used = _first_step_spied(graph, spinner, input_wait_s=2.0)
    probe.publish_pelvis(0.0, 0.30, -0.02)
    probe.publish_pelvis(0.01, 0.90, 0.0)  # a later step's odometry: not this step's
    probe.publish_offset(0.0, 0.04)
    spinner.wait_for(lambda: ("pelvis", 0.0) in used, 2.0, "the first step")
    probe.publish_joints(0.01)
    spinner.wait_for(lambda: len(probe.references) == 2, 5.0, "reference at 0.01")
    assert used[("pelvis", 0.0)] is None
    assert used[("pelvis", 0.01)] == pytest.approx((0.30, -0.02, 0.0, 0.0, 0.0, 0.0, 1.0))  # position, quaternion
    values = planner._diagnostic_values()  # standing at the start pose (x 0): 0.30 m ahead of the plan, 0.02 right
    assert values["pelvis_lag_forward_m"] == pytest.approx(-0.30, abs=0.01)
    assert values["pelvis_lag_left_m"] == pytest.approx(0.02, abs=0.01)
    assert values["front_touchdowns_pelvis_raised"] == 0 and "last_front_reach_m" not in values  # no front step yet
    bad = Odometry()
    bad.pose.pose.orientation.w = 0.0  # all-zero quaternion: not an orientation
    probe.odom.publish(bad)
    spinner.wait_for(lambda: planner._rejected["base_odom"] == 1, 2.0, "the malformed odometry counted")
    assert len(planner.rejoin._pelvis_poses) == 2


def test_step_gives_up_after_the_wait_and_a_reset_drops_it(graph, spinner) -> None:  # type: ignore[no-untyped-def]
    planner, probe, client = graph
    used = _first_step_spied(graph, spinner, input_wait_s=0.3)
    sent = time.monotonic()
    probe.publish_joints(0.01)  # no estimate of 0.00 s ever comes
    spinner.wait_for(lambda: len(probe.references) == 2, 5.0, "reference at 0.01 after the wait")
    assert time.monotonic() - sent >= 0.3 and _stamp(probe.references[-1]) == pytest.approx(0.01)
    assert used[0.01] is None and planner._wait.late_steps == 1
    spinner.wait_for(lambda: any(d.get("late_estimates") == "1" for d in probe.diagnostics), 3.0, "/diagnostics")

    # the estimator missed a wait: absent, so the next step does not wait for it; it is back once it publishes
    assert planner._wait.absent
    probe.publish_joints(0.02)
    spinner.wait_for(lambda: len(probe.references) == 3, 2.0, "reference at 0.02 without waiting")
    assert planner._wait.late_steps == 2
    probe.publish_offset(0.0, 0.0)  # an estimate (of any step): present again
    spinner.wait_for(lambda: not planner._wait.absent, 2.0, "estimator present again")

    # a step held when time goes back belongs to a run that is gone: dropped, and the new first step does not wait
    assert spinner.set_parameters(client, input_wait_s=5.0)[0].successful
    probe.publish_joints(0.03)
    assert _reference_count_stays(probe, 3, 0.2)
    probe.publish_joints(0.0)
    spinner.wait_for(lambda: len(probe.references) == 4, 2.0, "reference right after the reset")
    assert _stamp(probe.references[-1]) == 0.0
    probe.publish_offset(0.02, 0.05)  # would have released the dropped step
    assert _reference_count_stays(probe, 4, 0.2) and 0.03 not in used
    assert planner._wait.late_steps == 2

    # 0 = do not wait: the step goes on at once, counted as late
    assert spinner.set_parameters(client, input_wait_s=0.0)[0].successful
    probe.publish_joints(0.01)
    spinner.wait_for(lambda: len(probe.references) == 5, 2.0, "reference without waiting")
    assert planner._wait.late_steps == 3


def test_input_wait_parameter_is_validated(graph, spinner) -> None:  # type: ignore[no-untyped-def]
    planner, _probe, client = graph
    assert _values(client, spinner, "input_wait_s") == [0.2]  # config/com_planner.yaml
    for bad in (-0.1, 5.5, math.nan, "long"):
        result = spinner.set_parameters(client, input_wait_s=bad)[0]
        assert not result.successful and result.reason, bad
    result = spinner.set_parameters(client, atomic=True, input_wait_s=9.0, alpha=3e-6)[0]  # one bad value: no change
    assert not result.successful
    assert _values(client, spinner, "input_wait_s", "alpha") == [0.2, 1e-6]
    assert planner._wait.wait_s == 0.2 and planner.core.config.alpha == 1e-6
    assert spinner.set_parameters(client, input_wait_s=5.0)[0].successful and planner._wait.wait_s == 5.0


def test_a_planner_joining_a_running_graph_starts_where_the_estimate_has_the_robot(graph, spinner) -> None:  # type: ignore[no-untyped-def]
    """Restarted at 12 s: no step before an estimated pelvis exists, then the stance starts there (the graph's
    frame), not at the standing pose; after a gap of its own it does not call the controller silent and starts
    over from the estimate."""
    planner, probe, client = graph
    assert spinner.set_parameters(client, input_wait_s=0.0)[0].successful
    probe.publish_joints(12.0)
    assert _reference_count_stays(probe, 0, 0.3)  # waits for the estimated pelvis
    probe.publish_pelvis(12.0, 0.8, 0.1)
    spinner.wait_for(lambda: len(planner.rejoin._pelvis_poses) == 1, 2.0, "the odometry")
    probe.publish_joints(12.01)
    spinner.wait_for(lambda: len(probe.references) == 1, 2.0, "the first reference")
    first = from_msg.controller_reference(probe.references[-1])
    start = from_msg.controller_reference(to_msg.planner_reference(
        ComPlanner(default_config(), ROBOT, Terrain()).step(0.0, None, None, None)))
    for leg in first.foot_position_m:
        shift = first.foot_position_m[leg][:2] - start.foot_position_m[leg][:2]
        np.testing.assert_allclose(shift, [0.8 - ROBOT.q_standing[0], 0.1 - ROBOT.q_standing[1]], atol=1e-6)
    probe.publish_joints(12.02)
    spinner.wait_for(lambda: len(probe.references) == 2, 2.0, "the next reference")
    assert planner.rejoin.replans_from_measured_stance == 0
    command = probe.create_publisher(JointState, topic_name("joint_command"), 10)
    heard = JointState(name=list(ROBOT.joint_names), position=ROBOT.q_standing[7:].tolist())
    heard.header.stamp.sec, heard.header.stamp.nanosec = 12, 20_000_000
    command.publish(heard)  # the controller's command of 12.02 s: the last one the planner hears before its gap
    spinner.wait_for(lambda: planner.rejoin.controller_last_heard_s is not None, 2.0, "the command")
    probe.publish_pelvis(12.5, 0.9, 0.1)
    spinner.wait_for(lambda: len(planner.rejoin._pelvis_poses) == 2, 2.0, "the odometry")
    probe.publish_joints(12.6)  # away for 0.58 s (> controller_missed_periods x 10 ms): the robot was held
    spinner.wait_for(lambda: len(probe.references) == 3, 2.0, "the reference after the gap")
    # the planner was away, not the controller: its silence counts from the planner's return, and it re-plans from
    # where the estimate has the robot now
    assert planner.rejoin.steps_missed_away == 1 and planner.rejoin.replans_from_measured_stance == 1
    after = from_msg.controller_reference(probe.references[-1])
    for leg in after.foot_position_m:
        shift = after.foot_position_m[leg][:2] - start.foot_position_m[leg][:2]
        np.testing.assert_allclose(shift, [0.9 - ROBOT.q_standing[0], 0.1 - ROBOT.q_standing[1]], atol=1e-6)
    assert not planner.diagnostics.modes.is_active("no_controller")


def test_a_planner_joining_with_a_joining_estimator_starts_from_the_controllers_model(graph, spinner) -> None:  # type: ignore[no-untyped-def]
    """Restarted at 12 s while the estimator is restarting too (it publishes nothing until it has joined this
    planner's frame): after JOIN_WAIT_FOR_ESTIMATE_S without an estimated pelvis it starts from the controller's
    model pelvis (/whole_body_controller/model_odom, the graph's frame) and rests until an estimate comes."""
    planner, probe, client = graph
    assert spinner.set_parameters(client, input_wait_s=0.0)[0].successful
    model = probe.create_publisher(Odometry, topic_name("wbc_model_odom"), 10)
    pose = Odometry()
    pose.header.stamp.sec = 12
    pose.pose.pose.position.x, pose.pose.pose.position.y, pose.pose.pose.orientation.w = 0.7, -0.05, 1.0
    model.publish(pose)
    spinner.wait_for(lambda: len(planner.rejoin._model_poses) == 1, 2.0, "the model odometry")
    probe.publish_joints(12.01)
    probe.publish_joints(12.5)
    assert _reference_count_stays(probe, 0, 0.3)  # waits for the estimated pelvis first
    pose.header.stamp.sec, pose.header.stamp.nanosec = 13, 0  # the model's pose at the join (100 Hz in the graph)
    model.publish(pose)
    spinner.wait_for(lambda: len(planner.rejoin._model_poses) == 2, 2.0, "the model odometry")
    probe.publish_joints(12.01 + JOIN_WAIT_FOR_ESTIMATE_S)
    spinner.wait_for(lambda: len(probe.references) == 1, 2.0, "the first reference")
    assert planner.rejoin.joined_from_controller == 1
    first = from_msg.controller_reference(probe.references[-1])
    start = from_msg.controller_reference(to_msg.planner_reference(
        ComPlanner(default_config(), ROBOT, Terrain()).step(0.0, None, None, None)))
    for leg in first.foot_position_m:
        shift = first.foot_position_m[leg][:2] - start.foot_position_m[leg][:2]
        np.testing.assert_allclose(shift, [0.7 - ROBOT.q_standing[0], -0.05 - ROBOT.q_standing[1]], atol=1e-6)
    for k in (1, 2, 3):  # no estimate for 15 periods: silent, at rest (steps 50 ms apart: no gap of its own)
        probe.publish_joints(0.05 * k + 12.01 + JOIN_WAIT_FOR_ESTIMATE_S)
        spinner.wait_for(lambda k=k: len(probe.references) == 1 + k, 2.0, "the next reference")
    assert planner.diagnostics.modes.is_active("no_estimate") and planner.core.resting
