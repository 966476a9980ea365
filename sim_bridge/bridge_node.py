"""`sim_bridge` node: the MuJoCo CENTAURO behind the robot's ROS interface (see msg_defs/topics.yaml).

Both modes: the command of tick k drives the step at tick k + L, L = `command_latency_ticks` (config/shared.yaml,
read at start; sim_bridge/command_latency.py: 1 = the robot's one-tick latency; 0, the default, = the step right
after its sensors).
Lockstep (default): the bridge is the graph's only waiting participant (sim_bridge/lockstep.py). After publishing
tick k it steps once the command stamped t_{k-L} and, at 10 ms boundaries, the estimator's and the planner's outputs
stamped t_{k-L} (their header stamps read from the raw CDR bytes, never deserialised) are in (L = 1: it steps tick
k while the controller computes tick k's command); an output that misses `command_timeout` of wall clock is marked
absent until it publishes again; without a command the bridge steps on the wall clock with the last command held;
a command for a tick it no longer waits for (after a timeout) or for one not published yet counts as late and is
not applied. Which outputs are awaited: `lockstep_outputs`.
Real-time: steps on a wall-clock timer at the control period. A step whose due command has not arrived runs with
the last one held and counts as missed.
`command_round_trip` on /diagnostics: wall time from publishing a tick's joint states to its command's arrival.
With the controller in the loop (`controller=`, sim_bridge/bridge_with_controller.py): right after a tick's sensors
are out, the bridge hands the same samples to the controller node in its process and takes the command it returns
as if it had arrived (no /joint_command subscription); in lockstep the controller reports the planner reference
(`InLoopController.report_references_to`) in place of this node's subscription, and the ticks between the planner's
10 ms steps follow each other at once, their command being in when they are published.

Publishing: a topic of fixed layout (all but the support polygon and the contact count) is written as CDR bytes into
its layout (ros/cdr_layout.py: no Python message and no conversion per tick, ~5x cheaper); the other two refill one
preallocated message each. The sensors go out first, then the evaluation-only ground truth: the ZMP, CoP, support
polygon and contact count every tick, the rest (simulation.THINNED_GROUND_TRUTH_KEYS) on the ticks
`ground_truth_rate_hz` selects (k % (control rate / that rate) == 0: at 100 Hz on the estimator's and planner's
10 ms grid, which the judging pairs estimates with). A new topic is one entry in `_raw_topics` (or `_topics`) and
one line in `_publish_sensors` or `_publish_ground_truth`.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from geometry_msgs.msg import PointStamped, PolygonStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, UInt32
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from centauro_payload_walk.contract import FOOT_KEYS, service_name, topic, topic_name
from centauro_payload_walk.degraded_modes import DegradedMode, Level
from centauro_payload_walk.errors import ConfigError, InputError
from centauro_payload_walk.estimator.config import ESTIMATOR_PERIOD_S
from centauro_payload_walk.loop_stats import LoopPhases, LoopStats
from centauro_payload_walk.planner.config import REFERENCE_PERIOD_S
from centauro_payload_walk.robot_model import JOINT_GAIN_RANGE, JOINT_GROUPS, load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.cdr_layout import CdrLayout
from centauro_payload_walk.ros.diagnostics import NodeDiagnostics
from centauro_payload_walk.ros.judged_samples import JUDGED_TOPICS
from centauro_payload_walk.ros.node_main import run_node
from centauro_payload_walk.ros.parameters import ConfigParameters, ParamSpec
from centauro_payload_walk.ros.visuals_publisher import VisualsPublisher
from centauro_payload_walk.runtime_parameters import SERVO_GAINS_PARAMETER, write_servo_gains
from centauro_payload_walk.sensor_samples import ImuSample, JointCommand, JointStateSample
from sim_bridge.command_latency import MAX_LATENCY_TICKS, CommandLatency
from sim_bridge.lockstep import COMMAND, LockstepBarrier, readers_missing
from sim_bridge.missed_ticks import MissedTicks
from sim_bridge.mujoco_model import FOOT_FRICTION_TIMECONST_RANGE_S
from sim_bridge.simulation import MAX_PAYLOAD_KG, GroundTruth, SimConfig, Simulation, ground_truth_every_ticks

# The outputs lockstep can wait for: contract key -> (message type, period [s]).
LOCKSTEP_OUTPUTS: dict[str, tuple[type, float]] = {
    COMMAND: (JointState, 0.0),  # every tick
    "est_com_offset": (Vector3Stamped, ESTIMATOR_PERIOD_S),
    "planner_reference": (MultiDOFJointTrajectory, REFERENCE_PERIOD_S),
}
# A step's phases, in order: wall and thread CPU time of each on /diagnostics (LoopPhases: phase_<name>[_cpu]_p50_ms /
# _p99_ms, and "total"), to tell a step that computes too long from one that waits for a core; "controller" only
# with the controller in the loop
PHASES = ("command", "physics", "sensors", "controller", "ground_truth", "ground_truth_publish", "visuals", "rest")



class InLoopController(Protocol):
    """A controller node stepped inside the bridge's loop (ros/whole_body_controller_node.py, `in_loop=True`)."""

    def step_in_loop(self, joints: JointStateSample, imu: ImuSample) -> JointCommand | None: ...

    def report_references_to(self, report: Callable[[float], None]) -> None: ...


PARAMS = [
    ParamSpec("payload_mass_left", "left-hand payload [kg], 0 = none; applied at once", 0.0, MAX_PAYLOAD_KG),
    ParamSpec("payload_mass_right", "right-hand payload [kg], 0 = none; applied at once", 0.0, MAX_PAYLOAD_KG),
    ParamSpec("lockstep", "true: each tick waits for the outputs due at the last one; false: real-time stepping"),
    ParamSpec("lockstep_outputs", f"outputs lockstep waits for, of {sorted(LOCKSTEP_OUTPUTS)}; read at start",
              read_only=True),
    ParamSpec("command_timeout", "lockstep: wall-clock wait for a tick's outputs before they count as absent [s]",
              0.001, 10.0),
    ParamSpec("startup_timeout", "lockstep: wall-clock wait at tick 0 for the first outputs [s]", 0.0, 600.0),
    ParamSpec("startup_readers", "lockstep: nodes, separated by spaces or commas, that must subscribe to every judged "
              "topic with a publisher before the first step (the recorder whose bag is judged); tick 0 waits for "
              "them within startup_timeout ('' = none); read at start", read_only=True),
    ParamSpec("command_latency_ticks", "ticks from a command's stamp to the step it drives (1 = the robot's one-tick "
              "latency, 0 = the step right after its sensors); read at start, as the controller reads it", 0,
              MAX_LATENCY_TICKS, read_only=True),
    ParamSpec("control_period", "control tick [s]; applied at the next ~/reset", 0.001, 0.05),
    ParamSpec("physics_timestep", "MuJoCo timestep [s]; applied at the next ~/reset", 0.0001, 0.005),
    ParamSpec("foot_friction_timeconst", "time constant of the feet's friction rows [s] (MuJoCo uses at least two "
              "timesteps); applied at the next ~/reset", *FOOT_FRICTION_TIMECONST_RANGE_S),
    ParamSpec("torque_noise_std", "Gaussian noise on measured joint torques [N m]", 0.0, 50.0),
    ParamSpec("seed", "noise seed", 0, 2**31 - 1),
    ParamSpec("ground_truth_rate_hz", "true CoM, CoM offset, payload, pelvis odometry and contact forces per "
              "second of sim time (the ZMP, CoP, support polygon and contact count go out every tick): the control "
              "rate over a whole number of ticks (0 = off; a new control_period must keep it so); applied at the "
              "next tick", 0.0, 1000.0),
    ParamSpec("tf_rate_hz", "/tf messages per second of sim time (0 = off)", 0.0, 1000.0, read_only=True),
    ParamSpec("ground_truth_markers_rate_hz", "/sim/ground_truth/markers per second of sim time (0 = off)", 0.0,
              1000.0, read_only=True),
    ParamSpec("terrain_step_enabled", "a step of terrain_step_height_m from terrain_step_x_m on; at the next ~/reset"),
    ParamSpec("terrain_step_x_m", "x of the step's front edge [m]", -5.0, 20.0),
    ParamSpec("terrain_step_height_m", "step height [m]", 0.01, 0.3),
    ParamSpec(SERVO_GAINS_PARAMETER, "the servo gains applied are written here at start and at every change, "
              "for a restarted controller ('' = nowhere; runtime_parameters.py); set by the launcher", read_only=True),
] + [
    ParamSpec(f"{kind}_{group}", f"joint {'stiffness [N m/rad]' if kind == 'kp' else 'damping [N m s/rad]'} of the "
              f"{group} joints' position servos; applied at once", *JOINT_GAIN_RANGE)
    for group in JOINT_GROUPS for kind in ("kp", "kd")
]


MODES = (
    DegradedMode("no_command", COMMAND, Level.WARN,
                 "holds the last command (lockstep: after command_timeout, then steps on the wall clock)"),
)


@dataclass(frozen=True)
class BridgeConfig:
    """sim_bridge's parameters, validated: the simulation's and how the node steps it."""

    sim: SimConfig
    lockstep: bool
    command_timeout_s: float
    startup_timeout_s: float
    awaited_outputs: tuple[str, ...]  # lockstep waits for these before each step
    startup_readers: tuple[str, ...]  # lockstep: and tick 0 for these nodes' subscriptions to the judged topics
    command_latency_ticks: int
    ground_truth_every_ticks: int  # 0 = the thinned ground-truth topics are off

    @classmethod
    def from_parameters(cls, values: dict[str, Any]) -> BridgeConfig:
        """Raises ConfigError naming the parameter."""
        outputs = tuple(values["lockstep_outputs"])
        unknown = sorted(set(outputs) - set(LOCKSTEP_OUTPUTS))
        if unknown:
            raise ConfigError("lockstep_outputs", f"unknown outputs {unknown}; known: {sorted(LOCKSTEP_OUTPUTS)}")
        return cls(
            sim=SimConfig.from_parameters(values),
            lockstep=bool(values["lockstep"]),
            command_timeout_s=float(values["command_timeout"]),
            startup_timeout_s=float(values["startup_timeout"]),
            awaited_outputs=outputs,
            startup_readers=tuple(str(values["startup_readers"]).replace(",", " ").split()),
            command_latency_ticks=int(values["command_latency_ticks"]),
            ground_truth_every_ticks=ground_truth_every_ticks(float(values["ground_truth_rate_hz"]),
                                                              float(values["control_period"])),
        )


class SimBridgeNode(Node):
    def __init__(self, node_name: str = "sim_bridge", controller: InLoopController | None = None,
                 **kwargs: Any) -> None:
        """`controller`: stepped in this node's loop with each tick's sensors (none: commands over DDS)."""
        super().__init__(node_name, **kwargs)
        self._controller = controller
        self._robot = load_robot_model()
        self._known_joints = frozenset(self._robot.joint_names)
        self._params = ConfigParameters(self, "sim_bridge", PARAMS, BridgeConfig.from_parameters, self._on_config)
        config = self._params.config
        sim_config = config.sim
        self._lockstep, self._timeout_s = config.lockstep, config.command_timeout_s
        self._startup_timeout_s, self._truth_every = config.startup_timeout_s, config.ground_truth_every_ticks
        self.sim = Simulation(sim_config, self._robot)
        self._servo_gains_file = str(self._params.values()[SERVO_GAINS_PARAMETER])
        self._write_servo_gains()
        self._stats = LoopStats(sim_config.control_period_s)
        self._phases = LoopPhases(PHASES if controller is not None else tuple(p for p in PHASES if p != "controller"))
        self._latency = CommandLatency(config.command_latency_ticks, sim_config.control_period_s)
        # wall time from a tick's joint states going out to its command coming in (the loop's round trip)
        self._round_trip = LoopStats(sim_config.control_period_s)
        self._published_wall_s: dict[float, float] = {}  # tick stamp -> monotonic time its sensors went out
        self.missed_ticks = 0  # ticks stepped without their command
        self._misses = MissedTicks(sim_config.control_period_s)  # real time: why
        self.late_commands = 0
        self._awaited = config.awaited_outputs
        self._startup_readers = config.startup_readers
        self._barrier = self._new_barrier()
        self._command_stamp_s: float | None = None  # of the last command applied
        self._wall_started = time.monotonic()
        self._sim_started = 0.0
        self.diagnostics = NodeDiagnostics(self, self._stats, self._diagnostic_values, modes=MODES)

        qos = 10
        imu_frame = topic("imu").frame
        # contract key -> (publisher, fixed CDR layout the values are written into: no Python message per tick)
        self._raw_topics: dict[str, tuple[Any, CdrLayout]] = {}
        for key, msg_type, layout in [
            ("clock", ClockMsg, to_msg.clock_layout()),
            ("joint_states", JointState, to_msg.joint_state_layout(self.sim.joint_state().names)),
            ("imu", Imu, to_msg.imu_layout(imu_frame)),
            ("gt_com", PointStamped, to_msg.xyz_layout(to_msg.point_stamped, "world")),
            ("gt_com_offset", Vector3Stamped, to_msg.xyz_layout(to_msg.vector3_stamped, "world")),
            ("gt_payload_mass", Float64MultiArray, to_msg.float64_array_layout(2)),
            ("gt_payload_location", PointStamped, to_msg.xyz_layout(to_msg.point_stamped, "pelvis")),
            ("gt_cop", PointStamped, to_msg.xyz_layout(to_msg.point_stamped, "world")),
            ("gt_zmp", PointStamped, to_msg.xyz_layout(to_msg.point_stamped, "world")),
            ("gt_odom", Odometry, to_msg.odometry_layout("world", "pelvis")),
            *[(f"gt_contact_force_{leg}", WrenchStamped, to_msg.xyz_layout(to_msg.wrench_stamped, "world"))
              for leg in FOOT_KEYS],
        ]:
            self._raw_topics[key] = (self.create_publisher(msg_type, topic_name(key), qos), layout)
        self._topics: dict[str, tuple[Any, Any]] = {}  # the variable layouts: (publisher, preallocated message)
        for key, msg_type in [("gt_support_polygon", PolygonStamped), ("gt_non_foot_contacts", UInt32)]:
            self._topics[key] = (self.create_publisher(msg_type, topic_name(key), qos), msg_type())
        rates = self._params.values()
        self._visuals = VisualsPublisher(self, self._robot, float(rates["tf_rate_hz"]),
                                         float(rates["ground_truth_markers_rate_hz"]))
        self._commands = from_msg.RawJointStates(self._known_joints)
        # outputs that come from the controller in the loop, not over DDS
        from_controller = {COMMAND, "planner_reference"} if controller is not None else set()
        if controller is None:
            self.create_subscription(JointState, topic_name(COMMAND), self._on_command, qos, raw=True)
        else:
            controller.report_references_to(functools.partial(self._on_controller_output, "planner_reference"))
        for key, (msg_type, _) in LOCKSTEP_OUTPUTS.items():
            if key not in from_controller and key in self._awaited:
                self.create_subscription(msg_type, topic_name(key), functools.partial(self._on_output, key), qos,
                                         raw=True)
        self.create_service(Trigger, service_name("sim_reset"), self._on_reset)

        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._poll_timer = self.create_timer(self._poll_period(), self._on_timer, clock=self._wall)
        self._publish_state()
        self._barrier.start_tick(0, self._last_publish_s)

    # --- parameters --------------------------------------------------------------------------------------------
    def _new_barrier(self) -> LockstepBarrier:
        period = self.sim.config.control_period_s
        periods = {key: max(1, round(LOCKSTEP_OUTPUTS[key][1] / period)) for key in self._awaited}
        self._ticks_per_callback = max(periods.values(), default=1)  # with the controller in the loop
        return LockstepBarrier.for_outputs(periods, period, self._timeout_s, self._startup_timeout_s,
                                           self._latency.latency_ticks, self._startup_readers)

    def _poll_period(self) -> float:
        if self._lockstep:
            return min(0.005, self._timeout_s / 4)
        return self.sim.config.control_period_s

    def _write_servo_gains(self) -> None:
        if self._servo_gains_file:
            write_servo_gains(Path(self._servo_gains_file), self.sim.config.model.gains.as_parameters())

    def _on_config(self, config: BridgeConfig) -> None:
        sim_config, lockstep, timeout_s = config.sim, config.lockstep, config.command_timeout_s
        self._truth_every = config.ground_truth_every_ticks
        self.sim.set_payload(sim_config.payload_mass_left_kg, sim_config.payload_mass_right_kg)
        if sim_config.model.gains != self.sim.config.model.gains:
            self.sim.set_gains(sim_config.model.gains)
            self._write_servo_gains()
        self.sim.config = SimConfig(
            model=self.sim.config.model,  # the gains as applied; timestep and terrain are structural: at ~/reset
            control_period_s=self.sim.config.control_period_s,
            payload_mass_left_kg=sim_config.payload_mass_left_kg,
            payload_mass_right_kg=sim_config.payload_mass_right_kg,
            torque_noise_std_nm=sim_config.torque_noise_std_nm,
            seed=sim_config.seed,
        )
        self._barrier.timeout_s, self._barrier.startup_timeout_s = timeout_s, config.startup_timeout_s
        if (lockstep, timeout_s) != (self._lockstep, self._timeout_s):
            self._lockstep, self._timeout_s = lockstep, timeout_s
            self._poll_timer.cancel()
            self._poll_timer = self.create_timer(self._poll_period(), self._on_timer, clock=self._wall)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            sim_config = self._params.config.sim
            self.sim = Simulation(sim_config, self._robot)
            self._stats = LoopStats(sim_config.control_period_s)
            self.diagnostics.stats = self._stats
        except ConfigError as err:  # parameters were validated on set; kept for defence in depth
            response.success, response.message = False, str(err)
            return response
        self._wall_started, self._sim_started = time.monotonic(), 0.0
        self._barrier = self._new_barrier()
        self._command_stamp_s = None
        self._latency = CommandLatency(self._latency.latency_ticks, sim_config.control_period_s)
        self._published_wall_s.clear()
        self._publish_state()
        self._barrier.start_tick(0, self._last_publish_s)
        response.success = True
        response.message = f"reset to the standing pose, payload {self.sim.payload_mass_kg} kg"
        return response

    # --- stepping ----------------------------------------------------------------------------------------------
    def _on_command(self, data: bytes) -> None:
        try:
            command = self._commands.command(data)
        except InputError as err:
            self.diagnostics.reject("joint command", str(err))
            return
        self._take_command(command)
        if self._lockstep:
            self._arrived(COMMAND, command.stamp_s)  # even refused: the tick's answer came; the last command holds

    def _take_command(self, command: JointCommand) -> None:
        """A command came in (over DDS or from the controller in the loop): queued for the step it is due at."""
        now = time.monotonic()
        published = self._published_wall_s.pop(round(command.stamp_s, 6), None)
        if published is not None:
            self._round_trip.record(now - published)
        if not self._lockstep:
            self._misses.arrived(now, command.stamp_s)
        margin_s = 0.25 * self.sim.config.control_period_s
        if self._lockstep and not (self._barrier.awaited_stamp_s - margin_s <= command.stamp_s
                                   <= self.sim.time_s + margin_s):
            self.late_commands += 1  # for a tick no longer waited for (after a timeout) or from a stray publisher
        else:
            try:
                self.sim.check_command(command)
                self._latency.offer(command)  # applied by the step it is due at
            except InputError as err:
                self.diagnostics.reject("joint command", str(err))

    def _step_controller(self, joints: JointStateSample, imu: ImuSample) -> None:
        """The controller in the loop answers the tick just published; in lockstep that is the tick's answer even
        without a command (a repeated tick, a refused step: the last command holds), as over DDS."""
        assert self._controller is not None
        command = self._controller.step_in_loop(joints, imu)
        if command is not None:
            self._take_command(command)
        if self._lockstep:
            self._barrier.arrived(COMMAND, joints.stamp_s)  # the caller steps on (`_advance_while_ready`)

    def _on_controller_output(self, key: str, stamp_s: float) -> None:
        if self._lockstep:
            self._arrived(key, stamp_s)

    def _apply(self, command: JointCommand) -> None:
        try:
            self.sim.apply(command)
        except InputError as err:
            self.diagnostics.reject("joint command", str(err))
            return
        self._command_stamp_s = command.stamp_s

    def _on_output(self, key: str, data: bytes) -> None:
        try:
            stamp_s = from_msg.header_stamp_s(data)
        except InputError as err:
            self.diagnostics.reject(key, str(err))
            return
        if self._lockstep:
            self._arrived(key, stamp_s)

    def _arrived(self, key: str, stamp_s: float) -> None:
        self._barrier.arrived(key, stamp_s)
        if self._barrier.ready(time.monotonic()):
            self._advance_while_ready()

    def _advance_while_ready(self) -> None:
        """Lockstep: step. With the controller in the loop, whose command is in as soon as a tick is published, also
        the next ticks whose outputs are all in, up to one period of the slowest awaited output (the planner's 10 ms:
        then it waits for that one), and then back to the executor, so its callbacks (the other outputs, services, a
        stop) run even while no output is awaited (the planner and the estimator absent)."""
        self._advance()
        if self._controller is None:
            return
        for _ in range(self._ticks_per_callback - 1):
            if not (self._lockstep and self._barrier.ready(time.monotonic())):
                return
            self._advance()

    def _on_timer(self) -> None:
        if not self._lockstep:
            self._advance()
            return
        now = time.monotonic()
        if self._barrier.start_missing and not self._barrier.waiting_for:
            self._barrier.hold_start(self._start_readers_missing())
        given_up = self._barrier.start_missing
        self._barrier.expire(now)
        if given_up and not self._barrier.start_missing:
            self.get_logger().warning(f"startup_timeout: stepping without {', '.join(sorted(given_up))}")
        if self._barrier.ready(now):
            self._advance_while_ready()
        elif self._barrier.tick == 0 and now - self._last_publish_s > self._timeout_s:
            self._publish_state()  # tick 0 again, for nodes that subscribed after it went out

    def _start_readers_missing(self) -> list[str]:
        """What of the start readers' subscriptions to the judged topics (those with a publisher) is not there yet."""
        names = [topic_name(key) for key in JUDGED_TOPICS]
        return readers_missing(self._startup_readers, {
            name: {info.node_name for info in self.get_subscriptions_info_by_topic(name)}
            for name in names if self.count_publishers(name)})

    def _advance(self) -> None:
        began_wall_s = time.monotonic()
        started = time.perf_counter()
        self._phases.begin()
        tick_s = self.sim.time_s
        due_s = self._latency.due_stamp_s(tick_s)
        command = self._latency.due(tick_s)
        if command is not None:
            self._apply(command)
        missed = self._command_stamp_s is not None and self._command_stamp_s < due_s - 1e-6
        self.missed_ticks += missed  # stepping on an older command (lockstep: absent controller; real time: late)
        if not self._lockstep:
            self._misses.step(began_wall_s, due_s, missed)
        self._phases.mark("command")
        self.sim.step()
        self._phases.mark("physics")
        self._publish_state()
        self._barrier.start_tick(self.sim.tick, self._last_publish_s, began_wall_s)
        self._stats.record(time.perf_counter() - started)
        self.diagnostics.set_mode("no_command", self._command_silent(), self.sim.time_s)
        self._phases.mark("rest")
        self._phases.end()

    def _command_silent(self) -> bool:
        """Lockstep: the barrier gave up on the command; real time: none for command_timeout of sim time."""
        if self._command_stamp_s is None:
            return False
        command = self._barrier.outputs.get(COMMAND)
        if self._lockstep and command is not None:
            return not command.present
        return self.sim.time_s - self._command_stamp_s > self._timeout_s

    def _publish_state(self) -> None:
        t, joints, imu = self.sim.time_s, self.sim.joint_state(), self.sim.imu()
        self._publish_sensors(t, joints, imu)
        self._phases.mark("sensors")
        if self._controller is not None:
            self._step_controller(joints, imu)  # before the ground truth: the command's path is the loop's
            self._phases.mark("controller")
        truth = self.sim.ground_truth()  # evaluation only: computed after the sensors are out (~0.13 ms a tick)
        self._phases.mark("ground_truth")
        self._publish_ground_truth(truth, bool(self._truth_every) and self.sim.tick % self._truth_every == 0)
        self._phases.mark("ground_truth_publish")
        self._visuals.publish(t, joints.position_rad, truth)
        self._phases.mark("visuals")
        self._last_publish_s = time.monotonic()
        if len(self._published_wall_s) > 16:  # ticks never answered (a dead controller, lockstep timeouts)
            self._published_wall_s.clear()

    def _publish(self, key: str, fill: Any, *args: Any) -> None:
        publisher, msg = self._topics[key]
        publisher.publish(fill(*args, out=msg))

    def _publish_raw(self, key: str, stamp_s: float, *values: Any) -> None:
        publisher, layout = self._raw_topics[key]
        publisher.publish(layout.encode(stamp_s, np.concatenate(values) if len(values) > 1 else values[0]))

    def _publish_sensors(self, t: float, joints: JointStateSample, imu: ImuSample) -> None:
        self._publish_raw("clock", t, ())
        self._published_wall_s[round(t, 6)] = time.monotonic()
        self._publish_raw("joint_states", t, joints.position_rad, joints.velocity_radps, joints.effort_nm)
        self._publish_raw("imu", t, *to_msg.imu_values(imu))

    def _publish_ground_truth(self, truth: GroundTruth, thinned_due: bool) -> None:
        """The per-tick ground truth, and THINNED_GROUND_TRUTH_KEYS if `thinned_due`."""
        t = truth.stamp_s
        if truth.cop_m is not None and truth.zmp_m is not None:
            self._publish_raw("gt_cop", t, truth.cop_m)
            self._publish_raw("gt_zmp", t, truth.zmp_m)
        self._publish("gt_support_polygon", to_msg.polygon_stamped, t, "world", list(truth.support_polygon_m))
        self._publish("gt_non_foot_contacts", to_msg.uint32, truth.non_foot_contacts)
        if not thinned_due:
            return
        self._publish_raw("gt_com", t, truth.com_m)
        self._publish_raw("gt_com_offset", t, truth.com_offset_m)
        self._publish_raw("gt_payload_mass", t, truth.payload_mass_kg)
        self._publish_raw("gt_payload_location", t, truth.payload_location_m)
        self._publish_raw("gt_odom", t, truth.pelvis_position_m, truth.pelvis_orientation_xyzw,
                          truth.pelvis_linear_velocity_mps, truth.pelvis_angular_velocity_radps)
        for leg in FOOT_KEYS:
            self._publish_raw(f"gt_contact_force_{leg}", t, truth.contact_force_n[leg])

    def _diagnostic_values(self) -> dict[str, object]:
        wall = time.monotonic() - self._wall_started
        values: dict[str, object] = {
            "sim_time_s": self.sim.time_s,
            "real_time_factor": (self.sim.time_s - self._sim_started) / wall if wall > 0 else 0.0,
            "lockstep": self._lockstep,
            "missed_ticks": self.missed_ticks,
            "late_commands": self.late_commands,
            "command_latency_ticks": self._latency.latency_ticks,
            "controller_in_loop": self._controller is not None,
            **{f"command_round_trip_{k.removeprefix('loop_time_')}": v for k, v in self._round_trip.summary().items()
               if k.startswith("loop_time_")},
            "payload_mass_kg": f"{self.sim.payload_mass_kg[0]:g},{self.sim.payload_mass_kg[1]:g}",
        }
        values.update(self._phases.summary())
        if not self._lockstep:
            values.update(self._misses.summary(self.missed_ticks))
        if self._lockstep:
            for key, output in self._barrier.outputs.items():
                values[f"absent_{key}"] = not output.present
                values[f"missed_deadlines_{key}"] = output.misses
        return values


def main() -> int:
    return run_node(SimBridgeNode)
