"""`scenario_driver`: plays a scenario and judges the run from ground truth (evaluation only).

Publishes /cmd_vel from the scenario's profile, the arm poses on /whole_body_controller/arm_reference, changes the
payload through sim_bridge's parameters, and at the end prints the judged table and writes metrics.json. The judging
is the bag analyzer's (analysis.run_analysis) on samples collected live. It also checks that the world is the
scenario's (scenario_check): sim_bridge's and com_planner's parameters, read at start and every CHECK_PERIOD_S, and
the ground-truth payload; a difference is logged as an error and metrics.json says `"scenario_applied": false`.

With `judge_bag_path` (the launchers set it to the bag of a recorded run) the judged topics are not subscribed: at
the end the driver asks the recorder to flush (/bag_recorder/flush) and reads the same samples from the bag, each
stamped with its log time (the recorder's sim clock when it arrived there) as live with its arrival time, so every
judged message crosses DDS once, to the recorder, instead of twice (docs/timing_history.md, fifteenth round).
"""

from __future__ import annotations

import array
import copy
import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from centauro_payload_walk.analysis.bag_reader import raw_messages
from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.analysis.report import summary_table
from centauro_payload_walk.analysis.run_analysis import RunAnalysis, analyse_run
from centauro_payload_walk.analysis.run_data import numeric_values
from centauro_payload_walk.analysis.run_log import RunLog
from centauro_payload_walk.contract import service_name, topic_name
from centauro_payload_walk.errors import BagError, ConfigError, InputError
from centauro_payload_walk.graph_parameters import MODES
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.robot_model import ARM_JOINTS, load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.diagnostics import NodeDiagnostics
from centauro_payload_walk.ros.input_clock import InputClock
from centauro_payload_walk.ros.judged_samples import JUDGED_TOPICS, NOT_JUDGED_LIVE, JudgedSamples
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
    ParamSpec("judge_bag_path", "judge from this bag, which bag_recorder records in this run, instead of "
              "subscribing to the judged topics ('' = judge live); read at start-up", read_only=True),
]


CHECK_PERIOD_S = 5.0  # [s, sim time] how often the simulator's and the planner's parameters are read again
# [s, sim time] the next try while a checked node's parameter services are not up yet: a slow start (a node group's
# imports) must not leave a run shorter than CHECK_PERIOD_S never checked
CHECK_RETRY_S = 0.1
# Reader history per judged topic (keep-last): a driver whose executor falls behind keeps every sample for ~5 s of
# sim at 200 Hz. At depth 50 a loaded lockstep run lost ~1-5 % of them (docs/timing_history.md, fifteenth round).
JUDGED_QUEUE_DEPTH = 1000
# [s, wall clock] judging from a bag: how often the recorder is asked to flush again while its bag does not reach the
# scenario's end yet, and for how long at most (a recorder that died left what it had flushed: that is judged)
BAG_RETRY_S = 0.1
BAG_WAIT_S = 20.0
# [s, sim time] a judged topic whose first sample is stamped later than this after the first sim time the driver saw
# is named in metrics.json's warnings: its start is not judged (a bag that began 3.2 s late judged 5351 of 6000 ZMP
# samples with nothing said, 2026-12-18); on time every judged topic begins within 0.01 s
LATE_START_S = 0.1


def _driver_config(values: dict[str, Any]) -> dict[str, Any]:
    load_scenario(str(values["scenario"]))  # raises ConfigError naming the available scenarios
    if values["mode"] not in MODES:
        raise ConfigError("mode", f"must be one of {list(MODES)}, got '{values['mode']}'")
    return dict(values)


class ScenarioDriver(Node):
    def __init__(self, node_name: str = "scenario_driver", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._params = ConfigParameters(self, "scenario_driver", PARAMS, _driver_config)
        self.scenario: Scenario = load_scenario(str(self._params.config["scenario"]))
        self._log = RunLog()
        self._judged = JudgedSamples(self._log)
        self._nominal_mass_kg = load_robot_model().total_mass_kg  # at start: the run's end only judges
        self._payload_layout = to_msg.float64_array_layout(2)
        self._stats = LoopStats(1.0 / float(self._params.config["cmd_vel_rate"]))
        self.diagnostics = NodeDiagnostics(self, self._stats, lambda: {"scenario": self.scenario.name,
                                                                       "sim_time_s": self.sim_time_s})
        self.sim_time_s = -1.0
        self._first_clock_s: float | None = None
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
        self._not_asked_yet: set[str] = set()  # this check's nodes whose parameter services were not up
        self.create_subscription(Clock, topic_name("clock"), self._on_clock, 10, raw=True)
        self._input_clock = InputClock(self)  # the node clock from this subscription, not a second one
        self._bag_path = str(self._params.config["judge_bag_path"])
        self._steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self._flush = self.create_client(Trigger, service_name("recorder_flush")) if self._bag_path else None
        self._end_s = 0.0  # the sim time that ended the scenario: judged are the samples that arrived before it
        self._ended_wall_s = 0.0  # [s, monotonic] when the scenario ended
        self._bag_deadline_s = 0.0  # [s, monotonic]
        self._subscribe_ground_truth()
        self.get_logger().info(f"scenario {self.scenario.name}: {self.scenario.description}")

    # --- playing -----------------------------------------------------------------------------------------------
    def _on_clock(self, data: bytes) -> None:
        try:
            t = from_msg.header_stamp_s(data)
        except InputError as err:
            self.diagnostics.reject("clock", str(err))
            return
        self._input_clock.advance_s(t)
        self.sim_time_s = t
        if self._first_clock_s is None:
            self._first_clock_s = t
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
            self._next_check_s = t + (CHECK_PERIOD_S if self._read_checked_parameters(t) else CHECK_RETRY_S)
        if t >= scenario.duration_s:
            self.finish()

    def _read_checked_parameters(self, t_s: float) -> bool:
        """Asks every checked node of this check that is up; False if one was not (only those are tried again,
        after CHECK_RETRY_S; a request that is never answered is asked again at the next check)."""
        if not self._not_asked_yet:
            self._not_asked_yet = set(self._param_clients)
        for node in sorted(self._not_asked_yet):
            client = self._param_clients[node]
            if not client.services_are_ready():
                continue
            self._not_asked_yet.discard(node)
            names = self.check.parameter_names(node)
            future = client.get_parameters(names)
            future.add_done_callback(lambda f, node=node, names=names: self._on_parameters(node, names, t_s, f))
        return not self._not_asked_yet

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
        self._end_s, self._ended_wall_s = self.sim_time_s, time.monotonic()
        if self._flush is None:
            self._conclude(self._judged, ())
            return
        self._bag_deadline_s = self._ended_wall_s + BAG_WAIT_S
        self._after(BAG_WAIT_S, self._judge_bag)  # also when a flush is never answered (the recorder died)
        self._request_flush()

    def _request_flush(self) -> None:
        assert self._flush is not None
        if self.analysis is not None:
            return
        if self._flush.service_is_ready():
            self._flush.call_async(Trigger.Request()).add_done_callback(lambda _: self._judge_bag())
        elif time.monotonic() < self._bag_deadline_s:
            self._after(BAG_RETRY_S, self._request_flush)
        else:
            self._judge_bag()

    def _after(self, wall_s: float, then: Callable[[], None]) -> None:
        def once() -> None:
            self.destroy_timer(timer)
            then()
        timer = self.create_timer(wall_s, once, clock=self._steady)

    def _judge_bag(self) -> None:
        """The judged samples from the bag if it reaches the scenario's end; else the recorder is asked again until
        BAG_WAIT_S, then what is there is judged, with a warning."""
        if self.analysis is not None:
            return
        keys = {topic_name(key): key for key in JUDGED_TOPICS}
        diagnostics = topic_name("diagnostics")
        end_ns, last_ns, read = round(self._end_s * 1e9), -1, 0
        # decoded as read, into a copy of the live log (the commands sent): the bytes of a 10 min soak's judged
        # messages, held all at once, took the driver's RSS from 134 to 663 MB
        judged = JudgedSamples(copy.deepcopy(self._log), until_s=self._end_s)
        try:
            for name, log_time_ns, data in raw_messages(self._bag_path, [*keys, diagnostics]):
                last_ns = max(last_ns, log_time_ns)
                if name == diagnostics:
                    if log_time_ns < end_ns:  # arrived after the scenario's end: the live judge would not have it
                        read += 1
                        self._add_diagnostics(judged, log_time_ns * 1e-9, bytes(data))
                else:  # cut at the end by its own stamp (JudgedSamples.until_s), not by when the recorder took it
                    read += 1
                    judged.add(keys[name], log_time_ns * 1e-9, bytes(data))
        except BagError as err:
            problem = str(err)
        else:
            problem = "" if last_ns >= end_ns else f"the bag {self._bag_path} ends at {last_ns * 1e-9:.3f} s"
        if problem and time.monotonic() < self._bag_deadline_s:
            self._after(BAG_RETRY_S, self._request_flush)
            return
        if problem:
            self.get_logger().error(f"judging from the bag: {problem} (the scenario ended at {self._end_s:.3f} s)")
        self.get_logger().info(f"{read} judged messages read from {self._bag_path} "
                               f"{time.monotonic() - self._ended_wall_s:.1f} s after the scenario's end")
        self._conclude(judged, (f"judged from the bag: {problem}",) if problem else ())

    def _late_starts(self, judged: JudgedSamples) -> tuple[str, ...]:
        """A warning naming each judged topic that begins later than LATE_START_S after the first sim time seen."""
        start_s = self._first_clock_s or 0.0
        late = {key: stamp_s for key, stamp_s in judged.first_stamp_s.items() if stamp_s - start_s > LATE_START_S}
        if not late:
            return ()
        return (f"the run's start is not judged: it began at {start_s:.3f} s, the judged samples of "
                + ", ".join(f"{topic_name(key)} from {stamp_s:.3f} s" for key, stamp_s in sorted(late.items())),)

    @staticmethod
    def _add_diagnostics(judged: JudgedSamples, arrived_s: float, data: bytes) -> None:
        try:
            _log_diagnostics(judged.log, arrived_s, from_msg.deserialize(data, DiagnosticArray))
        except InputError:
            judged.malformed += 1

    def _conclude(self, judged: JudgedSamples, warnings: tuple[str, ...]) -> None:
        log = judged.flush()
        late = self._late_starts(judged)
        for warning in late:
            self.get_logger().warning(warning)
        warnings += late
        if judged.malformed:
            self.get_logger().warning(f"{judged.malformed} judged samples were malformed and dropped")
        run = log.run_data(self.scenario.name)
        run = dataclasses.replace(run, missing={**run.missing, **NOT_JUDGED_LIVE}, warnings=run.warnings + warnings)
        self.analysis = analyse_run(run, JudgingCriteria(), self._nominal_mass_kg)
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
        """Each judged topic as raw CDR, kept with the sim time it arrived at and decoded in chunks
        (JudgedSamples): the judging is the same, without a Python message per sample. The payload is also read
        at once: the scenario check compares it with the scenario as the run goes."""
        if self._flush is not None:  # judged from the bag; the payload stays live for the scenario check
            self.create_subscription(Float64MultiArray, topic_name("gt_payload_mass"), self._on_payload, 50, raw=True)
            return
        for key, judged in JUDGED_TOPICS.items():
            callback = self._on_payload if key == "gt_payload_mass" else \
                (lambda data, key=key: self._judged.add(key, self.sim_time_s, data))
            self.create_subscription(judged.msg_type, topic_name(key), callback, JUDGED_QUEUE_DEPTH, raw=True)
        self.create_subscription(DiagnosticArray, topic_name("diagnostics"), self._on_diagnostics, 20)

    def _on_payload(self, data: bytes) -> None:
        if self._flush is None:
            self._judged.add("gt_payload_mass", self.sim_time_s, data)
        decoded = self._payload_layout.decode(data)
        try:
            masses = decoded[1] if decoded is not None else from_msg.deserialize(data, Float64MultiArray).data
        except InputError:
            return  # counted as malformed when judged
        if len(masses) == 2 and self.sim_time_s >= 0.0:
            self._report(self.check.observe_payload(self.sim_time_s, float(masses[0]), float(masses[1])))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        _log_diagnostics(self._log, self.sim_time_s, msg)


def _log_diagnostics(log: RunLog, arrived_s: float, msg: DiagnosticArray) -> None:
    for status in msg.status:
        log.add_diagnostics(status.name, arrived_s, numeric_values(status))


def _plain(value: Any) -> Any:
    return value.tolist() if isinstance(value, array.array) else value  # numeric arrays arrive as array.array


def main() -> int:
    try:
        return run_node(ScenarioDriver)
    except ConfigError as err:
        print(f"scenario_driver: {err}")
        return 2
