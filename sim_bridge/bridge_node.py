"""`sim_bridge` node: the MuJoCo CENTAURO behind the robot's ROS interface (see msg_defs/topics.yaml).

Lockstep (default): after publishing the sensors of tick k it waits for the joint command stamped t_k, then steps;
after `command_timeout` seconds of wall clock it steps anyway with the last command and counts a miss.
Real-time: steps on a wall-clock timer at the control period with whatever command arrived last.
"""

from __future__ import annotations

import time
from typing import Any

from geometry_msgs.msg import PointStamped, PolygonStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, UInt32
from std_srvs.srv import Trigger

from centauro_payload_walk.contract import FOOT_KEYS, service_name, topic, topic_name
from centauro_payload_walk.errors import ConfigError, InputError
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.diagnostics import NodeDiagnostics
from centauro_payload_walk.ros.node_main import run_node
from centauro_payload_walk.ros.parameters import ConfigParameters, ParamSpec
from centauro_payload_walk.ros.visuals_publisher import VisualsPublisher
from sim_bridge.mujoco_model import JOINT_GROUPS
from sim_bridge.simulation import MAX_PAYLOAD_KG, SimConfig, Simulation

PARAMS = [
    ParamSpec("payload_mass_left", "left-hand payload [kg], 0 = none; applied at once", 0.0, MAX_PAYLOAD_KG),
    ParamSpec("payload_mass_right", "right-hand payload [kg], 0 = none; applied at once", 0.0, MAX_PAYLOAD_KG),
    ParamSpec("lockstep", "true: each tick waits for its command; false: real-time stepping"),
    ParamSpec("command_timeout", "lockstep: wall-clock wait for a tick's command [s]", 0.001, 10.0),
    ParamSpec("control_period", "control tick [s]; applied at the next ~/reset", 0.001, 0.05),
    ParamSpec("physics_timestep", "MuJoCo timestep [s]; applied at the next ~/reset", 0.0001, 0.005),
    ParamSpec("torque_noise_std", "Gaussian noise on measured joint torques [N m]", 0.0, 50.0),
    ParamSpec("seed", "noise seed", 0, 2**31 - 1),
    ParamSpec("tf_rate_hz", "/tf messages per second of sim time (0 = off)", 0.0, 1000.0, read_only=True),
    ParamSpec("ground_truth_markers_rate_hz", "/sim/ground_truth/markers per second of sim time (0 = off)", 0.0,
              1000.0, read_only=True),
    ParamSpec("terrain_step_enabled", "a step of terrain_step_height_m from terrain_step_x_m on; at the next ~/reset"),
    ParamSpec("terrain_step_x_m", "x of the step's front edge [m]", -5.0, 20.0),
    ParamSpec("terrain_step_height_m", "step height [m]", 0.01, 0.3),
] + [
    ParamSpec(f"{kind}_{group}", f"joint {'stiffness [N m/rad]' if kind == 'kp' else 'damping [N m s/rad]'} of the "
              f"{group} joints; applied at the next ~/reset", 0.01, 20000.0)
    for group in JOINT_GROUPS for kind in ("kp", "kd")
]


def _bridge_config(values: dict[str, Any]) -> tuple[SimConfig, bool, float]:
    return SimConfig.from_parameters(values), bool(values["lockstep"]), float(values["command_timeout"])


class SimBridgeNode(Node):
    def __init__(self, node_name: str = "sim_bridge", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._robot = load_robot_model()
        self._known_joints = frozenset(self._robot.joint_names)
        self._params = ConfigParameters(self, PARAMS, _bridge_config, self._on_config)
        sim_config, self._lockstep, self._timeout_s = self._params.config
        self.sim = Simulation(sim_config, self._robot)
        self._stats = LoopStats(sim_config.control_period_s)
        self.missed_ticks = 0
        self.late_commands = 0
        self._wall_started = time.monotonic()
        self._sim_started = 0.0
        self.diagnostics = NodeDiagnostics(self, self._stats, self._diagnostic_values)

        qos = 10
        self._pub_clock = self.create_publisher(ClockMsg, topic_name("clock"), qos)
        self._pub_joints = self.create_publisher(JointState, topic_name("joint_states"), qos)
        self._pub_imu = self.create_publisher(Imu, topic_name("imu"), qos)
        self._pub_com = self.create_publisher(PointStamped, topic_name("gt_com"), qos)
        self._pub_offset = self.create_publisher(Vector3Stamped, topic_name("gt_com_offset"), qos)
        self._pub_payload = self.create_publisher(Float64MultiArray, topic_name("gt_payload_mass"), qos)
        self._pub_payload_location = self.create_publisher(PointStamped, topic_name("gt_payload_location"), qos)
        self._pub_cop = self.create_publisher(PointStamped, topic_name("gt_cop"), qos)
        self._pub_zmp = self.create_publisher(PointStamped, topic_name("gt_zmp"), qos)
        self._pub_polygon = self.create_publisher(PolygonStamped, topic_name("gt_support_polygon"), qos)
        self._pub_odom = self.create_publisher(Odometry, topic_name("gt_odom"), qos)
        self._pub_non_foot = self.create_publisher(UInt32, topic_name("gt_non_foot_contacts"), qos)
        self._pub_forces = {
            leg: self.create_publisher(WrenchStamped, topic_name(f"gt_contact_force_{leg}"), qos) for leg in FOOT_KEYS
        }
        self._imu_frame = topic("imu").frame
        rates = self._params.values()
        self._visuals = VisualsPublisher(self, self._robot, float(rates["tf_rate_hz"]),
                                         float(rates["ground_truth_markers_rate_hz"]))
        self.create_subscription(JointState, topic_name("joint_command"), self._on_command, qos)
        self.create_service(Trigger, service_name("sim_reset"), self._on_reset)

        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._waiting_since = time.monotonic()
        self._poll_timer = self.create_timer(self._poll_period(), self._on_timer, clock=self._wall)
        self._publish_state()

    # --- parameters --------------------------------------------------------------------------------------------
    def _poll_period(self) -> float:
        if self._lockstep:
            return min(0.005, self._timeout_s / 4)
        return self.sim.config.control_period_s

    def _on_config(self, config: tuple[SimConfig, bool, float]) -> None:
        sim_config, lockstep, timeout_s = config
        self.sim.set_payload(sim_config.payload_mass_left_kg, sim_config.payload_mass_right_kg)
        self.sim.config = SimConfig(
            model=self.sim.config.model,  # structural: takes effect at ~/reset
            control_period_s=self.sim.config.control_period_s,
            payload_mass_left_kg=sim_config.payload_mass_left_kg,
            payload_mass_right_kg=sim_config.payload_mass_right_kg,
            torque_noise_std_nm=sim_config.torque_noise_std_nm,
            seed=sim_config.seed,
        )
        if (lockstep, timeout_s) != (self._lockstep, self._timeout_s):
            self._lockstep, self._timeout_s = lockstep, timeout_s
            self._poll_timer.cancel()
            self._poll_timer = self.create_timer(self._poll_period(), self._on_timer, clock=self._wall)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            sim_config = self._params.config[0]
            self.sim = Simulation(sim_config, self._robot)
            self._stats = LoopStats(sim_config.control_period_s)
            self.diagnostics.stats = self._stats
        except ConfigError as err:  # parameters were validated on set; kept for defence in depth
            response.success, response.message = False, str(err)
            return response
        self._wall_started, self._sim_started = time.monotonic(), 0.0
        self._publish_state()
        response.success = True
        response.message = f"reset to the standing pose, payload {self.sim.payload_mass_kg} kg"
        return response

    # --- stepping ----------------------------------------------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        try:
            command = from_msg.joint_command(msg, self._known_joints)
        except InputError as err:
            self.diagnostics.reject("joint command", str(err))
            return
        if not self._lockstep:
            self.sim.apply(command)
            return
        tick_s = self.sim.time_s
        if abs(command.stamp_s - tick_s) > 0.25 * self.sim.config.control_period_s:
            self.late_commands += 1  # for an earlier tick (after a timeout) or from a stray publisher
            return
        self.sim.apply(command)
        self._advance()

    def _on_timer(self) -> None:
        if not self._lockstep:
            self._advance()
        elif time.monotonic() - self._waiting_since > self._timeout_s:
            self.missed_ticks += 1
            self._advance()

    def _advance(self) -> None:
        started = time.perf_counter()
        self.sim.step()
        self._publish_state()
        self._stats.record(time.perf_counter() - started)

    def _publish_state(self) -> None:
        sim = self.sim
        t = sim.time_s
        self._pub_clock.publish(to_msg.clock(t))
        joints = sim.joint_state()
        self._pub_joints.publish(to_msg.joint_state(joints))
        self._pub_imu.publish(to_msg.imu(sim.imu(), self._imu_frame))
        truth = sim.ground_truth()
        self._pub_com.publish(to_msg.point_stamped(t, "world", truth.com_m))
        self._pub_offset.publish(to_msg.vector3_stamped(t, "world", truth.com_offset_m))
        self._pub_payload.publish(Float64MultiArray(data=list(truth.payload_mass_kg)))
        self._pub_payload_location.publish(to_msg.point_stamped(t, "pelvis", truth.payload_location_m))
        if truth.cop_m is not None and truth.zmp_m is not None:
            self._pub_cop.publish(to_msg.point_stamped(t, "world", truth.cop_m))
            self._pub_zmp.publish(to_msg.point_stamped(t, "world", truth.zmp_m))
        self._pub_polygon.publish(to_msg.polygon_stamped(t, "world", list(truth.support_polygon_m)))
        self._pub_odom.publish(to_msg.odometry(
            t, "world", "pelvis", truth.pelvis_position_m, truth.pelvis_orientation_xyzw,
            truth.pelvis_linear_velocity_mps, truth.pelvis_angular_velocity_radps,
        ))
        self._pub_non_foot.publish(UInt32(data=truth.non_foot_contacts))
        for leg, publisher in self._pub_forces.items():
            publisher.publish(to_msg.wrench_stamped(t, "world", truth.contact_force_n[leg]))
        self._visuals.publish(t, joints.position_rad, truth)
        self._waiting_since = time.monotonic()

    def _diagnostic_values(self) -> dict[str, object]:
        wall = time.monotonic() - self._wall_started
        return {
            "sim_time_s": self.sim.time_s,
            "real_time_factor": (self.sim.time_s - self._sim_started) / wall if wall > 0 else 0.0,
            "lockstep": self._lockstep,
            "missed_ticks": self.missed_ticks,
            "late_commands": self.late_commands,
            "payload_mass_kg": f"{self.sim.payload_mass_kg[0]:g},{self.sim.payload_mass_kg[1]:g}",
        }


def main() -> int:
    return run_node(SimBridgeNode)
