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
than the last one (simulator reset) drops a held step and restarts the planner from the measured joints. When to
step, join or re-plan and from which inputs is decided by the ROS-free `planner.rejoin.PlannerRejoin`.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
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
from centauro_payload_walk.degraded_modes import DegradedMode, Level
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.planner.com_planner import ComPlanner
from centauro_payload_walk.planner.config import NODE_NAME, PARAMETER_RANGES, REFERENCE_PERIOD_S, PlannerConfig
from centauro_payload_walk.planner.reference import PlannerReference
from centauro_payload_walk.planner.rejoin import LivenessConfig, PlannerRejoin, Replan, Stamped, StepInputs
from centauro_payload_walk.planner.velocity_command import VelocityCommand
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.diagnostics import NodeDiagnostics
from centauro_payload_walk.ros.input_clock import InputClock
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
    ParamSpec("held_replan_periods", "a gap of this many 10 ms periods of sim time in the planner's own steps or in "
              "the controller's commands means the robot was held while the plan ran on: re-plan from the measured "
              "stance (the controller holds after its reference_timeout_s)", 1.0, 10000.0),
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


def _node_config(values: dict[str, Any]) -> tuple[PlannerConfig, float, LivenessConfig, float]:
    liveness = LivenessConfig(float(values["estimate_missed_periods"]), float(values["controller_missed_periods"]),
                              float(values["held_replan_periods"]))
    return (PlannerConfig.from_parameters(values), float(values[INPUT_WAIT_PARAM.name]), liveness,
            float(values[SENSOR_TIMEOUT_PARAM.name]))


class ComPlannerNode(Node):
    def __init__(self, node_name: str = NODE_NAME, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        robot = load_robot_model()
        self._joint_names = robot.joint_names
        self._params = ConfigParameters(self, NODE_NAME, PARAMS, _node_config, self._on_config)
        config, wait_s, liveness, sensor_timeout_s = self._params.config
        self.core = ComPlanner(config, robot, Terrain.from_parameters(self._params.values()))
        self._wait = InputWait(self, wait_s)
        self._stats = LoopStats(REFERENCE_PERIOD_S)
        self._rejected: Counter[str] = Counter()
        self._last_reason = ""
        self.diagnostics = NodeDiagnostics(self, self._stats, self._diagnostic_values, modes=MODES)
        self._input_clock = InputClock(self)  # sim time from /joint_states, no /clock subscription
        self.diagnostics.set_status(DiagnosticStatus.WARN, "waiting for /joint_states")
        self.rejoin = PlannerRejoin(liveness)  # when to step the core, re-plan, join; the inputs' silence
        self.diagnostics.watch_wall("no_joint_states", sensor_timeout_s)

        self._frame = topic("planner_reference").frame
        self._reference_pub = self.create_publisher(MultiDOFJointTrajectory, topic_name("planner_reference"), 10)
        self._reference_layout = to_msg.planner_reference_layout(self._frame)  # written as CDR bytes
        self._contact_bytes: dict[tuple[bool, ...], bytes] = {}
        self._contacts_pub = self.create_publisher(UInt8MultiArray, topic_name("planner_contacts"), 10)
        self._plan_pub = self.create_publisher(Path, topic_name("planner_plan"), 10)
        self._zmp_pub = self.create_publisher(Path, topic_name("planner_zmp_plan"), 10)
        self._polygon_pub = self.create_publisher(PolygonStamped, topic_name("planner_support_polygon"), 10)
        self._markers_pub = self.create_publisher(MarkerArray, topic_name("planner_markers"), 10)
        self.create_subscription(Twist, topic_name("cmd_vel"), self._on_cmd_vel, 10)
        # the estimator's and controller's outputs as bytes, read through their fixed layouts (ros/from_msg.py Raw*)
        self._com_offsets, self._est_coms = from_msg.RawXyz(Vector3Stamped), from_msg.RawXyz(PointStamped)
        self.create_subscription(Vector3Stamped, topic_name("est_com_offset"), self._on_com_offset, 10, raw=True)
        self.create_subscription(PointStamped, topic_name("est_com"), self._on_est_com, 10, raw=True)
        self.create_subscription(Odometry, topic_name("est_base_odom"),
                                 partial(self._on_odom, "base_odom", self.rejoin.heard_pelvis, from_msg.RawOdometry()),
                                 10, raw=True)
        # joining a running graph whose estimator is joining too: the controller's model is in the graph's frame
        self.create_subscription(Odometry, topic_name("wbc_model_odom"),
                                 partial(self._on_odom, "model_odom", self.rejoin.heard_model_pelvis,
                                         from_msg.RawOdometry()), 10, raw=True)
        self._joint_states = from_msg.RawJointStates(frozenset(self._joint_names))
        self.create_subscription(JointState, topic_name("joint_states"), self._on_joint_states, 10, raw=True)
        # liveness only: the stamp is read from the raw bytes, the 39-joint message is never deserialised
        self.create_subscription(JointState, topic_name("joint_command"), self._on_joint_command, 10, raw=True)

        self._command: VelocityCommand | None = None
        self._com_offset_xy: np.ndarray | None = None  # the one the last step used
        self._estimated_com_xy: np.ndarray | None = None
        self._last_stamp_s = 0.0  # of the latest joint state: /cmd_vel is stamped with it
        self.last_reference: PlannerReference | None = None

    def _on_config(self, config: tuple[PlannerConfig, float, LivenessConfig, float]) -> None:
        self.core.set_config(config[0])
        self._wait.wait_s = config[1]
        self.rejoin.set_liveness(config[2])
        self.diagnostics.watch_wall("no_joint_states", config[3])

    # --- input -------------------------------------------------------------------------------------------------
    def _on_cmd_vel(self, msg: Twist) -> None:
        try:
            self._command = from_msg.velocity_command(msg, self._last_stamp_s)
        except InputError as err:
            self._reject("cmd_vel", str(err))

    def _on_com_offset(self, data: bytes) -> None:
        try:
            stamp, offset = self._com_offsets.stamped_xyz(data)
            self.rejoin.heard_estimate(Stamped(stamp, offset[:2]))
        except InputError as err:
            self._reject("com_offset", str(err))
            return
        self._wait.offer(stamp)

    def _on_joint_command(self, data: bytes) -> None:
        try:
            self.rejoin.heard_command(from_msg.header_stamp_s(data))
        except InputError as err:
            self._reject("joint_command", str(err))

    def _on_est_com(self, data: bytes) -> None:
        try:
            self._estimated_com_xy = self._est_coms.stamped_xyz(data)[1][:2]
        except InputError as err:
            self._reject("est_com", str(err))

    def _on_odom(self, what: str, heard: Callable[[Stamped], None], odometry: from_msg.RawOdometry,
                 data: bytes) -> None:
        try:
            heard(Stamped(*odometry.stamped_pose(data)))
        except InputError as err:
            self._reject(what, str(err))

    def _on_joint_states(self, data: bytes) -> None:
        try:
            joints = self._joint_states.sample(data)
            positions = from_msg.joint_positions(joints, self._joint_names)
        except InputError as err:
            self._reject("joint_states", str(err))
            return
        stamp = joints.stamp_s
        self._input_clock.advance_s(stamp)
        self.diagnostics.heard_wall("no_joint_states")
        self._last_stamp_s = max(stamp, 0.0)
        decision = self.rejoin.joint_state(stamp, self.core.config.use_estimated_offset)
        if decision.replan is Replan.TIME_WENT_BACK:
            self._wait.cancel()  # a step held for the run that is gone
            self._command = None
        if decision.message:
            self.get_logger().info(decision.message)
        if not decision.step:
            return
        self.diagnostics.set_mode("no_estimate", decision.no_estimate, stamp)
        self.diagnostics.set_mode("no_controller", decision.no_controller, stamp)
        self._wait.release()  # a new period: the step held in the last one goes on without its estimate
        step = partial(self._step, stamp, self._command, positions, decision.come_to_rest)
        if decision.wait_for_estimate is not None:
            needed_s, before_s = decision.wait_for_estimate
            self._wait.hold(needed_s, step, before_s=before_s)
        else:
            step()

    def _step(self, stamp: float, command: VelocityCommand | None, positions: np.ndarray, come_to_rest: bool) -> None:
        inputs = self.rejoin.step_inputs(stamp)
        if inputs is None:  # a re-plan without a pelvis of its moment: nothing published, the controller holds
            return
        if inputs.replan is not None:
            self.core.reset()
        self.core.come_to_rest(come_to_rest)
        if inputs.com_offset is not None:
            self._com_offset_xy = inputs.com_offset.value
        pelvis_pose = None if inputs.pelvis is None else inputs.pelvis.value
        started = time.perf_counter()
        try:
            reference = self.core.step(stamp, command, self._com_offset_xy, positions, pelvis_pose)
        except InputError as err:
            self._reject("planner_step", str(err))
            return
        self._stats.record(time.perf_counter() - started)
        if inputs.replan is not None:
            self.get_logger().info(_replanned(inputs, reference))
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
            "held_for_estimate": self._wait.held_steps,
            "estimate_absent": self._wait.absent,
            "resting": self.core.resting,
            "replans_from_measured_stance": self.rejoin.replans_from_measured_stance,
            "away_gaps": self.rejoin.steps_missed_away,
            "restarts_after_failed_solves": self.core.restarts_after_failures,
            "front_touchdowns_pelvis_raised": self.core.front_touchdowns_pelvis_raised,
            "joined_from_controller": self.rejoin.joined_from_controller,
            "replans_waiting_for_pose": self.rejoin.replans_waiting_for_pose,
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
        reach = self.core.last_front_reach_m
        if reach is not None:
            values["last_front_reach_m"] = reach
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


def _replanned(inputs: StepInputs, reference: PlannerReference) -> str:
    """One line per re-plan: what it started from and what it plans (docs/faults_history.md)."""
    pelvis, estimate = inputs.pelvis, inputs.com_offset
    start = "no pelvis" if pelvis is None else (
        f"{inputs.pelvis_source} pelvis of {pelvis.stamp_s:.3f} s at ({pelvis.value[0]:.3f}, {pelvis.value[1]:.3f})")
    start += "" if estimate is None else f", the estimate of {estimate.stamp_s:.3f} s"
    feet = " ".join(f"{leg}{'' if reference.in_contact[leg] else '^'}({p[0]:.3f},{p[1]:.3f},{p[2]:.3f})"
                    for leg, p in reference.foot_position_m.items())
    com, velocity = reference.com_position_m, reference.com_velocity_mps
    return (f"re-planned ({inputs.replan.value if inputs.replan else ''}) at {inputs.stamp_s:.3f} s from the joints "
            f"of then and the {start}: CoM ({com[0]:.3f}, {com[1]:.3f}) at ({velocity[0]:.3f}, {velocity[1]:.3f}) "
            f"m/s, feet {feet}")


def main() -> int:
    return run_node(ComPlannerNode)
