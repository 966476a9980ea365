"""`com_estimator` node: the CoM estimator of paper Sec. III-B behind its topics (see msg_defs/topics.yaml).

Driven by /joint_states stamps (sim time): the first joint state of each estimator period (10 ms) is stepped with
the IMU sample closest to its stamp, normally the one of the same tick. Recent IMU samples are kept, so the pairing
holds when one topic's queue runs ahead of the other; a joint state whose IMU sample has not arrived yet waits for
it until the next period starts. Malformed, stale (IMU more than max_imu_age_s off) or out-of-order input is counted
and dropped. A stamp earlier than the last one (simulator reset) resets the estimator.

An estimator that starts (restarted, or ~/reset) in a running graph starts its leg odometry at the standing pose,
not where the robot is: it publishes nothing until it has joined the frame the planner plans in (the stance
footholds of one /com_planner/reference, `base_state.frame_shift_xy`); then its filter starts over in that frame.
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import InertiaStamped, PointStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, UInt8MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from centauro_payload_walk.contract import FOOT_KEYS, service_name, topic, topic_name
from centauro_payload_walk.degraded_modes import DegradedMode, Level, SilenceDetector
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.estimator import ComEstimate, ComEstimator, EstimatorConfig
from centauro_payload_walk.estimator.base_state import frame_shift_xy
from centauro_payload_walk.estimator.config import CUSTOM_PRESET, NODE_NAME, PRESETS, RANGES
from centauro_payload_walk.estimator.payload_identification import HAND_SIDES, PayloadIdConfig, PayloadIdentifier
from centauro_payload_walk.estimator.payload_identification import RANGES as PAYLOAD_RANGES
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.planner.config import JOINING_AFTER_S
from centauro_payload_walk.robot_model import BASE_FRAME, load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.diagnostics import NodeDiagnostics
from centauro_payload_walk.ros.input_clock import InputClock
from centauro_payload_walk.ros.input_wait import SENSOR_TIMEOUT_PARAM
from centauro_payload_walk.ros.node_main import run_node
from centauro_payload_walk.ros.parameters import ConfigParameters, ParamSpec
from centauro_payload_walk.sensor_samples import ImuSample, JointStateSample

PARAMS = [
    ParamSpec("preset", f"noise preset: {', '.join(PRESETS)} (paper Table I / Fig. 3) or {CUSTOM_PRESET}"),
    ParamSpec("q_diag", "process noise diagonal (6) for [c_x, c_y, c'_x, c'_y, c_e_x, c_e_y]; preset custom only"),
    ParamSpec("r_diag", "measurement noise diagonal (4) for [c_x, c_y, c''_x, c''_y]; preset custom only"),
    ParamSpec("com_height_m", "LIPM CoM height h, omega = sqrt(g / h) [m]", *RANGES["com_height_m"]),
    ParamSpec("contact_force_on_n", "normal force above which a foot enters stance [N]",
              *RANGES["contact_force_on_n"]),
    ParamSpec("contact_force_off_n", "normal force below which a foot leaves stance [N]",
              *RANGES["contact_force_off_n"]),
    ParamSpec("contact_base_row_weight", "weight of eq. (9)'s unactuated rows (0: leg torques only, 1: as printed)",
              *RANGES["contact_base_row_weight"]),
    ParamSpec("max_imu_age_s", "largest IMU-to-joint-state stamp difference accepted [s]", *RANGES["max_imu_age_s"]),
    ParamSpec("initial_offset_std_m", "prior standard deviation of c_e after start / ~/reset [m]",
              *RANGES["initial_offset_std_m"]),
    ParamSpec("odometry_full_load_n", "leg odometry: a stance foot counts in the base by its eq. (9) normal force up "
              "to this, a lighter one's anchor follows the base [N]; 0 = all alike", *RANGES["odometry_full_load_n"]),
    ParamSpec("initial_offset_from_forces", "c_e after start / ~/reset from the force balance (CoP - nominal CoM); "
              "false: 0, as the paper"),
]
LIVENESS_PARAMS = [
    ParamSpec("imu_missed_periods", "/imu/data is silent after this many 10 ms periods of sim time without a sample: "
              "degraded mode no_imu", 1.0, 1000.0),
    SENSOR_TIMEOUT_PARAM,
]
MODES = (
    DegradedMode("no_imu", "imu", Level.ERROR, "publishes no estimate (the planner keeps the last offset)"),
    DegradedMode("no_joint_states", "joint_states", Level.ERROR,
                 "no estimate: the simulator (the robot) is silent", "wall"),
)
PAYLOAD_PARAMS = [  # payload identification: published and recorded, consumed by nothing
    ParamSpec("payload_window_s", "mean of the force-sum mass over this window [s]",
              *PAYLOAD_RANGES["payload_window_s"]),
    ParamSpec("payload_change_window_s", "newest span compared with the window before it to detect a change [s]",
              *PAYLOAD_RANGES["payload_change_window_s"]),
    ParamSpec("payload_change_threshold_kg", "a jump larger than this restarts the window [kg]",
              *PAYLOAD_RANGES["payload_change_threshold_kg"]),
    ParamSpec("payload_mass_tolerance_kg", "window standard error at which the mass confidence is 0 [kg]",
              *PAYLOAD_RANGES["payload_mass_tolerance_kg"]),
    ParamSpec("payload_offset_std_m", "standard deviation of the filter's c_e [m]",
              *PAYLOAD_RANGES["payload_offset_std_m"]),
    ParamSpec("payload_location_tolerance_m", "location standard deviation at which its confidence is 0 [m]",
              *PAYLOAD_RANGES["payload_location_tolerance_m"]),
    ParamSpec("payload_min_mass_kg", "lighter: no payload, not located [kg]", *PAYLOAD_RANGES["payload_min_mass_kg"]),
]
_EXPLICIT_NOISE = ("q_diag", "r_diag")
_STAMP_EPS = 1e-6  # periods; a stamp exactly on a 10 ms boundary belongs to the new period
_SAME_STAMP_S = 1e-6
_IMU_BUFFER = 32  # recent IMU samples kept for pairing (160 ms at 200 Hz)


class ComEstimatorNode(Node):
    def __init__(self, node_name: str = NODE_NAME, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        robot = load_robot_model()
        self._known_joints = frozenset(robot.joint_names)
        self._params = ConfigParameters(self, NODE_NAME, PARAMS, EstimatorConfig.from_parameters, self._on_config)
        self.add_on_set_parameters_callback(self._check_explicit_noise)
        self.core = ComEstimator(self._params.config, robot)
        self._payload_params = ConfigParameters(self, NODE_NAME, PAYLOAD_PARAMS, PayloadIdConfig.from_parameters,
                                                lambda config: self.payload_id.set_config(config))
        self.payload_id = PayloadIdentifier(self._payload_params.config, robot.total_mass_kg)
        self._stats = LoopStats(self.core.config.period_s)
        self._rejected: Counter[str] = Counter()
        self._last_reason = ""
        self._imu: deque[ImuSample] = deque(maxlen=_IMU_BUFFER)
        self._pending: JointStateSample | None = None  # first joint state of the period, waiting for its IMU
        self._last_period: int | None = None
        self._last_stamp_s = -math.inf
        self.last_estimate: ComEstimate | None = None
        self.frame_joins = 0
        self.last_frame_shift_m = 0.0
        self._plan_contacts: dict[str, bool] | None = None
        self._plan_subscriptions: list[Any] = []  # while joining the planner's frame (see the module docstring)
        self.diagnostics = NodeDiagnostics(self, self._stats, self._diagnostic_values, modes=MODES)
        self._input_clock = InputClock(self)  # sim time from /joint_states, no /clock subscription
        self.diagnostics.set_status(DiagnosticStatus.WARN, "waiting for /joint_states and /imu/data")
        self._liveness_params = ConfigParameters(self, NODE_NAME, LIVENESS_PARAMS, dict, self._on_liveness)
        self._imu_watch = SilenceDetector(self.core.config.period_s, 1.0)
        self._on_liveness(self._liveness_params.config)

        self._frame = topic("est_com").frame
        keys = ["est_com", "est_com_offset", "est_com_velocity", "est_cop", "est_base_odom"]
        types = [PointStamped, Vector3Stamped, Vector3Stamped, PointStamped, Odometry]
        keys += [f"est_contact_force_{leg}" for leg in FOOT_KEYS]
        types += [WrenchStamped] * len(FOOT_KEYS)
        keys += ["est_payload_mass", "est_payload_location", "est_payload_hands", "est_payload_confidence"]
        types += [InertiaStamped, PointStamped, Float64MultiArray, Float64MultiArray]
        self._outputs = {key: self.create_publisher(t, topic_name(key), 10) for key, t in zip(keys, types)}
        self._layouts = {**to_msg.com_estimate_layouts(self._frame, BASE_FRAME),  # written as CDR bytes
                         **to_msg.payload_estimate_layouts(BASE_FRAME, HAND_SIDES)}
        self._joint_states = from_msg.RawJointStates(self._known_joints)
        self.create_subscription(JointState, topic_name("joint_states"), self._on_joint_states, 10, raw=True)
        self._imu_samples = from_msg.RawImu()
        self.create_subscription(Imu, topic_name("imu"), self._on_imu, 10, raw=True)
        self.create_service(Trigger, service_name("estimator_reset"), self._on_reset)

    # --- parameters --------------------------------------------------------------------------------------------
    def _on_config(self, config: EstimatorConfig) -> None:
        self.core.set_config(config)

    def _on_liveness(self, values: dict[str, Any]) -> None:
        self._imu_watch.max_missed_periods = float(values["imu_missed_periods"])
        self.diagnostics.watch_wall("no_joint_states", float(values[SENSOR_TIMEOUT_PARAM.name]))

    def _check_explicit_noise(self, parameters: list[Parameter]) -> SetParametersResult:
        """q_diag / r_diag take effect only with preset custom: setting them under a named preset is refused."""
        names = {p.name for p in parameters}
        preset = next((p.value for p in parameters if p.name == "preset"), self._params.config.preset)
        if names & set(_EXPLICIT_NOISE) and preset != CUSTOM_PRESET:
            return SetParametersResult(
                successful=False,
                reason=f"q_diag / r_diag are used only with preset '{CUSTOM_PRESET}' (preset is '{preset}'); "
                f"set preset:={CUSTOM_PRESET} in the same request or before",
            )
        return SetParametersResult(successful=True)

    # --- input -------------------------------------------------------------------------------------------------
    def _on_imu(self, data: bytes) -> None:
        try:
            imu = self._imu_samples.sample(data)
        except InputError as err:
            self._reject("imu", str(err))
            return
        self._imu.append(imu)
        self._imu_watch.heard(imu.stamp_s)
        if self._pending is not None and imu.stamp_s >= self._pending.stamp_s - _SAME_STAMP_S:
            self._step_pending()

    def _on_joint_states(self, data: bytes) -> None:
        try:
            joints = self._joint_states.sample(data)
        except InputError as err:
            self._reject("joint_states", str(err))
            return
        self._input_clock.advance_s(joints.stamp_s)
        self.diagnostics.heard_wall("no_joint_states")
        if self._last_stamp_s == -math.inf and joints.stamp_s > JOINING_AFTER_S and not self._plan_subscriptions:
            self._start_joining()
        if joints.stamp_s < self._last_stamp_s:
            self.get_logger().info(f"time went back to {joints.stamp_s:.3f} s: estimator reset")
            self._imu_watch.reset()
            self._reset()
            horizon_s = joints.stamp_s + self.core.config.max_imu_age_s  # later samples are from before the reset
            self._imu = deque((s for s in self._imu if s.stamp_s <= horizon_s), maxlen=_IMU_BUFFER)
        self._last_stamp_s = joints.stamp_s
        period = math.floor(joints.stamp_s / self.core.config.period_s + _STAMP_EPS)
        if self._last_period is not None and period <= self._last_period:
            return
        self._last_period = period
        self.diagnostics.set_mode("no_imu", self._imu_watch.silent(joints.stamp_s), joints.stamp_s)
        if self._pending is not None:  # its IMU sample never came
            self._step_pending()
        self._pending = joints
        if self._imu and self._imu[-1].stamp_s >= joints.stamp_s - _SAME_STAMP_S:
            self._step_pending()

    def _step_pending(self) -> None:
        joints, self._pending = self._pending, None
        if joints is None:
            return
        if not self._imu:
            self._reject("estimator_step", "no IMU sample yet")
            return
        imu = min(self._imu, key=lambda sample: abs(sample.stamp_s - joints.stamp_s))
        started = time.perf_counter()
        try:
            estimate = self.core.step(joints, imu)
        except InputError as err:
            self._reject("estimator_step", str(err))
            return
        self._stats.record(time.perf_counter() - started)
        if self._plan_subscriptions:
            return  # not in the graph's frame yet: nothing to publish
        values = to_msg.com_estimate_values(estimate)
        payload = self.payload_id.step(estimate)
        if payload is not None:
            values.update(to_msg.payload_estimate_values(payload))
        for key, numbers in values.items():
            self._outputs[key].publish(self._layouts[key].encode(estimate.stamp_s, numbers))
        if self.last_estimate is None:
            self.diagnostics.set_status(DiagnosticStatus.OK, "estimating")
        self.last_estimate = estimate

    # --- joining a running graph's frame ----------------------------------------------------------------------
    def _start_joining(self) -> None:
        self.get_logger().info("started in a running graph: joining the planner's frame before publishing")
        self.diagnostics.set_status(DiagnosticStatus.WARN, "joining the planner's frame")
        self._plan_contacts = None
        self._plan_subscriptions = [
            self.create_subscription(UInt8MultiArray, topic_name("planner_contacts"), self._on_plan_contacts, 10),
            self.create_subscription(MultiDOFJointTrajectory, topic_name("planner_reference"),
                                     self._on_plan_reference, 10),
        ]

    def _on_plan_contacts(self, msg: UInt8MultiArray) -> None:
        try:
            self._plan_contacts = from_msg.contact_flags(msg)
        except InputError as err:
            self._reject("planner_contacts", str(err))

    def _on_plan_reference(self, msg: MultiDOFJointTrajectory) -> None:
        base = self.core.base_state
        if not self._plan_subscriptions or self._plan_contacts is None or base is None:
            return
        try:
            reference = from_msg.controller_reference(msg, self._plan_contacts)
        except InputError as err:
            self._reject("planner_reference", str(err))
            return
        shift = frame_shift_xy(base, reference.foot_position_m, reference.in_contact)
        if shift is None:
            return
        self.core.shift_xy(shift)
        self.frame_joins += 1
        self.last_frame_shift_m = float(math.hypot(*shift))
        for subscription in self._plan_subscriptions:
            self.destroy_subscription(subscription)
        self._plan_subscriptions = []
        self.get_logger().info(f"joined the planner's frame: odometry shifted by ({shift[0]:.3f}, {shift[1]:.3f}) m")

    def _reject(self, what: str, reason: str) -> None:
        self._rejected[what] += 1
        self._last_reason = f"{what}: {reason}"
        self.diagnostics.reject(what, reason)

    # --- reset / diagnostics -----------------------------------------------------------------------------------
    def _reset(self) -> None:
        self.core.reset()
        self.payload_id.reset()
        self._last_period = None
        self._last_stamp_s = -math.inf
        self._pending = None
        self.last_estimate = None
        self.diagnostics.set_status(DiagnosticStatus.WARN, "reset: waiting for input")

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset()
        response.success = True
        response.message = "estimator reset: c_e prior re-initialised, feet back at their standing positions"
        return response

    def _diagnostic_values(self) -> dict[str, object]:
        config = self.core.config
        values: dict[str, object] = {
            "preset": config.preset,
            "q_diag": list(config.process_noise_diag),
            "r_diag": list(config.measurement_noise_diag),
            "last_rejection": self._last_reason,
            "frame_joins": self.frame_joins,
            "last_frame_shift_m": self.last_frame_shift_m,
            "joining_planner_frame": bool(self._plan_subscriptions),
        }
        values.update({f"rejected_{what}": count for what, count in self._rejected.items()})
        estimate = self.last_estimate
        if estimate is not None:
            values.update({
                "covariance_trace": estimate.covariance_trace,
                "com_offset_x_m": float(estimate.com_offset_m[0]),
                "com_offset_y_m": float(estimate.com_offset_m[1]),
                "stance": ",".join(leg for leg, on in estimate.in_stance.items() if on),
            })
        return values


def main() -> int:
    return run_node(ComEstimatorNode)
