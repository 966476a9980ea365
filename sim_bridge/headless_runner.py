"""The headless runner: planner, estimator and controller cores wired directly to the MuJoCo model, no DDS.

Not a second implementation: the same core objects the nodes wrap, at the same rates (estimator and planner at
100 Hz, MPC at 10 Hz inside the planner, controller at 200 Hz), fed in the same order as in the node graph (the
planner uses the previous estimate, the controller the reference `controller.reference.reference_stamp_s` chooses,
as messages published earlier would arrive). The command of tick k drives the step at tick k +
`command_latency_ticks` (the shared parameter, as the bridge and the controller node read it). Deterministic for a
given seed, as fast as the CPU allows: for CI closed-loop tests and parameter sweeps.
Its ground truth and estimates are collected as an analysis.RunData, so the judging is the bag analyzer's.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.analysis.run_analysis import RunAnalysis, analyse_run
from centauro_payload_walk.analysis.run_log import RunLog
from centauro_payload_walk.contract import FOOT_KEYS
from centauro_payload_walk.controller.config import ControllerConfig
from centauro_payload_walk.controller.reference import reference_stamp_s
from centauro_payload_walk.controller.whole_body_controller import WholeBodyController, touchdown_knee_values
from centauro_payload_walk.estimator.com_estimator import ComEstimator, contact_thresholds
from centauro_payload_walk.estimator.config import ESTIMATOR_PERIOD_S, EstimatorConfig
from centauro_payload_walk.estimator.estimate import ComEstimate
from centauro_payload_walk.estimator.payload_identification import (
    PayloadEstimate,
    PayloadIdConfig,
    PayloadIdentifier,
)
from centauro_payload_walk.loop_stats import LoopStats
from centauro_payload_walk.planner.com_planner import ComPlanner
from centauro_payload_walk.planner.config import REFERENCE_PERIOD_S, PlannerConfig
from centauro_payload_walk.planner.reference import PlannerReference
from centauro_payload_walk.planner.velocity_command import VelocityCommand
from centauro_payload_walk.resources import parameter_defaults
from centauro_payload_walk.robot_model import ARM_JOINTS, load_robot_model
from centauro_payload_walk.scenario import Scenario
from centauro_payload_walk.sensor_samples import JointCommand
from sim_bridge.command_latency import CommandLatency
from sim_bridge.simulation import GroundTruth, SimConfig, Simulation


@dataclass(frozen=True)
class RunConfig:
    """A headless run: the scenario, the mode, and parameter overrides per node (names as in config/*.yaml)."""

    scenario: Scenario
    reactive: bool = True
    duration_s: float | None = None  # None = the scenario's duration
    seed: int = 0
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)  # node name -> {parameter: value}
    stop_on_fall: bool = True
    # the command of tick k drives the step at tick k + this (sim_bridge/command_latency.py; 1 = the robot's
    # one-tick latency); None = the shared parameter's value (config/shared.yaml)
    command_latency_ticks: int | None = None

    def parameters(self, node: str) -> dict[str, Any]:
        values = parameter_defaults(node)
        values.update(self.scenario.node_parameters(self.reactive).get(node, {}))
        if node == "sim_bridge":
            values["seed"] = self.seed
        values.update(self.overrides.get(node, {}))
        if self.command_latency_ticks is not None and "command_latency_ticks" in values:
            values["command_latency_ticks"] = self.command_latency_ticks
        return values


@dataclass(frozen=True)
class RunResult:
    analysis: RunAnalysis
    sim_time_s: float
    wall_time_s: float
    loop_stats: dict[str, dict[str, float]]

    @property
    def metrics(self) -> dict[str, Any]:
        return self.analysis.metrics

    @property
    def fell(self) -> bool:
        return bool(self.metrics["falls"].get("fell", False))

    @property
    def distance_m(self) -> float:
        return float(self.metrics["distance_walked"].get("net_displacement_m", 0.0))


class HeadlessRunner:
    """Runs one scenario in one process. `run()` returns the judged result; `tick()` advances 5 ms."""

    def __init__(self, config: RunConfig) -> None:
        self.config = config
        self.robot = load_robot_model()
        self.sim = Simulation(SimConfig.from_parameters(config.parameters("sim_bridge")), self.robot)
        estimator_config = EstimatorConfig.from_parameters(config.parameters("com_estimator"))
        self.estimator = ComEstimator(estimator_config, self.robot)
        self.payload_id = PayloadIdentifier(PayloadIdConfig.from_parameters(config.parameters("com_estimator")),
                                            self.robot.total_mass_kg)  # logged for judging, consumed by nothing
        self.planner = ComPlanner(
            PlannerConfig.from_parameters(config.parameters("com_planner")), self.robot, config.scenario.terrain
        )
        self.controller = WholeBodyController(
            ControllerConfig.from_parameters(config.parameters("whole_body_controller")), self.robot,
            contact_thresholds(estimator_config),
        )
        self._latency = CommandLatency(int(config.parameters("sim_bridge")["command_latency_ticks"]),
                                       self.sim.config.control_period_s)
        self._estimate: ComEstimate | None = None
        self._last_command: JointCommand | None = None
        self._plan: PlannerReference | None = None
        self._plans: deque[PlannerReference] = deque(maxlen=4)  # the newest planner steps, oldest first
        self._next_100hz_s = 0.0
        self._arm_pose: str | None = None
        self._log = RunLog()
        self.stats = {name: LoopStats(period) for name, period in
                      (("com_estimator", ESTIMATOR_PERIOD_S), ("com_planner", REFERENCE_PERIOD_S),
                       ("whole_body_controller", self.sim.config.control_period_s))}

    @property
    def command_latency_ticks(self) -> int:
        return self._latency.latency_ticks

    @property
    def reference(self) -> PlannerReference | None:
        """The planner reference the next tick's controller step uses (`reference_stamp_s`)."""
        return self._reference_for(self.sim.time_s, self._plans)

    def _reference_for(self, tick_s: float, plans: deque[PlannerReference]) -> PlannerReference | None:
        if not plans:
            return None
        stamp_s = reference_stamp_s(tick_s, self.sim.config.control_period_s, REFERENCE_PERIOD_S,
                                    self._latency.latency_ticks) + 1e-6
        usable = [plan for plan in plans if plan.stamp_s <= stamp_s]
        return usable[-1] if usable else plans[0]

    @property
    def estimate(self) -> ComEstimate | None:
        """The estimator's latest output."""
        return self._estimate

    @property
    def last_command(self) -> JointCommand | None:
        """The command the simulator applied in the last tick."""
        return self._last_command

    def tick(self, held_command: JointCommand | None = None, gone: frozenset[str] = frozenset()) -> GroundTruth:
        """One control period of the whole loop; returns the ground truth after it. With `held_command` the
        controller is gone (dead or paused): it is not stepped and the simulator holds that command, as sim_bridge
        holds the last one it got (its no_command mode). `gone` may hold "com_estimator" (not stepped: the planner
        gets no estimate, as from a dead or not yet joined node) and "com_planner" (not stepped: no new reference,
        the controller's last one grows stale and it holds after its reference_timeout_s)."""
        sim, t = self.sim, self.sim.time_s
        scenario = self.config.scenario
        pose = scenario.arm_pose_at(t)
        if pose is not None and pose.pose != self._arm_pose:
            self.controller.set_arm_target(ARM_JOINTS, pose.positions_rad)
            self._arm_pose = pose.pose
        payload = scenario.payload_at(t)
        if payload != sim.payload_mass_kg:
            sim.set_payload(*payload)

        joints, imu = sim.joint_state(), sim.imu()
        previous_estimate, plan = self._estimate, self._reference_for(t, self._plans)
        step_100hz = t >= self._next_100hz_s - 1e-9
        if step_100hz:
            self._next_100hz_s += ESTIMATOR_PERIOD_S
            self._estimate = (None if "com_estimator" in gone
                              else self._timed("com_estimator", lambda: self.estimator.step(joints, imu)))
            command = scenario.velocity_at(t)
            velocity = VelocityCommand(t, command.vx_mps, command.vy_mps, command.yaw_rate_radps)
            offset = pelvis = None
            if previous_estimate is not None:
                offset = previous_estimate.com_offset_m[:2]
                pelvis = np.concatenate([previous_estimate.pelvis_position_m,
                                         previous_estimate.pelvis_orientation_xyzw])
            if "com_planner" not in gone:
                self._plan = self._timed(
                    "com_planner", lambda: self.planner.step(t, velocity, offset, joints.position_rad, pelvis)
                )
                self._plans.append(self._plan)
                self._log.add("planner_contacts", t, [float(self._plan.in_contact[leg]) for leg in FOOT_KEYS])
            if self._estimate is not None:
                _log_estimate(self._log, self._estimate, self.payload_id.step(self._estimate))
            self._log.add("cmd_vel", t, (command.vx_mps, command.vy_mps, command.yaw_rate_radps))
        if held_command is None:
            reference = None if plan is None else plan.controller_reference()
            command = self._timed("whole_body_controller", lambda: self.controller.step(t, reference, joints, imu))
            if step_100hz:  # as the node publishes it
                self._log.add("wbc_model_odom", t, self.controller.model_configuration[:7])
            self._latency.offer(command)
            applied = self._latency.due(t)  # None (nothing due yet): the last command holds
        else:
            applied = held_command
        if applied is not None:
            self._last_command = applied
        sim.step(applied)
        truth = sim.ground_truth()
        _log_truth(self._log, truth)
        return truth

    def restart_controller(self) -> JointCommand:
        """A new controller as a respawned whole_body_controller node starts: built from the parameters, reset from
        the first joint state it gets (positions, velocities, torques) as started in a running graph, the arm pose
        the scenario driver re-sends; returns the command of its first tick, which has no IMU sample yet (the node
        tracks nothing then). The caller plays what the simulator does with it (e.g. `tick(held_command=...)`)."""
        estimator = EstimatorConfig.from_parameters(self.config.parameters("com_estimator"))
        self.controller = WholeBodyController(
            ControllerConfig.from_parameters(self.config.parameters("whole_body_controller")), self.robot,
            contact_thresholds(estimator))
        joints = self.sim.joint_state()
        self.controller.reset(joints.position_rad, in_running_graph=True,
                              joint_velocities_radps=joints.velocity_radps, joint_efforts_nm=joints.effort_nm)
        pose = self.config.scenario.arm_pose_at(self.sim.time_s)
        if pose is not None:
            self.controller.set_arm_target(ARM_JOINTS, pose.positions_rad)
        return self.controller.step(self.sim.time_s, None, joints, None)

    def _timed(self, name: str, work: Callable[[], Any]) -> Any:
        started = time.perf_counter()
        result = work()
        self.stats[name].record(time.perf_counter() - started)
        return result

    def run(self, progress: Callable[[float], None] | None = None) -> RunResult:
        duration = self.config.duration_s or self.config.scenario.duration_s
        criteria = JudgingCriteria()
        start_height = self.sim.ground_truth().pelvis_position_m[2]
        started = time.perf_counter()
        while self.sim.time_s < duration - 1e-9:
            truth = self.tick()
            if progress is not None and self.sim.tick % 40 == 0:
                progress(self.sim.time_s)
            fallen = (truth.pelvis_position_m[2] < start_height - (start_height - criteria.min_pelvis_height_m)
                      or truth.non_foot_contacts > criteria.max_non_foot_contacts)
            if fallen and self.config.stop_on_fall:
                break
        return self.result(time.perf_counter() - started, criteria)

    def result(self, wall_time_s: float, criteria: JudgingCriteria | None = None) -> RunResult:
        """The run so far, judged (also for a caller that steps `tick()` itself)."""
        label = f"{self.config.scenario.name} {'reactive' if self.config.reactive else 'nominal'}"
        for name, stats in self.stats.items():
            values = stats.summary()
            if name == "whole_body_controller":  # as the node publishes them
                values.update(touchdown_knee_values(self.controller.stats))
            self._log.add_diagnostics(f"/{name}", self.sim.time_s, values)
        run_data = self._log.run_data(label, source="headless")
        analysis = analyse_run(run_data, criteria or JudgingCriteria(), self.robot.total_mass_kg)
        return RunResult(analysis, self.sim.time_s, wall_time_s, {n: s.summary() for n, s in self.stats.items()})


def _log_truth(log: RunLog, truth: GroundTruth) -> None:
    t = truth.stamp_s
    log.add("gt_com", t, truth.com_m)
    log.add("gt_com_offset", t, truth.com_offset_m)
    if truth.cop_m is not None and truth.zmp_m is not None:
        log.add("gt_cop", t, truth.cop_m)
        log.add("gt_zmp", t, truth.zmp_m)
    log.add("gt_odom", t, np.concatenate([truth.pelvis_position_m, truth.pelvis_orientation_xyzw]))
    log.add("gt_non_foot_contacts", t, [truth.non_foot_contacts])
    log.add("gt_payload_mass", t, truth.payload_mass_kg)
    log.add("gt_payload_location", t, truth.payload_location_m)
    for leg in FOOT_KEYS:
        log.add(f"gt_contact_force_{leg}", t, truth.contact_force_n[leg])
    log.add_polygon(t, truth.support_polygon_m)


def _log_estimate(log: RunLog, estimate: ComEstimate, payload: PayloadEstimate | None) -> None:
    t = estimate.stamp_s
    log.add("est_com", t, estimate.com_m)
    log.add("est_com_offset", t, estimate.com_offset_m)
    for leg in FOOT_KEYS:
        log.add(f"est_contact_force_{leg}", t, estimate.contact_force_n[leg])
    if payload is not None:  # the same layouts as the com_estimator's payload topics
        log.add("est_payload_mass", t, [payload.mass_kg, *payload.location_m])
        log.add("est_payload_location", t, payload.location_m)
        log.add("est_payload_hands", t, payload.hand_mass_kg.values())
        log.add("est_payload_confidence", t, [payload.mass_confidence, payload.location_confidence])


def run_scenario(scenario: Scenario, reactive: bool = True, **kwargs: Any) -> RunResult:
    return HeadlessRunner(RunConfig(scenario=scenario, reactive=reactive, **kwargs)).run()



