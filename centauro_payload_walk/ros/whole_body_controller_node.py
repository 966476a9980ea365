"""`whole_body_controller` node: the 2-level HQP of paper Sec. III-C behind its topics (see msg_defs/topics.yaml).

Driven by /joint_states in lockstep: every joint state (sim time t) gets one ~/joint_command stamped exactly t,
which the simulator applies `command_latency_ticks` later (config/shared.yaml, read at start). The first joint
state, and any that goes back in time (simulator reset), resets the controller to the measured joints. A tick uses
the planner reference `controller.reference.reference_stamp_s` chooses for that latency (as the headless runner
does); in lockstep the simulator published the tick only after that reference, and a tick whose reference DDS has
not delivered yet is held until it arrives, at most `input_wait_s` of wall time (ros/input_wait.py; 0 in real
time). Until a planner reference arrives, or when it is older than `reference_timeout_s`, the controller holds the
posture. The joint state and the latest /imu/data feed the core's own base state (IMU orientation + leg odometry),
which keeps the model on the measured stance feet; it does not need the estimator.
In the simulator's loop (`in_loop=True`, sim_bridge/bridge_with_controller.py, `payload_walk up
--controller-in-bridge`): the simulator calls `step_in_loop` with the sensors of each tick it just published and
applies the command returned; the node then has no /joint_states or /imu/data subscription (no DDS hop on the 200 Hz
chain) and never holds a tick. Everything else is as above: parameters, /diagnostics, the planner's topics, and the
command and model odometry still published for observers. In lockstep the simulator waits for the planner reference
through `report_references_to` (a reference with its contact flags) instead of its own subscription, so the tick
after it never runs before this node has both.
Malformed input is counted and dropped.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter, deque
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from centauro_payload_walk.contract import topic, topic_name
from centauro_payload_walk.controller.config import NODE_NAME, RANGES, ControllerConfig
from centauro_payload_walk.controller.reference import (
    MAX_COMMAND_LATENCY_TICKS,
    ControllerReference,
    reference_stamp_s,
)
from centauro_payload_walk.controller.whole_body_controller import (
    ARM_TARGET_JOINTS,
    WholeBodyController,
    touchdown_knee_values,
)
from centauro_payload_walk.degraded_modes import DegradedMode, Level
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.planner.config import JOINING_AFTER_S, REFERENCE_PERIOD_S
from centauro_payload_walk.robot_model import BASE_FRAME, JOINT_GROUPS, SERVO_GAIN_PARAMETERS, load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.cdr_layout import CdrLayout
from centauro_payload_walk.ros.diagnostics import NodeDiagnostics
from centauro_payload_walk.ros.input_clock import InputClock
from centauro_payload_walk.ros.input_wait import INPUT_WAIT_PARAM, SENSOR_TIMEOUT_PARAM, InputWait
from centauro_payload_walk.ros.node_main import run_node
from centauro_payload_walk.ros.parameters import ConfigParameters, ParamSpec
from centauro_payload_walk.sensor_samples import ImuSample, JointCommand, JointStateSample

_DESCRIPTIONS = {
    "control_period_s": "integration step = the simulator's control tick [s]",
    "weight_com": "level 1: CoM tracking weight (Table II: 1.0)",
    "weight_pelvis_orientation": "level 1: pelvis orientation weight (Table II: 0.1)",
    "weight_legs": "level 2: foot position + tilt weight (Table II: 1.0)",
    "weight_arms": "level 2: hand pose (relative to the pelvis) weight (Table II: 1.0)",
    "weight_upper_body": "level 2: torso/arm/head posture weight (Table II: 0.1)",
    "gain_com": "CoM feedback gain K [1/s]",
    "gain_pelvis_orientation": "pelvis orientation feedback gain K [1/s]",
    "gain_legs": "foot feedback gain K [1/s]",
    "gain_arms": "hand feedback gain K [1/s]",
    "gain_upper_body": "posture feedback gain K [1/s]",
    "damping": "lambda of lambda |dq|^2, both levels",
    "velocity_limit_scale": "fraction of the URDF joint velocity limits the QP may use",
    "reference_timeout_s": "hold the posture when the planner reference is older than this (sim time) [s]",
    "arm_velocity_cap_radps": "fastest joint rate toward a new ~/arm_reference pose [rad/s]",
    "alignment_gain": "rate at which the model is moved onto the measured stance feet (x, y, yaw) [1/s]; 0 = open loop",
    "rocking_damping": "share of the measured roll / pitch rate beyond the commanded one the pelvis turns against",
    "sway_damping": "share of the measured horizontal CoM velocity beyond the commanded one the CoM moves against",
    "front_landing_knee_rad": "front knees kept at least this bent from lift-off until the foot is loaded again, the "
                              "landed foot then held where it landed [rad]; 0 = off",
    "front_swing_lowering_m": "CoM target this far below the planner's while a front foot is in its planned swing or "
                              "not loaded again yet, so the front leg reaches the ground bent [m]; 0 = off",
    "front_swing_lowering_ramp_s": "time the front-swing lowering takes to come in and to go out [s]",
    "early_landing_height_m": "a foot the base state has loaded again in its planned swing, coming down within this "
                              "height of its lift-off point, is held there in the plane, not dragged on along the "
                              "rest of its swing [m]; 0 = off",
    "zmp_feedback_gain": "the CoM reference's offset moves at this times the high-passed error of the base state's "
                         "CoP (eq. (9) forces) over the plan's ZMP, in x, y [1/s]; 0 = off",
    "zmp_feedback_highpass_s": "time constant of the low-pass taken off that error (its slow part: the payload "
                               "offset, the frames' drift) and of the offset's leak back to 0 [s]",
    "odometry_full_load_n": "base state: a stance foot counts in the leg odometry in proportion to its eq. (9) normal "
                            "force up to this [N]; 0 = all alike",
    **{f"{kind}_{group}": f"the {group} joints' position servo {unit}, the simulator's as it applied them when this "
       "node started (the launchers pass its servo_gains_file; set them on sim_bridge): a restart mid-walk seeds the "
       "model at the setpoint the joints hold, from the measured torques; read at start"
       for group in JOINT_GROUPS for kind, unit in (("kp", "stiffness [N m/rad]"), ("kd", "damping [N m s/rad]"))},
}
# read at start: the control tick, and the servo gains, which mirror the simulator's (runtime_parameters.py)
_READ_ONLY = frozenset({"control_period_s", *SERVO_GAIN_PARAMETERS})
PARAMS = [
    ParamSpec(name, _DESCRIPTIONS[name], *RANGES[name], read_only=name in _READ_ONLY)
    for name in (field.name for field in dataclasses.fields(ControllerConfig))
] + [
      INPUT_WAIT_PARAM, SENSOR_TIMEOUT_PARAM,  # after the wait the tick goes on with the reference it has
      ParamSpec("command_latency_ticks", "ticks from a command's stamp to the step it drives, as the simulator applies "
                "it (config/shared.yaml); chooses the reference each tick tracks; read at start", 0,
                MAX_COMMAND_LATENCY_TICKS, read_only=True)]
MODES = (
    # the core holds once the reference is older than reference_timeout_s (sim time): that is this mode
    DegradedMode("no_reference", "planner_reference", Level.WARN,
                 "holds the current stance and posture (every foot latched where it is)"),
    DegradedMode("no_joint_states", "joint_states", Level.ERROR,
                 "no command: the simulator (the robot) is silent", "wall"),
)
_REFERENCES_KEPT = 4  # the planner runs at most a step or two ahead of a tick in lockstep


def _node_config(values: dict[str, Any]) -> tuple[ControllerConfig, float, float]:
    return (ControllerConfig.from_parameters(values), float(values[INPUT_WAIT_PARAM.name]),
            float(values[SENSOR_TIMEOUT_PARAM.name]))


class WholeBodyControllerNode(Node):
    def __init__(self, node_name: str = NODE_NAME, in_loop: bool = False, **kwargs: Any) -> None:
        """`in_loop`: stepped by the simulator in its process (`step_in_loop`), not by /joint_states."""
        super().__init__(node_name, **kwargs)
        self._robot = load_robot_model()
        self._joint_index = {name: i for i, name in enumerate(self._robot.joint_names)}
        self._known_joints = frozenset(self._robot.joint_names)
        self._arm_joints = frozenset(ARM_TARGET_JOINTS)
        self._params = ConfigParameters(self, NODE_NAME, PARAMS, _node_config, self._on_config)
        config, wait_s, sensor_timeout_s = self._params.config
        self.core = WholeBodyController(config, self._robot)
        self._wait = InputWait(self, wait_s)
        self._stats = LoopStats(self.core.config.control_period_s)
        self._rejected: Counter[str] = Counter()
        self._last_reason = ""
        self.qp_fallbacks = 0
        self.commands_sent = 0
        self.duplicate_ticks = 0  # joint states of a tick already commanded (dropped, counted)
        self.diagnostics = NodeDiagnostics(self, self._stats, self._diagnostic_values, modes=MODES)
        # sim time from the ticks' joint states (over DDS or in the simulator's loop), no /clock subscription
        self._input_clock = InputClock(self)
        self.diagnostics.watch_wall("no_joint_states", sensor_timeout_s)
        self._had_reference = False  # before the first reference the controller is starting, not degraded
        self.diagnostics.set_status(DiagnosticStatus.WARN, "waiting for /joint_states")

        self._publisher = self.create_publisher(JointState, topic_name("joint_command"), 10)
        self._command_layouts: dict[tuple[str, ...], CdrLayout] = {}  # by joint names: written as CDR bytes
        self._model_odom_pub = self.create_publisher(Odometry, topic_name("wbc_model_odom"), 10)
        self._model_odom_period: int | None = None
        self._odom_frame = topic("wbc_model_odom").frame
        self._model_odom_layout = to_msg.odometry_layout(self._odom_frame, BASE_FRAME)  # written as CDR bytes
        # Real time (input_wait_s 0) depth 1: a controller running late skips to the newest tick instead of working
        # off a backlog of stale ones. Lockstep: with L ticks of command latency the simulator publishes up to L + 1
        # ticks ahead of the commands it has (it steps tick k with the command of tick k - L), and a lost one would
        # stall it for command_timeout: depth L + 1 loses none. Both read at start.
        self._latency_ticks = int(self._params.values()["command_latency_ticks"])
        depth = 1 if wait_s == 0.0 else 1 + self._latency_ticks
        self.in_loop = in_loop
        self._joint_states = from_msg.RawJointStates(self._known_joints)
        self._imu_samples = from_msg.RawImu()
        if not in_loop:
            self.create_subscription(JointState, topic_name("joint_states"), self._on_joint_states, depth, raw=True)
            self.create_subscription(Imu, topic_name("imu"), self._on_imu, 10, raw=True)
        self._report_reference: Callable[[float], None] | None = None  # in the loop: the simulator's lockstep
        self._contacts_owed = self._contacts_ahead = False  # the newest reference without / flags before it
        self._raw_references = from_msg.RawControllerReference()
        self.create_subscription(MultiDOFJointTrajectory, topic_name("planner_reference"), self._on_reference, 10,
                                 raw=True)
        self.create_subscription(UInt8MultiArray, topic_name("planner_contacts"), self._on_contacts, 10)
        self.create_subscription(JointState, topic_name("arm_reference"), self._on_arm_reference, 10)

        self._reference: ControllerReference | None = None  # the newest received
        self._references: deque[ControllerReference] = deque(maxlen=_REFERENCES_KEPT)
        self._contacts: dict[str, bool] | None = None
        self._imu: ImuSample | None = None
        self._pending_arm_goal: tuple[tuple[str, ...], np.ndarray] | None = None
        self._last_stamp_s = -math.inf
        self._started_in_running_graph = False  # first joint state after JOINING_AFTER_S: a restart

    # --- parameters --------------------------------------------------------------------------------------------
    def _on_config(self, config: tuple[ControllerConfig, float, float]) -> None:
        self.core.set_config(config[0])
        self._wait.wait_s = config[1]
        self.diagnostics.watch_wall("no_joint_states", config[2])

    # --- input -------------------------------------------------------------------------------------------------
    def _on_reference(self, data: bytes) -> None:
        try:
            self._reference = self._raw_references.reference(data, self._contacts)
        except InputError as err:
            self._reject("reference", str(err))
            return
        self._references.append(self._reference)
        self._wait.offer(self._reference.stamp_s)
        if self._report_reference is not None:  # the planner publishes a step's contact flags right after it
            self._contacts_owed = not self._contacts_ahead
            self._contacts_ahead = False
            if not self._contacts_owed:
                self._report_reference(self._reference.stamp_s)

    def _on_contacts(self, msg: UInt8MultiArray) -> None:
        try:
            self._contacts = from_msg.contact_flags(msg)
        except InputError as err:
            self._reject("contacts", str(err))
            return
        if self._reference is not None:
            self._reference = dataclasses.replace(self._reference, in_contact=self._contacts)
            self._references[-1] = self._reference
        if self._report_reference is not None:
            self._contacts_ahead = not self._contacts_owed  # DDS does not order the two topics
            if self._contacts_owed and self._reference is not None:
                self._contacts_owed = False
                self._report_reference(self._reference.stamp_s)

    def _on_arm_reference(self, msg: JointState) -> None:
        try:
            target = from_msg.joint_state(msg, self._arm_joints)
            self.core.set_arm_target(target.names, target.position_rad)
        except InputError as err:
            self._reject("arm_reference", str(err))
            return
        if self._last_stamp_s == -math.inf:  # the first joint state resets the core: keep the goal for after it
            self._pending_arm_goal = (target.names, target.position_rad)

    def _on_imu(self, data: bytes) -> None:
        try:
            self._imu = self._imu_samples.sample(data)
        except InputError as err:
            self._reject("imu", str(err))

    def report_references_to(self, report: Callable[[float], None]) -> None:
        """In the simulator's loop: `report(stamp_s)` once this node has the planner reference of `stamp_s` and its
        contact flags (the simulator's lockstep waits for that instead of its own subscription)."""
        self._report_reference = report

    def step_in_loop(self, joints: JointStateSample, imu: ImuSample) -> JointCommand | None:
        """The simulator's tick, in its process: the sensors it just published -> the command for that tick (also
        published), None if the tick gets none (a repeated tick, a refused step). Never held for a reference: in
        lockstep the simulator published the tick only after this node reported it (`report_references_to`)."""
        started = time.perf_counter()
        self._imu = imu
        if not self._accept_tick(joints):
            return None
        return self._command(joints, started)

    def _on_joint_states(self, data: bytes) -> None:
        started = time.perf_counter()
        self._wait.release()  # a newer tick: the bridge gave up waiting for the held one
        try:
            joints = self._joint_states.sample(data)
        except InputError as err:
            self._reject("joint_states", str(err))
            return
        if not self._accept_tick(joints):
            return
        needed_s = self._needed_reference_s(joints.stamp_s)
        if self._reference is not None and self._reference.stamp_s < needed_s:
            self._wait.hold(needed_s, partial(self._command, joints, started))
            return
        self._command(joints, started)

    def _accept_tick(self, joints: JointStateSample) -> bool:
        """Whether `joints` is a new tick to command; resets the controller on the first one and on a time jump
        back (simulator reset)."""
        self._input_clock.advance_s(joints.stamp_s)
        self.diagnostics.heard_wall("no_joint_states")
        if joints.stamp_s == self._last_stamp_s:
            self.duplicate_ticks += 1
            return False  # this tick has its command already
        if joints.stamp_s < self._last_stamp_s:
            self.get_logger().info(f"time went back to {joints.stamp_s:.3f} s: controller reset")
            self._last_stamp_s = -math.inf
            self._reference = None
            self._references.clear()
            self._contacts = None
            self._had_reference = False
            self._contacts_owed = self._contacts_ahead = False
        if self._last_stamp_s == -math.inf:
            if set(joints.names) != self._known_joints:
                self._reject("joint_states", "the first joint state must hold all joints (it sets the posture)")
                return False
            order = [self._joint_index[n] for n in joints.names]
            positions, velocities, efforts = (np.empty(self._robot.n_joints) for _ in range(3))
            positions[order], velocities[order], efforts[order] = (joints.position_rad, joints.velocity_radps,
                                                                   joints.effort_nm)
            self._started_in_running_graph = joints.stamp_s > JOINING_AFTER_S
            self.core.reset(positions, in_running_graph=self._started_in_running_graph,
                            joint_velocities_radps=velocities, joint_efforts_nm=efforts)
            if self._pending_arm_goal is not None:
                self.core.set_arm_target(*self._pending_arm_goal)  # validated when it arrived
                self._pending_arm_goal = None
        self._last_stamp_s = joints.stamp_s
        return True

    def _needed_reference_s(self, tick_s: float) -> float:
        """Stamp of the planner reference the tick at `tick_s` tracks, less a tolerance."""
        period_s = self.core.config.control_period_s
        return reference_stamp_s(tick_s, period_s, REFERENCE_PERIOD_S, self._latency_ticks) - 1e-6

    def _reference_for(self, tick_s: float) -> ControllerReference | None:
        """The newest reference of a planner step this tick may use: one that overtook it is not (lockstep)."""
        needed_s = self._needed_reference_s(tick_s)
        usable = [r for r in self._references if r.stamp_s <= needed_s + 2e-6]
        if usable:
            return max(usable, key=lambda r: r.stamp_s)
        return min(self._references, key=lambda r: r.stamp_s) if self._references else None

    def _command(self, joints: JointStateSample, started: float) -> JointCommand | None:
        reference = self._reference_for(joints.stamp_s)
        if self._imu is None and self._started_in_running_graph:
            reference = None  # hold until the base state can join the planner's frame (core: `_join_frame`)
        try:
            command = self.core.step(joints.stamp_s, reference, joints, self._imu)
        except InputError as err:
            self._reject("controller_step", str(err))
            return None
        self._had_reference = self._had_reference or self._reference is not None
        self.diagnostics.set_mode("no_reference", self._had_reference and not self.core.stats.tracking,
                                  joints.stamp_s)
        layout = self._command_layouts.get(command.names)
        if layout is None:
            layout = self._command_layouts.setdefault(command.names, to_msg.joint_command_layout(command.names))
        # stamped exactly with the tick's stamp (to the ns): lockstep matches it
        self._publisher.publish(layout.encode(joints.stamp_s, np.concatenate([command.position_rad,
                                                                               command.velocity_radps])))
        self.commands_sent += 1
        period = math.floor(joints.stamp_s / REFERENCE_PERIOD_S + 1e-6)
        # on the planner's 10 ms steps, as the headless runner logs it; not before a restarted model is placed
        if period != self._model_odom_period and self.core.model_placed:
            self._model_odom_period = period
            q = self.core.model_configuration  # pose, then a zero twist
            self._model_odom_pub.publish(self._model_odom_layout.encode(joints.stamp_s, np.concatenate([q[:7],
                                                                                                       np.zeros(6)])))
        self._stats.record(time.perf_counter() - started)
        self._update_status()
        return command

    def _update_status(self) -> None:
        stats = self.core.stats
        if stats.level1_status != "solved" or stats.level2_status != "solved":
            self.qp_fallbacks += 1
            self.diagnostics.set_status(
                DiagnosticStatus.WARN, f"QP fallback: level 1 {stats.level1_status}, level 2 {stats.level2_status}"
            )
        elif not stats.tracking:
            reason = "no reference yet" if self._reference is None else "stale reference"
            self.diagnostics.set_status(DiagnosticStatus.WARN, f"holding the posture: {reason}")
        else:
            self.diagnostics.set_status(DiagnosticStatus.OK, "tracking")

    def _reject(self, what: str, reason: str) -> None:
        self._rejected[what] += 1
        self._last_reason = f"{what}: {reason}"
        self.diagnostics.reject(what, reason)

    # --- diagnostics -------------------------------------------------------------------------------------------
    def _diagnostic_values(self) -> dict[str, object]:
        stats = self.core.stats
        values: dict[str, object] = {
            "controller_cycle_ms": 1e3 * stats.cycle_time_s,
            "tracking": stats.tracking,
            "level1_status": stats.level1_status,
            "level2_status": stats.level2_status,
            "level1_iterations": stats.level1_iterations,
            "level2_iterations": stats.level2_iterations,
            "active_position_limits": stats.active_position_limits,
            "active_velocity_limits": stats.active_velocity_limits,
            "com_error_m": stats.com_error_m,
            "hierarchy_residual": stats.hierarchy_residual,
            "alignment_offset_m": stats.alignment_offset_m,
            "alignment_yaw_rad": stats.alignment_yaw_rad,
            "base_state_rejections": stats.base_state_rejections,
            "touchdowns": stats.touchdowns,
            "straight_knee_touchdowns": stats.straight_touchdowns,
            "touchdowns_shortened": stats.touchdowns_shortened,
            "last_shortening_m": stats.last_shortening_m,
            "early_landings_held": stats.early_landings_held,
            "last_early_landing_m": stats.last_early_landing_m,
            "qp_fallbacks": self.qp_fallbacks,
            "commands_sent": self.commands_sent,
            "late_references": self._wait.late_steps,
            "held_for_reference": self._wait.held_steps,
            "reference_absent": self._wait.absent,
            "frame_joins": self.core.frame_joins,
            "last_frame_shift_m": self.core.last_frame_shift_m,
            "duplicate_ticks": self.duplicate_ticks,
            "last_rejection": self._last_reason,
        }
        values.update(touchdown_knee_values(stats))
        if self._reference is not None and math.isfinite(self._last_stamp_s):
            values["reference_age_s"] = self._last_stamp_s - self._reference.stamp_s
        if self._imu is not None:
            values["imu_model_orientation_deg"] = math.degrees(self.core.orientation_discrepancy_rad(self._imu))
        values.update({f"rejected_{what}": count for what, count in self._rejected.items()})
        return values


def main() -> int:
    return run_node(WholeBodyControllerNode)
