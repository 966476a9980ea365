"""`com_planner` node: the CoM MPC planner of paper Sec. III-A behind its topics (see msg_defs/topics.yaml).

Driven by /joint_states stamps (sim time, so lockstep runs are deterministic): the first joint state at or after
each 10 ms boundary steps the core, and the reference is published stamped with that joint state's time. The core
replans every 0.1 s of those stamps; each new plan is published on ~/plan, zmp_plan and ~/markers. /cmd_vel carries
no stamp: it is stamped with the latest joint-state time, so "stale after 0.5 s" is sim time, like everything else.
A step uses the estimated CoM offset of the previous step (as the headless runner does), never a newer one. In
lockstep the simulator published the step's joint state only after that estimate; a step whose estimate DDS has not
delivered yet is held until it arrives, at most `input_wait_s` of wall time (ros/input_wait.py; 0 in real time),
except for the first step after start or a reset. It is held in nominal mode too: the core's inputs stay the same
whatever the mode (the mode can be switched at any time). /com_estimator/com is used only for the
tracking-error diagnostic. Outputs: the reference and the contact flags as CDR bytes (ros/cdr_layout.py); the
support polygon, the plans and the markers, for viewers and recorders only, are built only while a subscriber
exists (the markers and both paths cost ~5 ms a plan). Malformed input is counted and dropped; a stamp earlier
than the last one (simulator reset) drops a held step and restarts the planner from the measured joints.
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from functools import partial
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped, PolygonStamped, Twist, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from centauro_payload_walk.contract import FOOT_KEYS, topic, topic_name
from centauro_payload_walk.degraded_modes import DegradedMode, Level, SilenceDetector
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.planner.com_planner import ComPlanner
from centauro_payload_walk.planner.config import (
    JOIN_WAIT_FOR_ESTIMATE_S,
    JOINING_AFTER_S,
    NODE_NAME,
    PARAMETER_RANGES,
    REFERENCE_PERIOD_S,
    PlannerConfig,
)
from centauro_payload_walk.planner.reference import PlannerReference
from centauro_payload_walk.planner.velocity_command import VelocityCommand
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.diagnostics import NodeDiagnostics
from centauro_payload_walk.ros.input_wait import INPUT_WAIT_PARAM, SENSOR_TIMEOUT_PARAM, InputWait
from centauro_payload_walk.ros.node_main import run_node
from centauro_payload_walk.ros.parameters import ConfigParameters, ParamSpec
from centauro_payload_walk.terrain import Terrain

PARAMS = [ParamSpec(name, description, low, high) for name, (_, low, high, description) in PARAMETER_RANGES.items()]
# The terrain is part of the world the simulator built at start-up: read-only here.
PARAMS += [
    ParamSpec("terrain_step_enabled", "a step of terrain_step_height_m for x >= terrain_step_x_m", read_only=True),
    ParamSpec("terrain_step_x_m", "x of the step's front edge in world [m]", -5.0, 20.0, read_only=True),
    ParamSpec("terrain_step_height_m", "height of the step [m]", 0.0, 0.3, read_only=True),
    INPUT_WAIT_PARAM,
    ParamSpec("estimate_missed_periods", "the estimate is silent after this many 10 ms periods of sim time without "
              "one: degraded mode no_estimate (reactive: no new step, rest on four feet)", 1.0, 1000.0),
    ParamSpec("controller_missed_periods", "the controller is silent after this many 10 ms periods of sim time "
              "without a command: degraded mode no_controller (no new step; re-plan from the measured stance when "
              "it is back)", 1.0, 10000.0),
    SENSOR_TIMEOUT_PARAM,
]
MODES = (
    DegradedMode("no_estimate", "est_com_offset", Level.WARN,
                 "keeps the last offset; reactive: starts no new step, comes to rest on four feet"),
    DegradedMode("no_controller", "joint_command", Level.WARN,
                 "starts no new step; re-plans from the measured stance when the controller is back"),
    DegradedMode("no_joint_states", "joint_states", Level.ERROR,
                 "no step: the simulator (the robot) is silent", "wall"),
)
_STAMP_EPS = 1e-6  # periods; a stamp exactly on a 10 ms boundary starts the new period
_SAME_STAMP_S = 1e-6
_OFFSETS_KEPT = 4  # the previous step's estimate, and the current step's if it overtook its joint state


def _node_config(values: dict[str, Any]) -> tuple[PlannerConfig, float, dict[str, float]]:
    liveness = {name: float(values[name])
                for name in ("estimate_missed_periods", "controller_missed_periods", SENSOR_TIMEOUT_PARAM.name)}
    return PlannerConfig.from_parameters(values), float(values[INPUT_WAIT_PARAM.name]), liveness


class ComPlannerNode(Node):
    def __init__(self, node_name: str = NODE_NAME, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        robot = load_robot_model()
        self._joint_names = robot.joint_names
        self._params = ConfigParameters(self, PARAMS, _node_config, self._on_config)
        config, wait_s, liveness = self._params.config
        self.core = ComPlanner(config, robot, Terrain.from_parameters(self._params.values()))
        self._wait = InputWait(self, wait_s)
        self._stats = LoopStats(REFERENCE_PERIOD_S)
        self._rejected: Counter[str] = Counter()
        self._last_reason = ""
        self.diagnostics = NodeDiagnostics(self, self._stats, self._diagnostic_values, modes=MODES)
        self.diagnostics.set_status(DiagnosticStatus.WARN, "waiting for /joint_states")
        self._estimate_watch = SilenceDetector(REFERENCE_PERIOD_S, liveness["estimate_missed_periods"])
        self._controller_watch = SilenceDetector(REFERENCE_PERIOD_S, liveness["controller_missed_periods"])
        self.diagnostics.watch_wall("no_joint_states", liveness[SENSOR_TIMEOUT_PARAM.name])
        self.replans_from_measured_stance = 0
        self.steps_missed_away = 0  # gaps in this planner's own steps longer than the controller's silence

        self._frame = topic("planner_reference").frame
        self._reference_pub = self.create_publisher(MultiDOFJointTrajectory, topic_name("planner_reference"), 10)
        self._reference_layout = to_msg.planner_reference_layout(self._frame)  # written as CDR bytes
        self._contact_bytes: dict[tuple[bool, ...], bytes] = {}
        self._contacts_pub = self.create_publisher(UInt8MultiArray, topic_name("planner_contacts"), 10)
        self._plan_pub = self.create_publisher(Path, topic_name("planner_plan"), 10)
        self._zmp_pub = self.create_publisher(Path, topic_name("planner_zmp_plan"), 10)
        self._polygon_pub = self.create_publisher(PolygonStamped, topic_name("planner_support_polygon"), 10)
        self._markers_pub = self.create_publisher(MarkerArray, topic_name("planner_markers"), 10)
        self._pelvis_poses: deque[tuple[float, np.ndarray]] = deque(maxlen=_OFFSETS_KEPT)  # (stamp, pose (7,))
        self._model_poses: deque[tuple[float, np.ndarray]] = deque(maxlen=_OFFSETS_KEPT)  # the controller's
        self.create_subscription(Twist, topic_name("cmd_vel"), self._on_cmd_vel, 10)
        self.create_subscription(Vector3Stamped, topic_name("est_com_offset"), self._on_com_offset, 10)
        self.create_subscription(PointStamped, topic_name("est_com"), self._on_est_com, 10)
        self.create_subscription(Odometry, topic_name("est_base_odom"),
                                 partial(self._on_odom, "base_odom", self._pelvis_poses), 10)
        # joining a running graph whose estimator is joining too: the controller's model is in the graph's frame
        self.create_subscription(Odometry, topic_name("wbc_model_odom"),
                                 partial(self._on_odom, "model_odom", self._model_poses), 10)
        self._joint_states = from_msg.RawJointStates(frozenset(self._joint_names))
        self.create_subscription(JointState, topic_name("joint_states"), self._on_joint_states, 10, raw=True)
        # liveness only: the stamp is read from the raw bytes, the 39-joint message is never deserialised
        self.create_subscription(JointState, topic_name("joint_command"), self._on_joint_command, 10, raw=True)

        self._command: VelocityCommand | None = None
        self._com_offsets: deque[tuple[float, np.ndarray]] = deque(maxlen=_OFFSETS_KEPT)  # (stamp [s], (2,))
        self._com_offset_xy: np.ndarray | None = None  # the one the last step used
        self._estimated_com_xy: np.ndarray | None = None
        self._joining_since_s: float | None = None  # first joint state of a planner joining a running graph
        self.joined_from_controller = 0  # joins on the controller's model pelvis (no estimate came)
        self._last_stamp_s = -math.inf
        self._last_period: int | None = None
        self._last_step_s: float | None = None  # None: no step since start or the last reset
        self.last_reference: PlannerReference | None = None

    def _on_config(self, config: tuple[PlannerConfig, float, dict[str, float]]) -> None:
        self.core.set_config(config[0])
        self._wait.wait_s = config[1]
        self._estimate_watch.max_missed_periods = config[2]["estimate_missed_periods"]
        self._controller_watch.max_missed_periods = config[2]["controller_missed_periods"]
        self.diagnostics.watch_wall("no_joint_states", config[2][SENSOR_TIMEOUT_PARAM.name])

    # --- input -------------------------------------------------------------------------------------------------
    def _on_cmd_vel(self, msg: Twist) -> None:
        try:
            self._command = from_msg.velocity_command(msg, max(self._last_stamp_s, 0.0))
        except InputError as err:
            self._reject("cmd_vel", str(err))

    def _on_com_offset(self, msg: Vector3Stamped) -> None:
        try:
            offset_xy = from_msg.vector3(msg.vector)[:2]
        except InputError as err:
            self._reject("com_offset", str(err))
            return
        stamp = from_msg.stamp_s(msg.header.stamp)
        self._com_offsets.append((stamp, offset_xy))
        self._estimate_watch.heard(stamp)
        self._wait.offer(stamp)

    def _on_joint_command(self, data: bytes) -> None:
        try:
            self._controller_watch.heard(from_msg.header_stamp_s(data))
        except InputError as err:
            self._reject("joint_command", str(err))

    def _on_est_com(self, msg: PointStamped) -> None:
        try:
            self._estimated_com_xy = from_msg.vector3(msg.point)[:2]
        except InputError as err:
            self._reject("est_com", str(err))

    def _on_odom(self, what: str, poses: deque[tuple[float, np.ndarray]], msg: Odometry) -> None:
        try:
            pose = from_msg.pose(msg.pose.pose)
        except InputError as err:
            self._reject(what, str(err))
            return
        poses.append((from_msg.stamp_s(msg.header.stamp), pose))

    def _on_joint_states(self, data: bytes) -> None:
        try:
            joints = self._joint_states.sample(data)
            positions = from_msg.joint_positions(joints, self._joint_names)
        except InputError as err:
            self._reject("joint_states", str(err))
            return
        stamp = joints.stamp_s
        self.diagnostics.heard_wall("no_joint_states")
        if stamp < self._last_stamp_s:
            self.get_logger().info(f"time went back to {stamp:.3f} s: planner restarts from the measured joints")
            self._wait.cancel()
            self.core.reset()
            self._last_period = None
            self._last_step_s = None
            self._command = None
            self._com_offsets.clear()
            self._pelvis_poses.clear()
            self._model_poses.clear()
            self._joining_since_s = None
            self._estimate_watch.reset()
            self._controller_watch.reset()
        self._last_stamp_s = stamp
        period = math.floor(stamp / REFERENCE_PERIOD_S + _STAMP_EPS)
        if self._last_period is not None and period <= self._last_period:
            return
        start_pelvis = None
        if self._last_step_s is None and stamp > JOINING_AFTER_S and _newest_before(self._pelvis_poses, stamp) is None:
            # joining a running graph: the first step waits for the estimated pelvis (the graph's frame), or for a
            # while, then takes the controller's (a joining estimator waits for this planner's reference)
            self._joining_since_s = stamp if self._joining_since_s is None else self._joining_since_s
            model = _newest_before(self._model_poses, stamp)
            if model is None or stamp - self._joining_since_s < JOIN_WAIT_FOR_ESTIMATE_S:
                return
            start_pelvis = model[1]
            self.joined_from_controller += 1
            self.get_logger().info(f"no estimated pelvis for {stamp - self._joining_since_s:.2f} s: starting from "
                                   "the controller's model pelvis; resting until an estimate comes")
            self._estimate_watch.heard(stamp)  # silent from now on: no_estimate, at rest until the estimator joins
        self._last_period = period
        if self._last_step_s is not None and stamp - self._last_step_s > self._away_s():
            # this planner was away (paused, starved of CPU): what it did not hear meanwhile is no silence of its
            # inputs (their messages are still queued), so they count as silent from now on. Its plan ran on while
            # the controller held the robot: it starts over from the measured stance (README, Faults)
            self.get_logger().info(f"no step for {stamp - self._last_step_s:.2f} s: inputs counted from now, "
                                   "re-planning from the measured stance")
            self.steps_missed_away += 1
            self.core.reset()
            self.replans_from_measured_stance += 1
            for watch in (self._estimate_watch, self._controller_watch):
                if watch.last_heard_s is not None:
                    watch.heard(stamp)
        self._check_inputs(stamp)
        self._wait.release()  # a new period: the step held in the last one goes on without its estimate
        previous_s, self._last_step_s = self._last_step_s, stamp
        step = partial(self._step, stamp, self._command, positions, start_pelvis)
        estimate = _newest_before(self._com_offsets, stamp)  # a newer one belongs to a later step
        if previous_s is not None and (estimate is None or estimate[0] < previous_s - _SAME_STAMP_S):
            self._wait.hold(previous_s - _SAME_STAMP_S, step, before_s=stamp - _SAME_STAMP_S)
        else:
            step()

    def _away_s(self) -> float:
        """A gap between two steps longer than this (sim time): this planner was away."""
        return self._controller_watch.timeout_s

    def _check_inputs(self, stamp: float) -> None:
        """Degraded modes on sim time; the core's gait comes to rest while one that needs it is active."""
        no_estimate = self._estimate_watch.silent(stamp)
        no_controller = self._controller_watch.silent(stamp)
        self.diagnostics.set_mode("no_estimate", no_estimate, stamp)
        controller_back = self.diagnostics.modes.is_active("no_controller") and not no_controller
        self.diagnostics.set_mode("no_controller", no_controller, stamp)
        if controller_back:  # the robot stood still while the plan went on: start over from where it stands
            self.core.reset()
            self.replans_from_measured_stance += 1
        self.core.come_to_rest(no_controller or (no_estimate and self.core.config.use_estimated_offset))

    def _step(self, stamp: float, command: VelocityCommand | None, positions: np.ndarray,
              start_pelvis: np.ndarray | None = None) -> None:
        estimate = _newest_before(self._com_offsets, stamp)
        pelvis_before_s = stamp
        if estimate is not None:
            self._com_offset_xy = estimate[1]
            pelvis_before_s = min(stamp, estimate[0] + 2.0 * _SAME_STAMP_S)  # the odometry of the estimate's step
        pelvis = _newest_before(self._pelvis_poses, pelvis_before_s)
        pelvis_pose = start_pelvis if pelvis is None else pelvis[1]
        started = time.perf_counter()
        try:
            reference = self.core.step(stamp, command, self._com_offset_xy, positions, pelvis_pose)
        except InputError as err:
            self._reject("planner_step", str(err))
            return
        self._stats.record(time.perf_counter() - started)
        self._publish(reference)

    def _reject(self, what: str, reason: str) -> None:
        self._rejected[what] += 1
        self._last_reason = f"{what}: {reason}"
        self.diagnostics.reject(what, reason)

    # --- output ------------------------------------------------------------------------------------------------
    def _publish(self, reference: PlannerReference) -> None:
        stamp = reference.stamp_s
        self._reference_pub.publish(self._reference_layout.encode(stamp, to_msg.planner_reference_values(reference)))
        flags = tuple(reference.in_contact[leg] for leg in FOOT_KEYS)
        if flags not in self._contact_bytes:  # 16 possible messages: each serialised once
            self._contact_bytes[flags] = serialize_message(to_msg.contact_flags(reference.in_contact))
        self._contacts_pub.publish(self._contact_bytes[flags])
        # the rest is for viewers and recorders only: not built while nobody subscribes (~5 ms a plan, measured)
        if self._polygon_pub.get_subscription_count():
            self._polygon_pub.publish(to_msg.polygon_stamped(stamp, self._frame, list(reference.support_polygon_m)))
        stats = self.core.last_solve_stats
        plan = reference.plan
        if stats is not None and stats.stamp_s == stamp:  # a solve (or a skipped one) happened at this step
            if plan is not None and plan.solve_stamp_s == stamp:
                com = np.column_stack([plan.com_xy_m, np.full(len(plan.times_s), plan.com_height_m)])
                ground_z = float(np.mean(reference.support_polygon_m[:, 2]))
                zmp = np.column_stack([plan.zmp_xy_m, np.full(len(plan.times_s), ground_z)])
                if self._plan_pub.get_subscription_count():
                    self._plan_pub.publish(to_msg.path(stamp, self._frame, plan.times_s, com))
                if self._zmp_pub.get_subscription_count():
                    self._zmp_pub.publish(to_msg.path(stamp, self._frame, plan.times_s, zmp))
            if self._markers_pub.get_subscription_count():
                self._markers_pub.publish(to_msg.planner_markers(reference, self._frame))
            if stats.solved:
                self.diagnostics.set_status(DiagnosticStatus.OK, "walking" if self.core.walking else "standing")
            else:
                self.diagnostics.set_status(
                    DiagnosticStatus.ERROR, f"solve failed ({stats.status}): following the previous plan"
                )
        self.last_reference = reference

    def _diagnostic_values(self) -> dict[str, object]:
        config = self.core.config
        values: dict[str, object] = {
            "mode": "reactive" if config.use_estimated_offset else "nominal",
            "walking": self.core.walking,
            "late_estimates": self._wait.late_steps,
            "touchdowns_pulled_in": self.core.touchdowns_pulled_in,  # footholds moved to within the leg's reach
            "last_pull_in_m": self.core.last_pull_in_m,
            "held_for_estimate": self._wait.held_steps,
            "estimate_absent": self._wait.absent,
            "resting": self.core.resting,
            "replans_from_measured_stance": self.replans_from_measured_stance,
            "away_gaps": self.steps_missed_away,
            "restarts_after_failed_solves": self.core.restarts_after_failures,
            "joined_from_controller": self.joined_from_controller,
            "last_rejection": self._last_reason,
        }
        values.update({f"rejected_{what}": count for what, count in self._rejected.items()})
        stats = self.core.last_solve_stats
        if stats is not None:
            values.update({
                "solve_time_ms": 1e3 * stats.solve_time_s,
                "replan_time_ms": 1e3 * stats.total_time_s,
                "solve_iterations": stats.iterations,
                "solve_status": stats.status,
                "warm_start_used": stats.warm_start_used,
                "solve_failures_total": stats.failures_total,
            })
        lag = self.core.pelvis_lag_m
        if lag is not None:  # the real robot behind its plan
            values["pelvis_lag_forward_m"], values["pelvis_lag_left_m"] = float(lag[0]), float(lag[1])
        reference = self.last_reference
        if reference is not None and self._estimated_com_xy is not None:
            offset = self._com_offset_xy if self._com_offset_xy is not None else np.zeros(2)
            # planned true CoM (c + c_e) against the estimator's c_hat + c_e_hat
            values["com_tracking_error_m"] = float(
                np.linalg.norm(reference.com_position_m[:2] + offset - self._estimated_com_xy)
            )
        return values


def _newest_before(
    entries: deque[tuple[float, np.ndarray]], before_s: float
) -> tuple[float, np.ndarray] | None:
    """The newest (stamp, value) stamped before `before_s`."""
    earlier = [entry for entry in entries if entry[0] < before_s - _SAME_STAMP_S]
    return max(earlier, key=lambda entry: entry[0]) if earlier else None


def main() -> int:
    return run_node(ComPlannerNode)
