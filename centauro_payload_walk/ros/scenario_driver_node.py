"""`scenario_driver`: plays a scenario and judges the run from ground truth (evaluation only).

Publishes /cmd_vel from the scenario's profile, the arm poses on /whole_body_controller/arm_reference, changes the
payload through sim_bridge's parameters, and at the end prints the judged table and writes metrics.json. The judging
is the bag analyzer's (analysis.run_analysis) on samples collected live. It also checks that the world is the
scenario's (scenario_check): sim_bridge's and com_planner's parameters, read at start and every CHECK_PERIOD_S, and
the ground-truth payload; a difference is logged as an error and metrics.json says `"scenario_applied": false`.
"""

from __future__ import annotations

import array
import json
import time
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import InertiaStamped, PointStamped, PolygonStamped, Twist, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, UInt8MultiArray, UInt32

from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.analysis.report import summary_table
from centauro_payload_walk.analysis.run_analysis import RunAnalysis, analyse_run
from centauro_payload_walk.analysis.run_data import numeric_values
from centauro_payload_walk.analysis.run_log import RunLog
from centauro_payload_walk.contract import FOOT_KEYS, topic_name
from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.graph_parameters import MODES
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.robot_model import ARM_JOINTS, load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.diagnostics import NodeDiagnostics
from centauro_payload_walk.ros.node_main import run_node
from centauro_payload_walk.ros.parameters import ConfigParameters, ParamSpec
from centauro_payload_walk.scenario import Scenario, load_scenario
from centauro_payload_walk.scenario_check import CHECKED_NODES, ScenarioCheck

PARAMS = [
    ParamSpec("scenario", "scenario name (scenarios/*.yaml) or path; read at start-up", read_only=True),
    ParamSpec("mode", "the planner mode the run must have, reactive | nominal; read at start-up", read_only=True),
    ParamSpec("results_dir", "directory for metrics.json at the end ('' = none)"),
    ParamSpec("exit_when_done", "shut down after the scenario's duration"),
    ParamSpec("cmd_vel_rate", "/cmd_vel rate [Hz, sim time]", 1.0, 100.0),
]


CHECK_PERIOD_S = 5.0  # [s, sim time] how often the simulator's and the planner's parameters are read again


def _driver_config(values: dict[str, Any]) -> dict[str, Any]:
    load_scenario(str(values["scenario"]))  # raises ConfigError naming the available scenarios
    if values["mode"] not in MODES:
        raise ConfigError("mode", f"must be one of {list(MODES)}, got '{values['mode']}'")
    return dict(values)


class ScenarioDriver(Node):
    def __init__(self, node_name: str = "scenario_driver", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._params = ConfigParameters(self, PARAMS, _driver_config)
        self.scenario: Scenario = load_scenario(str(self._params.config["scenario"]))
        self._log = RunLog()
        self._stats = LoopStats(1.0 / float(self._params.config["cmd_vel_rate"]))
        self.diagnostics = NodeDiagnostics(self, self._stats, lambda: {"scenario": self.scenario.name,
                                                                       "sim_time_s": self.sim_time_s})
        self.sim_time_s = -1.0
        self._next_cmd_s = 0.0
        self._arm_pose: str | None = None
        self._payload = self.scenario.initial_payload_kg
        self.analysis: RunAnalysis | None = None
        self.done = False
        self._cmd_pub = self.create_publisher(Twist, topic_name("cmd_vel"), 10)
        self._arm_pub = self.create_publisher(JointState, topic_name("arm_reference"), 10)
        self.check = ScenarioCheck(self.scenario, str(self._params.config["mode"]))
        self._param_clients = {node: AsyncParameterClient(self, node) for node in CHECKED_NODES}
        self._bridge_params = self._param_clients["sim_bridge"]
        self._next_check_s = 0.0
        self.create_subscription(Clock, topic_name("clock"), self._on_clock, 10)
        self._subscribe_ground_truth()
        self.get_logger().info(f"scenario {self.scenario.name}: {self.scenario.description}")

    # --- playing -----------------------------------------------------------------------------------------------
    def _on_clock(self, msg: Clock) -> None:
        t = from_msg.stamp_s(msg.clock)
        self.sim_time_s = t
        if self.done:
            return
        scenario = self.scenario
        if t >= self._next_cmd_s:
            started = time.perf_counter()
            self._next_cmd_s = t + 1.0 / float(self._params.config["cmd_vel_rate"])
            step = scenario.velocity_at(t)
            twist = Twist()
            twist.linear.x, twist.linear.y, twist.angular.z = step.vx_mps, step.vy_mps, step.yaw_rate_radps
            self._cmd_pub.publish(twist)
            self._log.add("cmd_vel", t, (step.vx_mps, step.vy_mps, step.yaw_rate_radps))
            pose = scenario.arm_pose_at(t)
            if pose is not None:  # re-sent at the command rate, so a controller started late still gets it
                self._arm_pub.publish(JointState(header=to_msg.header(t), name=list(ARM_JOINTS),
                                                 position=list(pose.positions_rad)))
                if pose.pose != self._arm_pose:
                    self.get_logger().info(f"t={t:.2f} s: arm pose {pose.pose}")
                    self._arm_pose = pose.pose
            self._stats.record(time.perf_counter() - started)
        payload = scenario.payload_at(t)
        if payload != self._payload:
            self._payload = payload
            self.get_logger().info(f"t={t:.2f} s: payload {payload} kg")
            self._bridge_params.set_parameters([Parameter("payload_mass_left", value=float(payload[0])),
                                                Parameter("payload_mass_right", value=float(payload[1]))])
        if t >= self._next_check_s:
            self._next_check_s = t + CHECK_PERIOD_S
            self._read_checked_parameters(t)
        if t >= scenario.duration_s:
            self.finish()

    def _read_checked_parameters(self, t_s: float) -> None:
        for node, client in self._param_clients.items():
            if not client.services_are_ready():
                continue  # not up yet: tried again at the next check (as is a request that is never answered)
            names = self.check.parameter_names(node)
            future = client.get_parameters(names)
            future.add_done_callback(lambda f, node=node, names=names: self._on_parameters(node, names, t_s, f))

    def _on_parameters(self, node: str, names: list[str], t_s: float, future: Any) -> None:
        result = future.result()
        if result is None or len(result.values) != len(names):
            return
        values = {name: _plain(parameter_value_to_python(value)) for name, value in zip(names, result.values)}
        self._report(self.check.observe_parameters(node, values, t_s))

    def _report(self, mismatches: list[str]) -> None:
        for mismatch in mismatches:
            self.get_logger().error(f"the world is not scenario {self.scenario.name}'s: {mismatch}")

    def finish(self) -> None:
        self.done = True
        self.analysis = analyse_run(self._log.run_data(self.scenario.name), JudgingCriteria(),
                                    load_robot_model().total_mass_kg)
        self.analysis.metrics.update(self.check.result())
        print("\n".join(summary_table([self.analysis.metrics])), flush=True)
        problems = self.check.problems()
        if problems:
            print("scenario applied: NO, this run is not the scenario's:\n" + "\n".join(f"  - {p}" for p in problems),
                  flush=True)
        else:
            print(f"scenario applied: yes (payload, terrain and {self.check.mode} mode as scenario "
                  f"{self.scenario.name} says)", flush=True)
        results_dir = str(self._params.config["results_dir"])
        if results_dir:
            path = Path(results_dir)
            path.mkdir(parents=True, exist_ok=True)
            (path / "metrics.json").write_text(json.dumps(self.analysis.metrics, indent=2, default=float))
            self.get_logger().info(f"wrote {path / 'metrics.json'}")
        if bool(self._params.config["exit_when_done"]):
            self.get_logger().info("scenario done")
            self.context.try_shutdown()  # ends this process's spin (ros/node_main.py), exit 0

    # --- judging -----------------------------------------------------------------------------------------------
    def _subscribe_ground_truth(self) -> None:
        log = self._log
        points = {"gt_com": PointStamped, "gt_cop": PointStamped, "gt_zmp": PointStamped, "est_com": PointStamped,
                  "gt_payload_location": PointStamped}
        vectors = {"gt_com_offset": Vector3Stamped, "est_com_offset": Vector3Stamped}
        for key, msg_type in {**points, **vectors}.items():
            field = "point" if msg_type is PointStamped else "vector"
            self.create_subscription(msg_type, topic_name(key), self._sampler(key, field), 50)
        for leg in FOOT_KEYS:
            for prefix in ("gt", "est"):
                key = f"{prefix}_contact_force_{leg}"
                self.create_subscription(WrenchStamped, topic_name(key), self._wrench_sampler(key), 50)
        self.create_subscription(Odometry, topic_name("gt_odom"), self._odom_sampler("gt_odom"), 50)
        self.create_subscription(Odometry, topic_name("wbc_model_odom"), self._odom_sampler("wbc_model_odom"), 50)
        self.create_subscription(UInt8MultiArray, topic_name("planner_contacts"),
                                 lambda m: log.add("planner_contacts", self.sim_time_s, list(m.data)), 50)
        self.create_subscription(PolygonStamped, topic_name("gt_support_polygon"), self._on_polygon, 50)
        self.create_subscription(UInt32, topic_name("gt_non_foot_contacts"),
                                 lambda m: log.add("gt_non_foot_contacts", self.sim_time_s, [m.data]), 50)
        self.create_subscription(Float64MultiArray, topic_name("gt_payload_mass"), self._on_payload, 50)
        for key in ("est_payload_hands", "est_payload_confidence"):
            self.create_subscription(Float64MultiArray, topic_name(key),
                                     lambda m, key=key: log.add(key, self.sim_time_s, m.data), 50)
        self.create_subscription(InertiaStamped, topic_name("est_payload_mass"), self._on_payload_mass, 50)
        self.create_subscription(DiagnosticArray, topic_name("diagnostics"), self._on_diagnostics, 20)

    def _sampler(self, key: str, field: str):  # type: ignore[no-untyped-def]
        def sample(msg: Any) -> None:
            value = getattr(msg, field)
            self._log.add(key, from_msg.stamp_s(msg.header.stamp), (value.x, value.y, value.z))
        return sample

    def _wrench_sampler(self, key: str):  # type: ignore[no-untyped-def]
        def sample(msg: WrenchStamped) -> None:
            f = msg.wrench.force
            self._log.add(key, from_msg.stamp_s(msg.header.stamp), (f.x, f.y, f.z))
        return sample

    def _odom_sampler(self, key: str):  # type: ignore[no-untyped-def]
        def sample(msg: Odometry) -> None:
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            self._log.add(key, from_msg.stamp_s(msg.header.stamp), (p.x, p.y, p.z, o.x, o.y, o.z, o.w))
        return sample

    def _on_payload_mass(self, msg: InertiaStamped) -> None:
        c = msg.inertia.com
        self._log.add("est_payload_mass", from_msg.stamp_s(msg.header.stamp), (msg.inertia.m, c.x, c.y, c.z))

    def _on_polygon(self, msg: PolygonStamped) -> None:
        self._log.add_polygon(from_msg.stamp_s(msg.header.stamp), [(p.x, p.y, p.z) for p in msg.polygon.points])

    def _on_payload(self, msg: Float64MultiArray) -> None:
        self._log.add("gt_payload_mass", self.sim_time_s, msg.data)
        if len(msg.data) == 2 and self.sim_time_s >= 0.0:
            self._report(self.check.observe_payload(self.sim_time_s, float(msg.data[0]), float(msg.data[1])))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self._log.add_diagnostics(status.name, self.sim_time_s, numeric_values(status))


def _plain(value: Any) -> Any:
    return value.tolist() if isinstance(value, array.array) else value  # numeric arrays arrive as array.array


def main() -> int:
    try:
        return run_node(ScenarioDriver)
    except ConfigError as err:
        print(f"scenario_driver: {err}")
        return 2
