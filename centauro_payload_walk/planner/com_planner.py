"""The CoM motion planner of paper Sec. III-A: crawl schedule, footholds, swing trajectories and the MPC (ROS-free).

Call `step()` every 10 ms of sim time; it replans every 0.1 s. The MPC starts from the planner's own reference
state (c, c', c''), integrated exactly from its previous solution (open-loop replanning: smooth, and not corrupted
by estimator noise). The payload enters only through c_e in z_k = c_k + c_e - c''_k / w^2 (reactive mode).
A solve that fails, or a replanning instant with a NaN input, keeps the remainder of the previous plan.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.geometry2d import closest_point_in_polygon, convex_hull_ccw, yaw_rad
from centauro_payload_walk.planner.com_trajectory import ComTrajectory
from centauro_payload_walk.planner.config import REPLAN_PERIOD_S, PlannerConfig
from centauro_payload_walk.planner.footsteps import GaitFrame, on_terrain
from centauro_payload_walk.planner.frame_ramp import FrameRamp
from centauro_payload_walk.planner.gait import BACKWARD_CRAWL_ORDER, CRAWL_ORDER, GaitState
from centauro_payload_walk.planner.mpc_qp import MpcProblem, MpcQp, MpcSolution, shift_solution, stance_centre_xy_m
from centauro_payload_walk.planner.nominal_kinematics import NominalKinematics
from centauro_payload_walk.planner.prediction import jerk_prediction
from centauro_payload_walk.planner.quintic import ScalarTransition
from centauro_payload_walk.planner.reference import Foothold, PlannerReference, PlanPreview, SolveStats
from centauro_payload_walk.planner.swing import SwingTrajectory, plan_swing, wheel_floor_height
from centauro_payload_walk.planner.velocity_command import VelocityCommand
from centauro_payload_walk.qp_solver import DenseQpSolver, QpData, QpGuess, QpResult
from centauro_payload_walk.robot_model import FRONT_LEGS, LEG_KEYS, WHEEL_RADIUS_M, RobotModel
from centauro_payload_walk.terrain import Terrain

FOOT_RADIUS_M = 0.6  # upper bound of a foot's distance from the pelvis, for the step length of a turn
# A plan whose CoM goes farther than this from the stance centre within its first DIVERGENCE_CHECK_S is diverging
# (~0.15 m when walking). Later steps are not checked: without a terminal constraint every plan's tail runs off.
MAX_COM_TO_STANCE_CENTRE_M = 0.5
DIVERGENCE_CHECK_S = 0.5
# A stance foot's foothold becomes where the estimate has it this long after its planned touchdown (it has landed and
# is loaded by then), and again LANDED_BY_S after it; a measured foothold farther than MAX_FOOTHOLD_CORRECTION_M
# from the plan is an estimate that lost the robot, and is not used. The second read is for a late foot: a bent front
# leg (the controller's front_landing_knee_rad) lands up to 0.19 s after its planned touchdown at t_s 0.6 s, and read
# at 0.05 s only, the plan kept a point in the air short of where it landed (test-1-fast at 0.1 m/s, reactive 40 s:
# ZMP outside 18.3 %; read at 0.05 and 0.25 s: 3.3 %, test-1 reactive's model gap 4.5 -> 4.9 cm; at 0.25 s only:
# 2.4 %, but that gap 5.1 cm; at 0.05 s unless the estimate had the foot more than AIRBORNE_FOOT_M up: 12.0 %;
# docs/tracking_history.md, issue 14, "test-1-fast: the late front feet")
LANDED_AFTER_S = 0.05
LANDED_BY_S = 0.25
MAX_FOOTHOLD_CORRECTION_M = 0.3
HEIGHT_TRANSITION_S = 1.0  # a new com_height_m (or the start-up height) is reached along a quintic this long
# At (re)initialisation a foot this far above the ground under it is in the air (the planner restarted while the
# robot was mid-swing): it is landed first, straight down at LANDING_SPEED_MPS, in at most LANDING_SHARE of a swing
# time. Soon: late in a swing the CoM is already ahead of the three feet's diagonal, and until the foot is down the
# MPC can keep the ZMP inside only by accelerating the CoM further out (landing in 0.5 s fell, measured). A front
# foot ahead of the other one with the CoM plus c_e at rest outside what the MPC admits over the three other feet
# lands at TIPPING_LANDING_SPEED_MPS: at 0.25 m/s such a foot, left 5.5-7.5 cm up by a dead controller, landed in
# 0.22-0.3 s, the CoM was thrown forward at 1.0-1.6 m/s^2 meanwhile, the plan peaked at 0.44-0.57 m/s and the graph's
# robot tipped forward; at 0.6 m/s (down within about one MPC step) 0.28 m/s, walking after a front touchdown
# 0.38-0.45. Every landing at 0.6 m/s made a planner reset 0.4 s into an rf swing (behind lf) fall 4.9 s later
# (headless; at 0.25 it walked on), and raised the plan after a hind foot's by 0.03-0.05 m/s (docs/faults_history.md,
# "The respawn test's fall: the landing")
# A foot less high than that counts as on the ground and is held on it (its foothold at the ground's height): at 3 cm
# a foot that was lifting off when the controller stopped stayed up, the controller held it there as a stance foot
# and the robot rocked on three (measured: 0 N on it for 1 s of the "four feet" settling, then the plan diverged)
AIRBORNE_FOOT_M = 0.01
LANDING_SHARE = 0.5
LANDING_SPEED_MPS = 0.25
TIPPING_LANDING_SPEED_MPS = 0.6
# The MPC failing this many replans in a row (0.2 s) has lost the robot: the remainder of its last plan has no
# terminal constraint and runs off (a reference at 0.4 m/s reached 80 m/s within 1.6 s of "diverging" solves and
# the robot followed it to the ground, graph pause run, measured 2026-12-16). With a pelvis estimate the planner
# starts over from the measured stance instead, as a restarted planner does (`_initialise`)
MAX_FAILED_REPLANS = 2


class ComPlanner:
    """Crawl-gait CoM planner. Not thread-safe: one caller drives `step()`."""

    _time_s: float  # of the last step
    _first_solve_s: float  # solves happen at _first_solve_s + k REPLAN_PERIOD_S
    _next_solve_s: float

    def __init__(self, config: PlannerConfig, robot: RobotModel, terrain: Terrain) -> None:
        self._config = config
        self._backward_footing = config.backward_footing()
        self._pending_config: PlannerConfig | None = None
        self._robot = robot
        self._terrain = terrain
        self._estimated_pelvis: pin.SE3 | None = None  # world_T_pelvis from the estimator
        self._kinematics = NominalKinematics(robot)
        self._solver = DenseQpSolver()
        self._qp = self._make_qp(config)
        self._stats: SolveStats | None = None
        self._failures = 0
        self._failed_in_a_row = 0
        self._restarts_after_failures = 0
        self._reach_raised_touchdowns = 0
        self._reach_raised_last: dict[str, float] = {}  # leg -> the planned touchdown [s] last counted raised
        self._front_reach_m: float | None = None
        self._resting = False  # come_to_rest(): no new steps, whatever the command
        self._last_problem: tuple[MpcProblem, QpData, QpGuess | None] | None = None
        self._last_solution: MpcSolution | None = None
        self._command: VelocityCommand | None = None
        self._com_offset_xy_m = np.zeros(2)
        self._joint_positions = self._kinematics.standing_joints()
        self._input_faults: set[str] = set()
        self._initialise(0.0)  # defines the state; the first step re-initialises from its joints
        self._initialised = False

    # -- public API -------------------------------------------------------------------------------------------------

    @property
    def config(self) -> PlannerConfig:
        """The configuration the next solve will use."""
        return self._pending_config or self._config

    def set_config(self, config: PlannerConfig) -> None:
        """Takes effect at the next solve (gains, horizon, gait timing, CoM height, foot offsets)."""
        self._pending_config = config

    @property
    def last_solve_stats(self) -> SolveStats | None:
        return self._stats

    @property
    def last_problem(self) -> tuple[MpcProblem, QpData, QpGuess | None] | None:
        """The last MPC instance, the QP built from it and its warm start (for benchmarks and reproduction)."""
        return self._last_problem

    @property
    def last_solution(self) -> MpcSolution | None:
        """The last successful MPC solution (jerks, vertex weights, CoM and ZMP over the horizon)."""
        return self._last_solution

    @property
    def pelvis_lag_m(self) -> np.ndarray | None:
        """(2,) planned minus estimated pelvis position, in the gait frame's axes (forward, left) [m]: how far the real
        robot is behind its plan; None without a pose estimate."""
        if self._estimated_pelvis is None:
            return None
        lag_world = self._planned_pelvis_xy(self._time_s) - self._estimated_pelvis.translation[:2]
        return np.asarray(self._frame_rotation().T @ lag_world)

    @property
    def com_offset_in_use_xy_m(self) -> np.ndarray:
        """(2,) c_e as eq. (7) uses it, world frame [m]: the latest estimated offset in reactive mode, zero in nominal
        mode. The plan's ZMP is c + this - c'' / omega^2 (for judging a plan against the real ZMP)."""
        return self._offset_xy_m().copy()

    @property
    def restarts_after_failures(self) -> int:
        """How often MAX_FAILED_REPLANS failed solves in a row made the planner start over from the measured stance."""
        return self._restarts_after_failures

    @property
    def front_touchdowns_pelvis_raised(self) -> int:
        """Front touchdowns for which the gamma term's pelvis target was moved forward (front_reach_ahead_m)."""
        return self._reach_raised_touchdowns

    @property
    def last_front_reach_m(self) -> float | None:
        """At the last front lift-off: its foothold's distance ahead of the planned pelvis at the planned touchdown,
        along the heading [m] (how far the bent front leg has to reach); None before the first."""
        return self._front_reach_m

    @property
    def walking(self) -> bool:
        """True from the gait's start until it has come back to rest on four feet."""
        return self._gait.walking or self._gait.swing is not None

    @property
    def resting(self) -> bool:
        return self._resting

    def come_to_rest(self, resting: bool = True) -> None:
        """True: start no new step (the swing in progress lands, the CoM settles over four feet), as for a zero
        command; False: follow the command again. The degraded mode of a node whose inputs fell silent."""
        self._resting = bool(resting)

    def reset(self) -> None:
        """Start over from the next step's joints and pelvis estimate (also when time goes backwards, e.g. a sim
        reset): an estimate from before the reset is not used for the new start."""
        self._initialised = False
        self._estimated_pelvis = None

    def step(
        self,
        time_s: float,
        velocity_command: VelocityCommand | None,
        com_offset_xy: np.ndarray | None,
        joint_positions: np.ndarray | None,
        pelvis_pose_estimate: np.ndarray | None = None,
    ) -> PlannerReference:
        """Advance to `time_s` (sim time) with the latest inputs (None = no new value) and return the reference.

        `pelvis_pose_estimate` (7,) is the estimator's world_T_pelvis: x, y, z [m] (leg odometry), quaternion x, y, z,
        w (IMU). With it, a foot that has landed is held where the estimate (pose + measured joints) has it, not where
        it was planned to land, so the MPC balances the CoM over the real stance feet; the controller keeps its model
        on the same feet. None: the planned footholds stay.
        """
        if not math.isfinite(time_s):
            raise InputError(f"time_s must be finite, got {time_s}")
        restart = not self._initialised or time_s < self._time_s - 1e-9
        if restart:
            self._command = None  # a command from before a restart (e.g. a simulator reset) is not for this run
        self._take_inputs(velocity_command, com_offset_xy, joint_positions, pelvis_pose_estimate)
        if restart:
            self._initialise(time_s)
        self._advance(time_s)
        if time_s >= self._next_solve_s - 1e-9:
            self._replan(time_s)
            periods = math.floor((time_s - self._first_solve_s) / REPLAN_PERIOD_S + 1e-6) + 1
            self._next_solve_s = self._first_solve_s + periods * REPLAN_PERIOD_S
        return self._reference(time_s)

    # -- inputs and state -------------------------------------------------------------------------------------------

    def _take_inputs(
        self,
        command: VelocityCommand | None,
        com_offset_xy: np.ndarray | None,
        joints: np.ndarray | None,
        pelvis_pose: np.ndarray | None,
    ) -> None:
        if command is not None:
            self._command = command
        if pelvis_pose is not None:
            pose = np.asarray(pelvis_pose, dtype=float)
            if pose.shape != (7,):
                raise InputError(f"pelvis_pose_estimate must have shape (7,) (position, quaternion), got {pose.shape}")
            norm = float(np.linalg.norm(pose[3:]))
            if np.all(np.isfinite(pose)) and abs(norm - 1.0) < 1e-3:  # a bad estimate is ignored: the last good stays
                self._estimated_pelvis = pin.XYZQUATToSE3(np.concatenate([pose[:3], pose[3:] / norm]))
        if com_offset_xy is not None:
            offset = np.asarray(com_offset_xy, dtype=float)
            if offset.shape != (2,):
                raise InputError(f"com_offset_xy must have shape (2,), got {offset.shape}")
            self._accept("com_offset_xy", offset, "_com_offset_xy_m")
        if joints is not None:
            positions = np.asarray(joints, dtype=float)
            if positions.shape != (self._robot.n_joints,):
                raise InputError(f"joint_positions must have shape ({self._robot.n_joints},), got {positions.shape}")
            self._accept("joint_positions", positions, "_joint_positions")

    def _accept(self, name: str, value: np.ndarray, attribute: str) -> None:
        """A NaN input is not used and blocks solving until a finite value of it arrives."""
        if np.all(np.isfinite(value)):
            setattr(self, attribute, value.copy())
            self._input_faults.discard(name)
        else:
            self._input_faults.add(name)

    def _initialise(self, time_s: float) -> None:
        # from the estimated pelvis if there is one (a restart in a running graph: the estimator's world frame, the
        # one the controller's model is aligned in), else the standing pose everyone starts from
        pelvis = self._estimated_pelvis
        feet, com = self._kinematics.initial_stance(self._joint_positions, pelvis)
        self._footholds: dict[str, np.ndarray] = feet
        self._swings: dict[str, SwingTrajectory | None] = dict.fromkeys(LEG_KEYS)
        self._gait = GaitState(contact_start_s=time_s)
        if pelvis is None:
            base = self._robot.q_standing
            self._frame = GaitFrame(float(base[0]), float(base[1]), yaw_rad(base[3:7]))
        else:  # where the feet are: walking, the frame runs ahead of the pelvis (measured 16 cm, test-1 at 9.3 s)
            self._frame = self._frame_of_stance(feet, yaw_rad(pin.SE3ToXYZQUAT(pelvis)[3:7]))
        # leg -> the sim times [s] still to come at which its foothold is read from the estimate (after a touchdown)
        self._foothold_reads: dict[str, list[float]] = {}
        self._ramp = FrameRamp(time_s, 0.0)  # of the frame's speed, walking backwards (_moving_s)
        self._walking_backward = False  # the command's vx < 0 at the last solve while walking
        ground = float(np.mean([feet[leg][2] for leg in LEG_KEYS]))
        self._height = ScalarTransition(float(com[2]) - ground, self._config.com_height_m, time_s, HEIGHT_TRANSITION_S)
        self._pelvis_from_com_body_m = self._kinematics.pelvis_from_com_in_pelvis_frame(self._joint_positions)
        self._preview: PlanPreview | None = None
        self._last_good: tuple[float, QpResult, PlannerConfig] | None = None
        self._time_s = time_s
        self._first_solve_s = time_s
        self._next_solve_s = time_s
        self._initialised = True
        if pelvis is not None:  # mid-walk: the crawl goes on with the foot it left farthest behind
            self._gait = GaitState(contact_start_s=time_s, next_leg_index=CRAWL_ORDER.index(self._trailing_leg(
                CRAWL_ORDER, 1.0)))
        # no settling on four feet beyond the contact phase: with 1.5 s of it the CoM was pulled back over the four
        # feet while the gait frame ran on, and the first strides lunged after it (true pelvis 0.54-0.66 m/s after a
        # reset headless, 0.39-0.48 without at 5 of 6 gait phases, 11.8 s 0.65; walking 0.47; docs/faults_history.md)
        self._land_airborne_foot(time_s, com[:2])
        self._trajectory = self._balanced_start(time_s, com[:2])
        self._walking_plans_since_s: float | None = None  # the plans in use since then planned the swings ahead

    def _balanced_start(self, time_s: float, com_xy: np.ndarray) -> ComTrajectory:
        """At rest at `com_xy`, accelerating so that its ZMP is the point nearest to the CoM (plus c_e) that the MPC
        admits over the feet on the ground. The robot stands balanced, so its real ZMP is in its support; a restart
        mid-walk (three feet, the CoM ahead of the triangle's diagonal) started with a zero acceleration put the
        ZMP outside, and the MPC, bound to bring it in at once, threw the CoM forward (docs/faults_history.md)."""
        zmp_at_rest = com_xy + self._offset_xy_m()
        state = np.zeros((3, 2))
        state[0] = com_xy
        on_ground = [leg for leg in LEG_KEYS if self._swings[leg] is None]
        state[2] = self._config.omega_radps**2 * (zmp_at_rest - self._admissible_zmp(zmp_at_rest, on_ground))
        return ComTrajectory(start_s=time_s, sample_time_s=1.0, initial_state=state, jerk_mps3=np.zeros((0, 2)))

    def _offset_xy_m(self) -> np.ndarray:
        return self._com_offset_xy_m if self._config.use_estimated_offset else np.zeros(2)

    def _admissible_zmp(self, zmp_xy: np.ndarray, legs: list[str]) -> np.ndarray:
        """(2,) the point nearest to `zmp_xy` that the MPC admits over the feet of `legs` on the ground."""
        stance = np.array([self._footholds[leg][:2] for leg in legs])
        centre = stance.mean(axis=0)
        # every foot's weight >= the largest lower bound: a (conservative) share of each vertex is fixed
        shrink = 1.0 - len(stance) * self._config.tipping_weight_bound
        return closest_point_in_polygon(zmp_xy, centre + shrink * (convex_hull_ccw(stance) - centre))

    def _frame_of_stance(self, feet: dict[str, np.ndarray], yaw: float) -> GaitFrame:
        """The gait frame (heading `yaw`) that puts the nominal foot offsets best (least squares) on `feet`."""
        turned = GaitFrame(0.0, 0.0, yaw)
        origin = np.mean([feet[leg][:2] - turned.point(self._config.nominal_foot_xy_m(leg)) for leg in LEG_KEYS],
                         axis=0)
        return GaitFrame(float(origin[0]), float(origin[1]), yaw)

    def _trailing_leg(self, order: tuple[str, ...], direction: float) -> str:
        """The foot farthest behind its nominal place around the gait frame along the direction of walking
        (`direction` +1 forward, -1 backward; a swinging foot where it lands): in a crawl the one that stepped longest
        ago, so the next to step. Reversed, the foot that stepped last is the farthest behind and steps first: each
        foot retraces its step, the crawl runs backwards. Ties (the standing stance) go to the first in `order`."""
        frame, cfg = self._frame, self._footing()
        heading = direction * np.array([math.cos(frame.yaw_rad), math.sin(frame.yaw_rad)])

        def ahead_m(leg: str) -> float:
            swing = self._swings[leg]
            foothold = self._footholds[leg] if swing is None else swing.end_m  # a swinging foot: where it lands
            return float(heading @ (foothold[:2] - frame.point(cfg.nominal_foot_xy_m(leg))))

        return min(order, key=lambda leg: round(ahead_m(leg), 3))

    def _gait_in_direction(self, velocity: tuple[float, float, float]) -> GaitState:
        """The gait with the crawl order for `velocity` (config backward_crawl: mirrored when vx < 0). A change of
        order (walking starts backwards, the command reverses) goes on with the foot now trailing the most."""
        backward = self._config.backward_crawl and velocity[0] < 0.0
        order = BACKWARD_CRAWL_ORDER if backward else CRAWL_ORDER
        if order == self._gait.order:
            return self._gait
        return self._gait.in_order(order, self._trailing_leg(order, -1.0 if backward else 1.0))

    def _land_airborne_foot(self, time_s: float, com_xy: np.ndarray) -> None:
        """Started from a measured stance with a foot in the air: that foot lands first, straight down, and the
        crawl goes on with the leg after it; the others are held on the ground (their footholds at its height). The
        ground under each foot is the terrain, levelled on the lowest foot (the pelvis height of the standing pose
        is not the measured one)."""
        terrain = self._terrain
        floor = {leg: wheel_floor_height(terrain, float(p[0]), float(p[1]), WHEEL_RADIUS_M)
                 for leg, p in self._footholds.items()}
        level = min(float(self._footholds[leg][2]) - floor[leg] for leg in LEG_KEYS)
        height = {leg: float(self._footholds[leg][2]) - floor[leg] - level for leg in LEG_KEYS}
        leg = max(LEG_KEYS, key=lambda name: height[name])
        for other in LEG_KEYS:
            if other != leg or height[leg] <= AIRBORNE_FOOT_M:
                self._footholds[other] = np.array([*self._footholds[other][:2], floor[other] + level])
        if height[leg] <= AIRBORNE_FOOT_M:
            return
        start = self._footholds[leg]
        target = np.array([start[0], start[1], floor[leg] + level])
        speed = TIPPING_LANDING_SPEED_MPS if self._lands_ahead_over_tipping_com(leg, com_xy) else LANDING_SPEED_MPS
        touchdown_s = time_s + min(height[leg] / speed, LANDING_SHARE * self._config.t_swing_s)
        self._swings[leg] = SwingTrajectory(leg, time_s, touchdown_s, start, target, float(start[2]))
        self._gait = self._gait.landing(leg, time_s, touchdown_s)

    def _lands_ahead_over_tipping_com(self, leg: str, com_xy: np.ndarray) -> bool:
        """Is `leg` a front foot ahead of the other one (along the heading) and the CoM plus c_e at rest outside what
        the MPC admits over the three other feet? Then the MPC can keep its ZMP inside them only by throwing the CoM
        forward until the foot is down."""
        other_front = {"lf": "rf", "rf": "lf"}.get(leg)
        if other_front is None:
            return False
        heading = np.array([math.cos(self._frame.yaw_rad), math.sin(self._frame.yaw_rad)])
        if float(heading @ (self._footholds[leg][:2] - self._footholds[other_front][:2])) <= 0.0:
            return False
        zmp_at_rest = com_xy + self._offset_xy_m()
        supporting = [other for other in LEG_KEYS if other != leg]
        return bool(np.linalg.norm(zmp_at_rest - self._admissible_zmp(zmp_at_rest, supporting)) > 0.0)

    def _scaled_command(self, time_s: float) -> tuple[float, float, float] | None:
        """(vx, vy, yaw rate) if the command says walk at `time_s`, else None; scaled down (all three alike) so
        that a foot moves at most max_step_length_m per swing, i.e. per crawl cycle of 4 strides, and at most
        max_lateral_step_m of that sideways (the legs reach less far sideways than fore and aft, see the yaml)."""
        command = self._command
        if command is None or self._resting or not command.is_active(time_s):
            return None
        cfg = self._config
        cycle_s = 4.0 * cfg.stride_s
        step_m = (math.hypot(command.vx_mps, command.vy_mps) + abs(command.yaw_rate_radps) * FOOT_RADIUS_M) * cycle_s
        lateral_step_m = abs(command.vy_mps) * cycle_s
        scale = min(1.0, cfg.max_step_length_m / step_m)
        if lateral_step_m > 0.0:
            scale = min(scale, cfg.max_lateral_step_m / lateral_step_m)
        return command.vx_mps * scale, command.vy_mps * scale, command.yaw_rate_radps * scale

    def _walk_velocity(self, time_s: float) -> tuple[float, float, float] | None:
        """The frame's velocity while walking: the scaled command."""
        return self._scaled_command(time_s)

    def _moving_s(self, velocity: tuple[float, float, float], from_s: float, to_s: float) -> float:
        """How long at `velocity` moves the gait frame as far as it goes from `from_s` to `to_s`: walking backwards
        it ramps up to the command after a start or a reversal (planner.frame_ramp, config backward_ramp_s)."""
        if velocity[0] < 0.0:
            return self._ramp.elapsed_s(from_s, to_s)
        return to_s - from_s

    def _advance(self, time_s: float) -> None:
        """Move the gait frame with the command, then apply touchdowns and lift-offs due by `time_s`."""
        velocity = self._walk_velocity(time_s)
        if self._gait.walking and velocity is not None and time_s > self._time_s:
            self._frame = self._frame.advanced(*velocity, self._moving_s(velocity, self._time_s, time_s))
        self._time_s = time_s
        self._take_landed_footholds(time_s)
        cfg = self._config
        while True:
            swing = self._gait.swing
            if swing is not None and swing.touchdown_s <= time_s + 1e-9:
                trajectory = self._swings[swing.leg]
                assert trajectory is not None
                self._footholds[swing.leg] = trajectory.end_m
                self._foothold_reads[swing.leg] = [swing.touchdown_s + LANDED_AFTER_S, swing.touchdown_s + LANDED_BY_S]
                self._swings[swing.leg] = None
                self._gait = self._gait.touched_down()
                continue
            liftoff = self._gait.next_liftoff_s(cfg.t_swing_s, cfg.t_contact_s)
            if swing is None and liftoff is not None and liftoff <= time_s + 1e-9:
                if velocity is None or not self._plan_covers_swing(liftoff, liftoff + cfg.t_swing_s):
                    # command zero or stale, or no plan made for this swing: stay on four feet; walking restarts
                    # (with a contact phase) at a solve that sees an active command
                    self._gait = self._gait.stopped()
                    continue
                leg = self._gait.next_leg
                self._gait = self._gait.lifted(liftoff, cfg.t_swing_s)
                touchdown_s = liftoff + cfg.t_swing_s
                target = self._touchdown_target(leg, touchdown_s, velocity, time_s)
                if leg in FRONT_LEGS:
                    heading = self._frame_rotation()[:, 0]
                    self._front_reach_m = float(heading @ (target[:2] - self._planned_pelvis_xy(touchdown_s)))
                self._foothold_reads.pop(leg, None)
                self._swings[leg] = plan_swing(
                    leg, liftoff, touchdown_s, self._footholds[leg], target, cfg.step_height_m, self._terrain,
                    WHEEL_RADIUS_M,
                )
                continue
            break

    def _plan_covers_swing(self, liftoff_s: float, touchdown_s: float) -> bool:
        """Was the CoM plan in use made while walking (so it knows the lift-off), a whole contact phase of such
        plans before the lift-off, and does it last to touchdown? Plans solved at rest (come_to_rest, a zero or
        stale command) settle the CoM over four feet instead of shifting it over the next support triangle: with
        the rest lifted 0.1 s before the lift-off the leg lifted with the CoM on its side (headless, an estimator
        paused 1.4 s at 4.0 s: the reference threw the CoM at 0.85 m/s, two restarts after failed solves;
        docs/faults_history.md). Then the gait stops there, and walking starts again with a whole contact phase."""
        plan, since_s = self._trajectory, self._walking_plans_since_s
        return (since_s is not None and liftoff_s >= since_s + self._config.t_contact_s - 1e-9
                and plan.start_s >= self._gait.started_s - 1e-9 and plan.end_s >= touchdown_s - 1e-9)

    def _touchdown_target(
        self, leg: str, touchdown_s: float, velocity: tuple[float, float, float], now_s: float
    ) -> np.ndarray:
        """Where `leg` lands at `touchdown_s`: its nominal offset around the frame at mid-stance (planner.footsteps)."""
        cfg = self._footing()
        frame_mid = self._frame.advanced(*velocity, self._moving_s(velocity, now_s,
                                                                   touchdown_s + 0.5 * cfg.stance_duration_s))
        frame_td = self._frame.advanced(*velocity, self._moving_s(velocity, now_s, touchdown_s))
        return on_terrain(frame_mid.point(cfg.nominal_foot_xy_m(leg)), leg, cfg, self._terrain, WHEEL_RADIUS_M,
                          frame_td)

    def _take_landed_footholds(self, time_s: float) -> None:
        """Feet that landed LANDED_AFTER_S and LANDED_BY_S ago: their foothold (x, y) is where the estimate has them."""
        if self._estimated_pelvis is None:
            return
        due = [leg for leg, reads in self._foothold_reads.items() if time_s >= reads[0] - 1e-9]
        if not due:
            return
        measured = self._kinematics.foot_positions(self._estimated_pelvis, self._joint_positions)
        for leg in due:
            reads = [read_s for read_s in self._foothold_reads[leg] if time_s < read_s - 1e-9]  # one read per step
            if reads:
                self._foothold_reads[leg] = reads
            else:
                del self._foothold_reads[leg]
            correction = measured[leg][:2] - self._footholds[leg][:2]
            if float(np.linalg.norm(correction)) <= MAX_FOOTHOLD_CORRECTION_M:
                self._footholds[leg] = np.array([*measured[leg][:2], self._footholds[leg][2]])

    def _planned_pelvis_xy(self, time_s: float) -> np.ndarray:
        com_xy = self._trajectory.state(time_s)[0]
        return np.asarray(com_xy + self._frame_rotation() @ self._pelvis_from_com_body_m[:2])

    # -- MPC --------------------------------------------------------------------------------------------------------

    @staticmethod
    def _make_qp(cfg: PlannerConfig) -> MpcQp:
        prediction = jerk_prediction(cfg.horizon_steps, cfg.sample_time_s, cfg.omega_radps)
        return MpcQp(prediction, cfg.alpha, cfg.beta, cfg.gamma, cfg.w_min, cfg.w_max, cfg.tipping_weight_bound)

    def _apply_pending_config(self, time_s: float) -> None:
        new, old = self._pending_config, self._config
        self._pending_config = None
        if new is None or new == old:
            return
        self._config = new
        self._backward_footing = new.backward_footing()
        if new.com_height_m != old.com_height_m:
            current = self._height.state(time_s)[0]
            self._height = ScalarTransition(current, new.com_height_m, time_s, HEIGHT_TRANSITION_S)
        self._qp = self._make_qp(new)

    def _replan(self, time_s: float) -> None:
        self._apply_pending_config(time_s)
        cfg = self._config
        velocity = self._walk_velocity(time_s)
        if velocity is not None:
            starting = not self._gait.walking
            if starting:
                self._gait = self._gait.started(time_s)
            elif self._walking_plans_since_s is None and self._gait.swing is None:
                # walking again after plans made at rest (come_to_rest, a stale or zero command) within a four-feet
                # phase: the lift-off due in it would get less than a contact phase of walking plans and be refused
                # when due (_plan_covers_swing), so the phase starts over now and every plan sees the lift-off it
                # gets. Planned on schedule, the plans threw the CoM for a lift-off then refused (graph: no cmd_vel for
                # 0.86 s, rf lifted 0.58 s late with c + c_e inside the ZMP's tipping margin of its swing, the plan ran
                # at 0.79 m/s, the robot fell; headless with such a gap after a controller restart, planned 0.56 ->
                # 0.43-0.46 m/s, true pelvis 0.49-0.50 -> 0.41-0.42; docs/faults_history.md, "The respawn test's fall:
                # the second crossing")
                self._gait = self._gait.started(time_s)
            backward = velocity[0] < 0.0
            if starting or (backward and not self._walking_backward):  # started, or reversed while walking
                self._ramp = FrameRamp(time_s, cfg.backward_ramp_s)
            self._walking_backward = backward
            self._gait = self._gait_in_direction(velocity)
        if self._input_faults:
            self._record_failure(time_s, "nan_input", 0.0)
            return
        started = time.perf_counter()
        n, sample_time = cfg.horizon_steps, cfg.sample_time_s
        times = time_s + sample_time * np.arange(1, n + 1)  # (N,)
        swings, footholds = self._horizon_swings(time_s, float(times[-1]), velocity)
        stance = np.ones((n, 4), dtype=bool)
        feet_xy = np.empty((n, 4, 2))
        for i, leg in enumerate(LEG_KEYS):
            before = time_s
            for k, t_k in enumerate(times):
                feet_xy[k, i] = _foot_xy(swings[leg], self._footholds[leg], float(t_k))
                stance[k, i] = not any(_airborne(s, before, float(t_k)) for s in swings[leg])
                before = float(t_k)
        self._pelvis_from_com_body_m = self._kinematics.pelvis_from_com_in_pelvis_frame(self._joint_positions)
        com_offset = self._offset_xy_m()
        initial_state = self._trajectory.state(time_s)
        try:
            problem = MpcProblem(
                initial_state=initial_state,
                com_offset_xy_m=com_offset,
                com_to_pelvis_xy_m=self._frame_rotation() @ (self._pelvis_from_com_body_m[:2]
                                                             + self._footing().stance_centre_xy_m),
                stance=stance,
                footholds_xy_m=feet_xy,
                all_feet_centre_xy_m=self._pelvis_target(times, swings, feet_xy.mean(axis=1), velocity),
                zmp_reference_xy_m=self._zmp_reference(times, stance, feet_xy, velocity),
            )
        except InputError:
            self._record_failure(time_s, "invalid_problem", time.perf_counter() - started)
            return
        data = self._qp.build(problem)
        guess = self._warm_start_guess(time_s, data)
        self._last_problem = (problem, data, guess)
        result = self._solver.solve(data, guess)
        elapsed = time.perf_counter() - started
        if not result.solved:
            self._record_failure(time_s, result.status, elapsed, result)
            return
        solution = self._qp.solution(problem, result.x)
        checked = max(1, round(DIVERGENCE_CHECK_S / sample_time))
        distance = np.linalg.norm(solution.com_xy_m[:checked] - problem.stance_centre_xy_m[:checked], axis=1)
        if distance.max() > MAX_COM_TO_STANCE_CENTRE_M:
            self._record_failure(time_s, "diverging", elapsed, result)  # feasible, but the CoM runs away
            return
        self._failed_in_a_row = 0
        self._last_solution = solution
        self._trajectory = ComTrajectory(time_s, sample_time, initial_state, solution.jerk_mps3)
        if velocity is None:
            self._walking_plans_since_s = None
        elif self._walking_plans_since_s is None:
            self._walking_plans_since_s = time_s
        self._last_good = (time_s, result, cfg)
        self._preview = PlanPreview(
            solve_stamp_s=time_s,
            times_s=times,
            com_xy_m=solution.com_xy_m,
            zmp_xy_m=solution.zmp_xy_m,
            com_height_m=self._com_height_state(time_s)[0],
            footholds=tuple(footholds),
            vertex_weights=solution.vertex_weights * problem.stance,  # a swing foot's weight is free: not shown
        )
        self._stats = SolveStats(
            stamp_s=time_s,
            solved=True,
            status=result.status,
            iterations=result.iterations,
            solve_time_s=result.solve_time_s,
            total_time_s=elapsed,
            warm_start_used=result.warm_start_used,
            failures_total=self._failures,
        )

    def _pelvis_target(
        self,
        times_s: np.ndarray,
        swings: dict[str, list[SwingTrajectory]],
        feet_centre_xy_m: np.ndarray,
        velocity: tuple[float, float, float] | None,
    ) -> np.ndarray:
        """(N, 2) eq. (4)'s c_p_ref_k: the all-feet centre, walking forward with front_reach_ahead_m moved forward
        along the heading where the pelvis it puts (the centre minus the stance-centre offset) is farther than that
        behind a swinging front foot's foothold: at the touchdown and one step after it (the foot lands up to 0.13 s
        late), and before it by the frame's travel to the touchdown, so the target rises with the walk instead of
        jumping. A bent front leg lands late when its foothold is beyond its reach from the pelvis, and the robot then
        stands on the other diagonal (README, faster walking: 77 cm ahead at 0.1 m/s reactive, 0.13 s late)."""
        reach_m = self._config.front_reach_ahead_m
        if reach_m <= 0.0 or velocity is None or velocity[0] <= 0.0:
            return feet_centre_xy_m
        target = feet_centre_xy_m.copy()
        rotation = self._frame_rotation()
        heading = rotation[:, 0]
        centre_ahead_m = heading @ (rotation @ self._footing().stance_centre_xy_m)  # of the pelvis it puts
        after_s = self._config.sample_time_s
        for leg in FRONT_LEGS:
            for swing in swings[leg]:
                floor = heading @ swing.end_m[:2] - reach_m + centre_ahead_m  # for the centre, along the heading
                window = (times_s > swing.liftoff_s + 1e-9) & (times_s <= swing.touchdown_s + after_s + 1e-9)
                before_s = np.maximum(swing.touchdown_s - times_s[window], 0.0)
                raise_m = np.maximum(floor - velocity[0] * before_s - target[window] @ heading, 0.0)
                target[window] += raise_m[:, None] * heading
                if raise_m.any() and self._reach_raised_last.get(leg) != swing.touchdown_s:
                    self._reach_raised_last[leg] = swing.touchdown_s
                    self._reach_raised_touchdowns += 1
        return target

    def _zmp_reference(
        self,
        times_s: np.ndarray,
        stance: np.ndarray,
        feet_xy: np.ndarray,
        velocity: tuple[float, float, float] | None,
    ) -> np.ndarray | None:
        """(N, 2) eq. (4)'s z_ref_k, or None for the paper's (the stance feet's centre, which in a four-feet phase is
        where the two diagonals cross and jumps by a triangle's width at each lift-off and touchdown). Walking
        backwards, in a four-feet phase it is blended (backward_contact_zmp_blend) with the line from the centre of
        the three feet that stood during the swing before to the centre of the three that stand during the swing
        after, so that at 1 z_ref moves continuously across the phase."""
        blend = self._config.backward_contact_zmp_blend
        if velocity is None or velocity[0] >= 0.0 or blend <= 0.0:
            return None
        # the schedule beyond the horizon too: its last four-feet steps lead to a lift-off after it
        cfg = self._config
        phases = self._gait.upcoming_swings(cfg.t_swing_s, cfg.t_contact_s, float(times_s[-1]) + cfg.stride_s,
                                            self._gait.walking)
        touchdowns = [(phase.touchdown_s, phase.leg) for phase in phases]
        if self._gait.last_leg is not None and self._gait.swing is None:
            touchdowns.append((self._gait.contact_start_s, self._gait.last_leg))
        liftoffs = [(phase.liftoff_s, phase.leg) for phase in phases]
        reference = stance_centre_xy_m(stance, feet_xy)
        for k, t_k in enumerate(times_s):
            before = [event for event in touchdowns if event[0] <= t_k + 1e-9]
            after = [event for event in liftoffs if event[0] > t_k + 1e-9]
            if not stance[k].all() or not before or not after:
                continue
            (landed_s, landed), (lifts_s, lifts) = max(before), min(after)
            share = (t_k - landed_s) / max(lifts_s - landed_s, 1e-9)
            centre = {leg: feet_xy[k, [i for i, other in enumerate(LEG_KEYS) if other != leg]].mean(axis=0)
                      for leg in (landed, lifts)}
            line = (1.0 - share) * centre[landed] + share * centre[lifts]
            reference[k] += blend * (line - reference[k])
        return reference

    def _record_failure(self, time_s: float, status: str, elapsed_s: float, result: QpResult | None = None) -> None:
        self._failures += 1
        if status != "nan_input":  # a NaN input blocks the solve, the plan is not at fault
            self._failed_in_a_row += 1
            if self._failed_in_a_row >= MAX_FAILED_REPLANS and self._estimated_pelvis is not None:
                self._failed_in_a_row = 0
                self._restarts_after_failures += 1
                self._initialised = False  # the next step starts over from its joints and the estimated pelvis
        self._stats = SolveStats(
            stamp_s=time_s,
            solved=False,
            status=status,
            iterations=result.iterations if result is not None else 0,
            solve_time_s=result.solve_time_s if result is not None else 0.0,
            total_time_s=elapsed_s,
            warm_start_used=result.warm_start_used if result is not None else False,
            failures_total=self._failures,
        )

    def _horizon_swings(
        self, time_s: float, until_s: float, velocity: tuple[float, float, float] | None
    ) -> tuple[dict[str, list[SwingTrajectory]], list[Foothold]]:
        """Per leg the swings within the horizon (the one in progress, then predicted ones), and all footholds."""
        cfg = self._config
        keep_walking = self._gait.walking and velocity is not None
        phases = self._gait.upcoming_swings(cfg.t_swing_s, cfg.t_contact_s, until_s, keep_walking)
        swings: dict[str, list[SwingTrajectory]] = {leg: [] for leg in LEG_KEYS}
        latest = dict(self._footholds)
        footholds = [Foothold(leg, self._gait.contact_start_s, latest[leg]) for leg in LEG_KEYS
                     if self._swings[leg] is None]
        for phase in phases:
            current = self._swings[phase.leg]
            if current is not None and current.liftoff_s == phase.liftoff_s:
                trajectory = current
            else:
                assert velocity is not None
                target = self._touchdown_target(phase.leg, phase.touchdown_s, velocity, time_s)
                start = latest[phase.leg]
                # only x, y of predicted swings enter the MPC; the terrain-aware apex is sized at lift-off
                trajectory = SwingTrajectory(
                    phase.leg, phase.liftoff_s, phase.touchdown_s, start, target,
                    max(start[2], target[2]) + cfg.step_height_m,
                )
            swings[phase.leg].append(trajectory)
            latest[phase.leg] = trajectory.end_m
            footholds.append(Foothold(phase.leg, trajectory.touchdown_s, trajectory.end_m))
        return swings, footholds

    def _warm_start_guess(self, time_s: float, data: QpData) -> QpGuess | None:
        """The last good solution shifted by the steps elapsed since, the tail repeating its last step."""
        if self._last_good is None:
            return None
        solved_s, result, cfg = self._last_good
        now = self._config
        if (cfg.horizon_steps, cfg.sample_time_s) != (now.horizon_steps, now.sample_time_s):
            return None
        n = now.horizon_steps
        shift = int(round((time_s - solved_s) / now.sample_time_s))
        if not 0 < shift < n or result.x.shape[0] != data.size[0]:
            return None
        return QpGuess(*shift_solution(result.x, result.y, result.z, n, shift))

    # -- reference --------------------------------------------------------------------------------------------------

    def _footing(self) -> PlannerConfig:
        """The configuration whose nominal footholds (and stance centre) the steps follow: walking backwards (the
        command of the last solve while walking) the front feet backward_front_foot_shift_m further back. Backwards
        the front foot that lifts next pushes the CoM across the diagonal in the four-feet phase before its lift-off;
        at the nominal offset it was 0.64 m ahead of the planned pelvis there, past its leg's reach, and unloaded
        (docs/tracking_history.md, "Walking backwards: the front feet out of reach")."""
        return self._backward_footing if self._walking_backward else self._config

    def _frame_rotation(self) -> np.ndarray:  # (2, 2) world_R_frame
        return self._rotation(self._frame.yaw_rad)

    @staticmethod
    def _rotation(yaw_rad: float) -> np.ndarray:  # (2, 2)
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        return np.array([[c, -s], [s, c]])

    def _com_height_state(self, time_s: float) -> tuple[float, float, float]:
        """CoM z = com height (transitioning) + mean support height of the four legs (blended during swings)."""
        height, rate, accel = self._height.state(time_s)
        for leg in LEG_KEYS:
            swing = self._swings[leg]
            ground = (float(self._footholds[leg][2]), 0.0, 0.0) if swing is None else swing.ground_height(time_s)
            height += ground[0] / 4.0
            rate += ground[1] / 4.0
            accel += ground[2] / 4.0
        return height, rate, accel

    def _reference(self, time_s: float) -> PlannerReference:
        state = self._trajectory.state(time_s)  # (3, 2)
        z = self._com_height_state(time_s)
        com = np.array([state[0, 0], state[0, 1], z[0]])
        rotation = self._frame_rotation()
        pelvis = com.copy()
        pelvis[:2] += rotation @ self._pelvis_from_com_body_m[:2]
        pelvis[2] += self._pelvis_from_com_body_m[2]
        velocity = self._walk_velocity(time_s)
        yaw_rate = 0.0
        if self._gait.walking and velocity is not None:
            yaw_rate = velocity[2] * (self._ramp.share(time_s) if velocity[0] < 0.0 else 1.0)
        half_yaw = 0.5 * self._frame.yaw_rad
        positions, velocities, accelerations, contact = {}, {}, {}, {}
        for leg in LEG_KEYS:
            swing = self._swings[leg]
            contact[leg] = swing is None
            if swing is None:
                positions[leg], velocities[leg], accelerations[leg] = self._footholds[leg], np.zeros(3), np.zeros(3)
            else:
                positions[leg], velocities[leg], accelerations[leg] = swing.state(time_s)
        stance_points = np.array([positions[leg] for leg in LEG_KEYS if contact[leg]])
        return PlannerReference(
            stamp_s=time_s,
            com_position_m=com,
            com_velocity_mps=np.array([state[1, 0], state[1, 1], z[1]]),
            com_acceleration_mps2=np.array([state[2, 0], state[2, 1], z[2]]),
            pelvis_position_m=pelvis,
            pelvis_orientation_xyzw=np.array([0.0, 0.0, math.sin(half_yaw), math.cos(half_yaw)]),
            pelvis_angular_velocity_radps=np.array([0.0, 0.0, yaw_rate]),
            foot_position_m=positions,
            foot_velocity_mps=velocities,
            foot_acceleration_mps2=accelerations,
            in_contact=contact,
            support_polygon_m=convex_hull_ccw(stance_points),
            plan=self._preview,
        )


def _airborne(swing: SwingTrajectory, after_s: float, until_s: float) -> bool:
    """Is the foot in the air at some time in (after_s, until_s]? Lift-off and touchdown instants count as air,
    so the ZMP is already inside the smaller polygon at lift-off and still inside it at touchdown."""
    return swing.liftoff_s <= until_s + 1e-9 and swing.touchdown_s > after_s + 1e-9


def _foot_xy(swings: list[SwingTrajectory], foothold_m: np.ndarray, time_s: float) -> np.ndarray:
    """Planned x, y of a foot at `time_s` given its swings in time order and its current foothold."""
    position = foothold_m
    for swing in swings:
        if time_s < swing.liftoff_s:
            break
        position = swing.position(time_s) if time_s < swing.touchdown_s else swing.end_m
    return np.asarray(position[:2])
