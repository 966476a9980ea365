"""Hierarchical whole-body velocity IK of CENTAURO (paper Sec. III-C, eq. (10), Table II), ROS-free.

Level 1: CoM tracking (w 1.0) + pelvis orientation (w 0.1). Level 2: the four legs (1.0), both hands (1.0) and
the upper-body posture (0.1), subject to J_1 dq_2 = J_1 dq_1*. Both levels: joint position limits as velocity
bounds over one control period, joint velocity limits, damping lambda |dq|^2. The wheels are not QP variables:
they keep the angle they had at reset (walking, not driving).

Floating base: the model integrates its own solution every tick (q_model <- integrate(q_model, dq * dt); the
joints are position-controlled by stiff PD, so the real robot takes the model's shape), and it is kept on the robot:
the controller runs its own base state (estimator.base_state: IMU orientation + leg odometry of the measured joints,
the estimator's code, at 200 Hz from this tick's /joint_states and /imu/data), and every tick moves the model a step
of alignment_gain * dt along the rigid planar motion (x, y, yaw) that maps its held stance points onto the feet the
base state has in stance. Model base, stance points, foot tilts and hold targets move together, so the IK sees no
new error from it; only the planner's references (world) move relative to the model, and the real robot is brought
onto the plan. What is not fed back, and why (each measured, test-1):
- the estimated base itself (model base = estimate every tick, or blended): the legs sag under the load (q_cmd -
  q_meas), a stance foot's task then pulls the commanded joints onto the sagged ones and the robot loses the
  torque that carried it (drifted 12 cm in 20 s, then fell); with roll and pitch from the IMU too, the stiff-leg
  rocking mode (~3 Hz) went unstable before the first step;
- the estimated base in the plane: its x moves with the body's pitch rocking, which the alignment then excites
  (fell at 5 s); the stance feet do not rock, so they are what the model is aligned with;
- a CoM correction from the measured CoM (shape error through the legs' compliance): the robot's tilt over the
  diagonal grew with it (time on fewer than three feet up from 20 % to 27-32 %).
What is fed back besides the stance feet: rates, as damping. The gyro's roll / pitch rate beyond what the last tick
commanded turns the pelvis task against it (`rocking_damping`), and the measured CoM velocity (base state: stance-leg
odometry + gyro through the nominal model) beyond what the last tick commanded moves the CoM task against it in x, y
(`sway_damping`). The body on the stiff position-controlled legs sways ~2 Hz, excited by every lift-off: the true
CoM ran +-1 cm around the model's, which put the true ZMP +-8 cm around the planned one, and at mid-swing the swing
leg's diagonal partner unloaded although the plan kept the ZMP 8.5 cm inside the triangle (test-1 reactive, 25 s:
3.8 % of the samples on fewer than three feet in three-feet phases; with sway_damping 0.5, 0.1 %). 1.0 fell at 4.7 s.
With `zmp_feedback_gain` (controller/zmp_feedback.py; off by default) the CoM task also moves along the measured
CoP's high-passed lead over the plan's ZMP (the CoP of the base state's eq. (9) forces): a stabilizer on the forces.
Each stance foot can count in that odometry by its eq. (9) load (`odometry_full_load_n`, estimator.base_state.
load_weights; config/shared.yaml, one value with the estimator's, 300 N): a lightly loaded foot's slide goes into
its anchor, not the base (test-3 reactive,
40 s, at 300 N: model gap 8.9 -> 3.7 cm, but test-3 / test-4 nominal fell: the planner's frame, the estimator's
odometry, then drifted unlike the model's; with the estimator's at 300 N too nothing new fell and every gap shrank,
test-3 to 5.0 / 5.5 cm, test-4 nominal 24.8 -> 9.4; docs/tracking_history.md, "stance feet by their load").
Without measurements (or alignment_gain = 0) the model runs open loop, as before. Ground truth is never used.

A leg task is the foot's contact point plus its tilt (the direction of the foot frame's z axis, latched with
the hold targets): the simulator's feet are spheres (locked wheels), so a foot that tilts rolls away from its point
even though the contact frame of the nominal model stays put. Position (3) + tilt (2) uses all five leg joints.
Stance feet hold the point where they touched down (the planner's foot position at the first stance tick, then
moved with the alignment); swing feet follow the planner. The knees are kept KNEE_MIN_BEND_RAD from straight.
With `front_landing_knee_rad` (0.45 rad) a front knee is kept that bent from lift-off until the base state
has its foot loaded again, and the landed foot is held where it landed: the front leg is past its reach before its
swing, and a knee held bent only in the air straightens to reach down (docs/tracking_history.md, "Front knees: what the
leg can do"). Alone it tips (test-1 reactive 30 s: on fewer than three loaded feet 3.2 % instead of 1.3 %: the bent leg
lands 0.12-0.145 s late, the body then pitches onto the front pair), so with `front_swing_lowering_m` (0.05 m,
rate-limited over `front_swing_lowering_ramp_s`, 1.5 s) the CoM target is that far below the planner's while a front
foot is in its planned swing or down but not loaded yet: near the edge of the leg's reach a few cm of hip height
decide between a bent knee and none (nominal leg, foothold 0.62 m ahead of the pelvis: out of reach at 0.792 m,
0.42 rad 2 cm lower); the bent front feet land on time and nothing tips (test-1/2 reactive 76 s: 0.0 % on fewer
than three loaded feet, model gap 4.5 cm; docs/tracking_history.md, "Front knees: the CoM lowered for the front
swings" and "bent front landings as the default").
With `early_landing_height_m` (off by default) a foot the base state has loaded again late in its planned swing
(after it lifted; the swing foot coming down within that height of its lift-off height) is held there in the plane
from then on, its height following the swing down to the foothold's: dragged on along the rest of its swing, the
model's foot left the real one, which stuck (the nominal robot tipped over the rf-lh diagonal, lf down 0.125 s early
and dragged 2.3 cm: a strain held through the stance, docs/tracking_history.md, "Feet that stick, at 2 and 3 ms").
Earlier in the swing, or on a step's riser, a loaded foot is a scuff and swings on. At MuJoCo's default friction it
does not pay (the model gap is the feet's shared creep; without the drag the nominal robot's first steps tip
further); with the short friction time constant it kept both marginal rows from falling (config/).
Without a reference, or with one older than `reference_timeout_s`, the controller holds: CoM, pelvis orientation
and feet keep the model's values of the moment the hold began (the arms still go to their commanded target).
A foot the hold latched in its planned swing is in the air, not a stance foot: once tracking resumes it follows
the plan, and lands at the planner's foothold if the reference has it down by then. Kept as a stance point, it stood
in the air until its next swing: the planner died while rh swung, the restarted planner's first references reached
the controller 0.3 s after its join, when that plan had landed rh, and rh was commanded 3.7-4.2 cm up from 11.1 s
to 17 s, the robot on two feet whenever another foot swung (graph run, 2026-12-18; docs/faults_history.md).
A controller that missed more than `reference_timeout_s` of ticks (paused, starved of CPU: the simulator held its
last command meanwhile), or was restarted in a running graph, holds too, until a reference made after its return:
the plan ran on while the robot stood (a restarted controller found a plan at rest with its CoM 10 cm ahead of the
measured one, recorded), and the planner re-plans from the measured stance once it hears the controller again
(planner/rejoin.py); a restarted controller joins the planner's frame on that re-plan, and so does one back from
missed ticks, its model put where the base state has the robot: held mid-swing, the robot tips over the diagonal
of its stance feet (5-7 deg, the swing foot down, the one diagonally opposite it up) while the model stays level,
and the controller held the swing foot 7 cm up as a stance foot the re-plan had put on the ground (headless,
docs/faults_history.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from centauro_payload_walk.controller.arm_target import ArmTarget
from centauro_payload_walk.controller.config import ControllerConfig
from centauro_payload_walk.controller.kinematics import Kinematics
from centauro_payload_walk.controller.qp import StackedLevel, level_solver
from centauro_payload_walk.controller.reference import ControllerReference
from centauro_payload_walk.controller.tasks import (
    ComTask,
    FrameAxisTask,
    FrameOrientationTask,
    FramePositionTask,
    PostureTask,
    RelativePoseTask,
    Task,
)
from centauro_payload_walk.controller.zmp_feedback import ZmpFeedback
from centauro_payload_walk.errors import ConfigError, InputError
from centauro_payload_walk.estimator.base_state import (
    BaseState,
    BaseStateEstimator,
    ContactThresholds,
    frame_shift_xy,
    xyzw_from_rotation,
)
from centauro_payload_walk.estimator.com_estimator import contact_thresholds as estimator_thresholds
from centauro_payload_walk.estimator.config import default_config as estimator_default_config
from centauro_payload_walk.geometry2d import planar_registration
from centauro_payload_walk.qp_solver import QpResult
from centauro_payload_walk.robot_model import (
    ARM_JOINTS,
    BASE_FRAME,
    CONTACT_FRAMES,
    FRONT_LEGS,
    HAND_FRAMES,
    IMU_FRAME,
    LEG_KEYS,
    UPPER_BODY_JOINTS,
    WHEEL_JOINTS,
    RobotModel,
    leg_joints,
)
from centauro_payload_walk.sensor_samples import ImuSample, JointCommand, JointStateSample

ARM_TARGET_JOINTS = ("torso_yaw", *ARM_JOINTS)  # what ~/arm_reference may set (the hands' kinematic chains)
_ACTIVE_TOLERANCE = 1e-7  # rad/s: a variable this close to a bound counts as an active limit
KNEE_MIN_BEND_RAD = 0.1  # the IK keeps every knee at least this far from straight
# A foot that touches down with its measured knee bent less than this lands straight. Why 0.4 rad, from the nominal
# leg's geometry (hip pitch - knee - ankle pitch; the hip-ankle distance r is 0.500 m at knee 0): the leg can still
# lengthen by r(0) - r(k) = 0.1 / 0.5 / 1.0 / 1.5 cm from a bend of 0.1 / 0.3 / 0.4 / 0.5 rad (standing, front knee
# 1.30 rad: 9.7 cm), and dr/dk, the leg length a knee error or torque moves, is 0.012 / 0.036 / 0.048 / 0.059 m/rad
# (90 deg: 0.166). Below 0.4 rad a landing leg has lost 90 % of its standing extension reserve (less than the 1.4-2.1
# cm the front feet arrive high at the planned touchdown, docs/tracking_history.md) and 92 % of its compliance along the
# leg, (dr/dk)^2: it can neither reach down, push nor absorb. The IK's own bound (0.1 rad) counted only knees past it.
STRAIGHT_KNEE_RAD = 0.4
# A foot in its planned swing counts as lifted once the base state has had it unloaded this long in a row: right after
# a lift-off the foot drags and touches again for 5-25 ms, 20-135 ms into the swing, unloaded 20-75 ms before (test-1
# reactive 30 s with front_landing_knee_rad 0.4, true contacts, 2026-12-17); counted as the landing, such a touch
# hid the real one (and a front knee still unbending from stance read 0.19 rad)
LIFTED_AFTER_S = 0.1
# A foot latched mid-swing by a hold lands by the plan on the return only onto a foothold within this (horizontal)
# of where it hangs; the frame join's 8 cm tolerance, taken over as the guard was built (docs/faults_history.md)
HELD_FOOT_LANDING_RADIUS_M = 0.08
SHORTENED_TOUCHDOWN_M = 0.005  # a front foot held this far or more from the planner's foothold counts as shortened


def rate_limited(value: float, goal: float, rate_per_s: float, dt_s: float) -> tuple[float, float]:
    """`value` moved towards `goal` by at most rate_per_s * dt_s; returns (new value, its rate of change [1/s])."""
    step = min(max(goal - value, -rate_per_s * dt_s), rate_per_s * dt_s)
    return value + step, step / dt_s


def servo_setpoint_rad(position_rad: np.ndarray, velocity_radps: np.ndarray, effort_nm: np.ndarray,
                       kp_nm_per_rad: np.ndarray, kd_nms_per_rad: np.ndarray) -> np.ndarray:
    """The setpoint a position servo drives its joint to, from the joint's measured position, velocity and torque
    (all (n,)): tau = kp (q_set - q) - kd dq, so q_set = q + (tau + kd dq) / kp. For a held command (q_ref, dq_ref)
    that is q_ref + kd / kp dq_ref (sim_bridge's actuators): a restarted controller commanding it at rest drives the
    joints where its predecessor's last command did. Raises InputError on non-finite or misshaped input."""
    arrays = [np.asarray(a, dtype=float) for a in (position_rad, velocity_radps, effort_nm, kp_nm_per_rad,
                                                   kd_nms_per_rad)]
    if any(a.shape != arrays[0].shape for a in arrays) or not all(np.isfinite(a).all() for a in arrays):
        raise InputError("the servo setpoint needs finite positions, velocities, torques and gains of one shape")
    position, velocity, effort, kp, kd = arrays
    return position + (effort + kd * velocity) / kp


@dataclass(frozen=True)
class TouchdownKnees:
    """The measured knee bends [rad] of one leg pair's touchdowns (planned instants) so far."""

    touchdowns: int
    straight: int  # bent less than STRAIGHT_KNEE_RAD
    min_rad: float  # nan before the first
    p10_rad: float
    median_rad: float

    @staticmethod
    def of(bends_rad: Sequence[float]) -> TouchdownKnees:
        if not bends_rad:
            return TouchdownKnees(0, 0, math.nan, math.nan, math.nan)
        bends = np.asarray(bends_rad, dtype=float)
        return TouchdownKnees(len(bends), int(np.count_nonzero(bends < STRAIGHT_KNEE_RAD)), float(bends.min()),
                              float(np.percentile(bends, 10.0)), float(np.median(bends)))


@dataclass(frozen=True)
class ControllerStats:
    """The last cycle, for /diagnostics."""

    stamp_s: float
    cycle_time_s: float  # kinematics + both QPs + integration
    tracking: bool  # False while holding (no or stale reference)
    level1_status: str
    level2_status: str
    level1_iterations: int
    level2_iterations: int
    active_position_limits: int  # joints whose velocity bound comes from a position limit and is reached
    active_velocity_limits: int  # joints at their velocity limit
    com_error_m: float  # |c_ref - c| of the model before the step
    hierarchy_residual: float  # max |J_1 dq_2 - J_1 dq_1*|
    alignment_offset_m: float  # |where the stance feet are - where the model has them| (x, y) before the step
    alignment_yaw_rad: float  # ... and the yaw between the two
    base_state_rejections: int  # ticks whose joints / IMU the base state refused (the model then stays as it is)
    touchdowns: int  # planned touchdowns seen with measured joints, since construction
    straight_touchdowns: int  # ... of which the measured knee was bent less than STRAIGHT_KNEE_RAD
    min_touchdown_knee_bend_rad: float  # smallest measured knee bend at a touchdown (inf before the first)
    front_knees: TouchdownKnees  # the front legs' touchdowns (lf, rf)
    hind_knees: TouchdownKnees  # the hind legs' touchdowns (lh, rh)
    # The measured knee bends when the base state first has a foot loaded again after it lifted in its planned swing
    # (a late foot lands after the planned instant, and a knee held bent until then can straighten to reach down:
    # measured, docs/tracking_history.md, "Front knees: bent at the planned instant is not bent at the landing")
    front_landing_knees: TouchdownKnees
    hind_landing_knees: TouchdownKnees
    touchdowns_shortened: int  # front feet held where they landed short of the foothold (front_landing_knee_rad)
    last_shortening_m: float  # ... the last one's distance from the foothold in the plane
    early_landings_held: int  # feet loaded again late in their planned swing and held there (early_landing_height_m)
    last_early_landing_m: float  # ... the last one's distance from the planner's foothold in the plane


def touchdown_knee_values(stats: ControllerStats) -> dict[str, float]:
    """The touchdown knee bends as /diagnostics key/values (the analyzer reads them back): per leg pair the count,
    how many landed straight, and min / p10 / median [rad] once there is one."""
    values: dict[str, float] = {}
    for pair, knees, landing in (("front", stats.front_knees, stats.front_landing_knees),
                                 ("hind", stats.hind_knees, stats.hind_landing_knees)):
        for event, bends in (("touchdown", knees), ("landing", landing)):
            values[f"{pair}_{event}s"] = bends.touchdowns
            values[f"{pair}_straight_knee_{event}s"] = bends.straight
            if bends.touchdowns:
                values.update({f"{pair}_{event}_knee_{name}_rad": value for name, value in
                               (("min", bends.min_rad), ("p10", bends.p10_rad), ("median", bends.median_rad))})
    return values


@dataclass(frozen=True)
class HierarchySolution:
    """One tick's two levels: QP results and velocities over nv (wheels zero)."""

    level1: QpResult
    level2: QpResult
    dq1: np.ndarray = field(repr=False)  # (nv,) dq_1*
    dq2: np.ndarray = field(repr=False)  # (nv,) dq_2, the velocity that is integrated and commanded
    j1: np.ndarray = field(repr=False)  # (6, nv) level-1 Jacobian [CoM; pelvis angular velocity]
    com_error_m: float  # |c_ref - c| of the model before the step
    active_position_limits: int
    active_velocity_limits: int


class WholeBodyController:
    """Call `step` once per control period with the latest planner reference; it returns the joint command."""

    def __init__(
        self, config: ControllerConfig, robot: RobotModel, contact_thresholds: ContactThresholds | None = None
    ) -> None:
        """`contact_thresholds`: the base state's stance detection; None = the estimator's defaults."""
        self._robot = robot
        self._config = self._checked_config(config)
        thresholds = contact_thresholds or estimator_thresholds(estimator_default_config())
        self._base_state = BaseStateEstimator(self._odometry_thresholds(thresholds), robot)
        self._measured: BaseState | None = None
        self._base_state_rejections = 0
        self._last_base_state_error = ""
        self._touchdown_bends_rad: dict[bool, list[float]] = {True: [], False: []}  # front? -> bends
        self._touchdown_knees = {front: TouchdownKnees.of([]) for front in (True, False)}
        self._landing_bends_rad: dict[bool, list[float]] = {True: [], False: []}
        self._landing_knees = {front: TouchdownKnees.of([]) for front in (True, False)}
        self._lifted: set[str] = set()  # legs the base state had off the ground in their planned swing
        self._landed: set[str] = set()  # legs whose landing of this swing is counted (a foot may bounce)
        self._touchdowns_shortened = 0
        self._last_shortening_m = 0.0
        self._foothold_m: dict[str, np.ndarray] = {}  # the planner's foothold of a front foot not loaded yet
        self._early_landings_held = 0
        self._last_early_landing_m = 0.0
        self._swing_start_z_m: dict[str, float] = {}  # the planner's swing foot height at its planned lift-off
        self._landing_window: set[str] = set()  # legs in their planned swing's last part (early_landing_height_m)
        self._landed_in_swing_m: dict[str, np.ndarray] = {}  # feet loaded again there: their target, held in x, y
        self._unloaded_ticks = dict.fromkeys(LEG_KEYS, 0)  # base state: ticks in a row a foot is unloaded in its swing
        self._com_lowered_m = 0.0  # the CoM target below the planner's (front_swing_lowering_m, ramped)
        self._zmp_feedback = self._new_zmp_feedback()
        self._zmp_correction_mps = np.zeros(3)  # this tick's ZMP feedback on the CoM task's velocity (offset, rate)
        self._knee_names = {leg: leg_joints(leg)[2] for leg in LEG_KEYS}
        self._kin = Kinematics(robot)
        self._reference_kin = Kinematics(robot, with_com=False)  # FK of the arm target, for the hand references
        wheels = {robot.joint_index(name) for name in WHEEL_JOINTS}
        joints = [i for i in range(robot.n_joints) if i not in wheels]
        self._joint_indices = np.array(joints)  # actuated joints that are QP variables
        self._columns = np.concatenate([np.arange(6), 6 + self._joint_indices])  # QP variables within nv
        limited = robot.has_position_limits[self._joint_indices]
        self._q_lower = np.where(limited, robot.joint_lower_rad[self._joint_indices], -np.inf)
        self._q_upper = np.where(limited, robot.joint_upper_rad[self._joint_indices], np.inf)
        self._knee_columns: dict[str, tuple[int, bool]] = {}  # leg -> (QP column, bends to negative angles)
        for leg in LEG_KEYS:  # a knee stays bent to its side: through straight it would buckle the other way
            column = int(np.flatnonzero(self._joint_indices == robot.joint_index(leg_joints(leg)[2]))[0])
            negative = bool(robot.q_standing[7 + self._joint_indices[column]] < 0.0)
            self._knee_columns[leg] = (column, negative)
            if negative:
                self._q_upper[column] = min(self._q_upper[column], -KNEE_MIN_BEND_RAD)
            else:
                self._q_lower[column] = max(self._q_lower[column], KNEE_MIN_BEND_RAD)
        self._v_max = robot.joint_velocity_limit[self._joint_indices]
        self._lower_bound = np.concatenate([np.full(6, -np.inf), np.zeros(len(joints))])  # QP bounds (n,)
        self._upper_bound = np.concatenate([np.full(6, np.inf), np.zeros(len(joints))])

        base = robot.frame_id(BASE_FRAME)
        self._imu_frame = robot.frame_id(IMU_FRAME)
        self._com_task = ComTask()
        self._pelvis_task = FrameOrientationTask("pelvis_orientation", base)
        self._foot_tasks = {
            leg: FramePositionTask(f"foot_{leg}", robot.frame_id(CONTACT_FRAMES[leg])) for leg in LEG_KEYS
        }
        self._tilt_tasks = {
            leg: FrameAxisTask(f"foot_tilt_{leg}", robot.frame_id(CONTACT_FRAMES[leg])) for leg in LEG_KEYS
        }
        self._hand_tasks = {
            side: RelativePoseTask(f"hand_{side}", robot.frame_id(frame), base) for side, frame in HAND_FRAMES.items()
        }
        self._arm_indices = np.array([robot.joint_index(name) for name in ARM_TARGET_JOINTS])
        self._posture_indices = np.array([robot.joint_index(name) for name in UPPER_BODY_JOINTS])
        self._posture_task = PostureTask("upper_body", tuple(int(i) for i in self._posture_indices), robot.nv)

        self._tracking = False
        self._stance_point_m: dict[str, np.ndarray | None] = {}  # latched stance target; None while swinging
        # feet in their planned swing when a hold latched them where they were, in the air: not stance points
        self._held_mid_swing: set[str] = set()
        self._frame_joins = 0
        self._last_frame_shift_m = 0.0
        n = len(self._columns)
        self._level1 = level_solver(n, 0)
        self._level2 = level_solver(n, self._com_task.size + self._pelvis_task.size)
        # the tasks' rows of each level, allocated once; level 2 in this order (legs: points, then tilts)
        self._level2_tasks: list[tuple[Task, str]] = [
            *((task, "legs") for task in [*self._foot_tasks.values(), *self._tilt_tasks.values()]),
            *((task, "arms") for task in self._hand_tasks.values()), (self._posture_task, "upper_body")]
        self._level1_stack = StackedLevel([self._com_task.size, self._pelvis_task.size], robot.nv, self._columns)
        self._level2_stack = StackedLevel([task.size for task, _ in self._level2_tasks], robot.nv, self._columns)
        self.reset()

    @property
    def config(self) -> ControllerConfig:
        return self._config

    @property
    def stats(self) -> ControllerStats:
        return self._stats

    @property
    def last_solution(self) -> HierarchySolution | None:
        return self._last_solution

    @property
    def measured_base_state(self) -> BaseState | None:
        """The base state of the last step's measurements (None without them)."""
        return self._measured

    @property
    def last_base_state_error(self) -> str:
        return self._last_base_state_error

    @property
    def stance_foot_errors_m(self) -> dict[str, np.ndarray]:
        """leg -> (3,) world: stance point - the model's foot, for each foot held as a stance point. Non-zero beyond
        the IK's lag only when the model cannot hold the foot: a plan that takes the pelvis beyond a stance foot's
        reach straightens that knee to its bound and the CoM task (level 1) pulls the foot along, which the real leg,
        its foot on the ground, turns into a roll of the body (the soak's second turn, bench/profile_contacts.py)."""
        return {leg: point - task.position_m(self._kin) for leg, task in self._foot_tasks.items()
                if (point := self._stance_point_m[leg]) is not None}

    @property
    def model_configuration(self) -> np.ndarray:
        """(nq,) the controller's integrated model state."""
        return self._q.copy()

    @property
    def model_placed(self) -> bool:
        """Whether the model's base is where the robot is. Restarted in a running graph, the model's base stands at
        the standing pose until the first frame join puts it where the base state has the robot (`_join_frame`):
        its pose meanwhile is no estimate of anything (0.45-0.62 m off the robot in the judged gap, 2026-12-18), so
        the node does not publish it, and a planner joining without an estimate waits for one rather than plan from
        that pose (planner/rejoin.py)."""
        return self._model_placed

    @property
    def qp_sizes(self) -> dict[str, int]:
        return {
            "variables": len(self._columns),
            "level1_task_rows": self._com_task.size + self._pelvis_task.size,
            "level2_task_rows": 6 * len(self._foot_tasks) + 6 * len(self._hand_tasks) + self._posture_task.size,
            "level2_equalities": self._level2.n_equalities,
            "bounds_per_level": len(self._columns),
        }

    def orientation_discrepancy_rad(self, imu: ImuSample) -> float:
        """Angle between the measured IMU orientation and the model's: how far the robot is from the model."""
        x, y, z, w = imu.orientation_xyzw
        measured = pin.Quaternion(w, x, y, z).toRotationMatrix()
        model = self._kin.placement(self._imu_frame).rotation
        return float(np.linalg.norm(pin.log3(model.T @ measured)))

    def set_config(self, config: ControllerConfig) -> None:
        self._config = self._checked_config(config)
        self._zmp_feedback = self._new_zmp_feedback()
        thresholds = self._odometry_thresholds(self._base_state.thresholds)
        if thresholds != self._base_state.thresholds:
            self._base_state.set_thresholds(thresholds)

    def _new_zmp_feedback(self) -> ZmpFeedback:
        cfg = self._config
        return ZmpFeedback(cfg.zmp_feedback_gain, cfg.zmp_feedback_highpass_s, cfg.control_period_s)

    def _odometry_thresholds(self, thresholds: ContactThresholds) -> ContactThresholds:
        """The base state's settings with this controller's leg-odometry parameters."""
        return replace(thresholds, odometry_full_load_n=self._config.odometry_full_load_n)

    def reset(self, joint_positions: np.ndarray | None = None, in_running_graph: bool = False,
              joint_velocities_radps: np.ndarray | None = None, joint_efforts_nm: np.ndarray | None = None) -> None:
        """Model back to the standing base pose with `joint_positions` (39,), or the standing joints if None.
        `in_running_graph`: (re)started mid-walk, the first frame join also puts the model where the base state has
        the robot (see `_join_frame`); at the start of a run the robot stands as the model does. Restarted mid-walk
        with the measured velocities and torques (39,) too, the model's joints start at the setpoint the position
        servos hold (`servo_setpoint_rad`), not at the measured joints: under the load these sag below it (ankles,
        arms 0.03-0.06 rad with 2 x 10 kg), a model seeded from them commanded that sag once more, and the
        robot walked on bent that much more: headless, 3 of 36 restarts over a gait cycle fell 5.0-5.5 s after the
        return; seeded from the setpoint none of the 36 (docs/faults_history.md)."""
        q = self._robot.q_standing.copy()
        if joint_positions is not None:
            joints = np.asarray(joint_positions, dtype=float)
            if joints.shape != (self._robot.n_joints,) or not np.isfinite(joints).all():
                raise InputError(f"joint_positions must be a finite ({self._robot.n_joints},) vector")
            if in_running_graph and joint_velocities_radps is not None and joint_efforts_nm is not None:
                kp, kd = self._config.servo_gains(self._robot.joint_names)
                joints = servo_setpoint_rad(joints, joint_velocities_radps, joint_efforts_nm, kp, kd)
            q[7:] = joints
            active = 7 + self._joint_indices
            q[active] = np.clip(q[active], self._q_lower, self._q_upper)
        self._q = q
        self._kin.update(q)
        self._arm_target = ArmTarget(
            ARM_TARGET_JOINTS,
            self._robot.joint_lower_rad[self._arm_indices],
            self._robot.joint_upper_rad[self._arm_indices],
            q[7 + self._arm_indices],
        )
        self._head_rad = q[7 + self._posture_indices[len(ARM_TARGET_JOINTS) :]].copy()
        self._lifted, self._landed = set(), set()
        self._unloaded_ticks = dict.fromkeys(LEG_KEYS, 0)
        self._foothold_m = {}
        self._com_lowered_m = 0.0
        self._held_mid_swing = set()
        self._enter_hold()
        self._level1.reset()
        self._level2.reset()
        self._base_state.reset()
        self._measured = None
        self._last_step_s: float | None = None
        self._returned_s = -np.inf  # a gap in the ticks ended here: references made before are not tracked
        self._joined = False  # the base state and model are in the planner's frame (see `_join_frame`)
        self._model_from_base_state = in_running_graph
        self._model_placed = not in_running_graph  # restarted mid-walk, the model stands at the origin until joined
        self._alignment = (0.0, 0.0)
        self._stats = ControllerStats(0.0, 0.0, False, "not run", "not run", 0, 0, 0, 0, 0.0, 0.0, 0.0, 0.0,
                                      self._base_state_rejections, *self._touchdown_totals(),
                                      self._touchdown_knees[True], self._touchdown_knees[False],
                                      self._landing_knees[True], self._landing_knees[False],
                                      self._touchdowns_shortened, self._last_shortening_m,
                                      self._early_landings_held, self._last_early_landing_m)
        self._last_solution: HierarchySolution | None = None

    def set_arm_target(self, names: Sequence[str], positions_rad: Sequence[float] | np.ndarray) -> None:
        """Goal pose of (a subset of) torso_yaw + arm joints; raises InputError (nothing changes) if invalid."""
        self._arm_target.set_goal(names, positions_rad)

    def step(
        self,
        time_s: float,
        reference: ControllerReference | None,
        joints: JointStateSample | None = None,
        imu: ImuSample | None = None,
    ) -> JointCommand:
        """One control period: the command (all 39 joints) for the tick at `time_s` [s, sim time].

        `joints` and `imu` are this tick's measurements; with them the model is aligned with where the robot's
        stance feet are (see the module docstring). Without them, or if the base state refuses them (counted in
        the stats), the model runs on as it is.
        """
        start = time.perf_counter()
        if not np.isfinite(time_s):
            raise InputError("time_s is NaN or inf")
        cfg = self._config
        current = reference is not None and abs(time_s - reference.stamp_s) <= cfg.reference_timeout_s
        self._measured = self._measure(joints, imu)
        gap = self._last_step_s is not None and time_s - self._last_step_s > cfg.reference_timeout_s + 1e-9
        if gap or (self._last_step_s is None and self._model_from_base_state):
            self._returned_s = time_s  # back from missed ticks, or (re)started in a running graph
        if gap:  # the robot held the last command meanwhile and may have tipped: join again, as a restarted one
            self._joined, self._model_from_base_state = False, True
        self._last_step_s = time_s
        tracking = reference is not None and current and reference.stamp_s > self._returned_s + 1e-9
        if reference is not None and tracking and not self._joined and self._measured is not None:
            joined = self._join_frame(reference, self._measured)
            tracking = joined is not None  # a reference of a frame not joined yet would drag the robot: hold
            self._measured = joined or self._measured
        if reference is not None and tracking:
            if not self._tracking:  # back from a hold: a foot it latched mid-swing lands (or swings on) by the plan
                for leg in self._held_mid_swing:
                    point = self._stance_point_m[leg]
                    # only onto a foothold below where it hangs: one farther is a plan that walked on while this
                    # foot was held (a dead controller's), and dragging the foot there took the model 18 cm off the
                    # robot (headless replay); it stays latched until the next plan swings it
                    if (not reference.in_contact[leg] or point is None or np.linalg.norm(
                            reference.foot_position_m[leg][:2] - point[:2]) <= HELD_FOOT_LANDING_RADIUS_M):
                        self._stance_point_m[leg] = None
                self._held_mid_swing = set()
            touched_down = self._set_reference_targets(reference)
            if joints is not None and self._measured is not None:
                self._count_touchdowns(touched_down, joints)
                self._count_landings(reference.in_contact, self._measured, joints)
            self._zmp_correction_mps = self._zmp_feedback_mps(reference)
        elif self._tracking:
            self._held_mid_swing = {leg for leg, point in self._stance_point_m.items() if point is None}
            self._enter_hold()
        self._tracking = tracking
        self._alignment = self._align(self._measured) if self._measured is not None else (0.0, 0.0)
        self._arm_target.advance(cfg.control_period_s, cfg.arm_velocity_cap_radps)
        self._set_upper_body_targets()

        solution = self._solve()
        self._last_solution = solution
        self._q = pin.integrate(self._robot.model, self._q, solution.dq2 * cfg.control_period_s)
        active = 7 + self._joint_indices
        self._q[active] = self._q[active].clip(self._q_lower, self._q_upper)  # round-off only
        self._kin.update(self._q)
        touchdowns, straight_touchdowns, min_touchdown_knee_bend_rad = self._touchdown_totals()
        self._stats = ControllerStats(
            stamp_s=float(time_s),
            cycle_time_s=time.perf_counter() - start,
            tracking=tracking,
            level1_status=solution.level1.status,
            level2_status=solution.level2.status,
            level1_iterations=solution.level1.iterations,
            level2_iterations=solution.level2.iterations,
            active_position_limits=solution.active_position_limits,
            active_velocity_limits=solution.active_velocity_limits,
            com_error_m=solution.com_error_m,
            hierarchy_residual=float(np.abs(solution.j1 @ (solution.dq2 - solution.dq1)).max()),
            alignment_offset_m=self._alignment[0],
            alignment_yaw_rad=self._alignment[1],
            base_state_rejections=self._base_state_rejections,
            touchdowns=touchdowns,
            straight_touchdowns=straight_touchdowns,
            min_touchdown_knee_bend_rad=min_touchdown_knee_bend_rad,
            front_knees=self._touchdown_knees[True],
            hind_knees=self._touchdown_knees[False],
            front_landing_knees=self._landing_knees[True],
            hind_landing_knees=self._landing_knees[False],
            touchdowns_shortened=self._touchdowns_shortened,
            last_shortening_m=self._last_shortening_m,
            early_landings_held=self._early_landings_held,
            last_early_landing_m=self._last_early_landing_m,
        )
        return JointCommand(
            stamp_s=float(time_s),
            names=self._robot.joint_names,
            position_rad=self._q[7:].copy(),
            velocity_radps=solution.dq2[6:].copy(),
        )

    def _solve(self) -> HierarchySolution:
        """Level 1, then level 2 under J_1 dq_2 = J_1 dq_1*; a failed level falls back to the one above (or 0)."""
        cfg = self._config
        kin = self._kin
        level1, level2 = self._level1_stack, self._level2_stack
        j1 = np.empty((6, self._robot.nv))  # (6, nv) [CoM; pelvis angular velocity], kept in the solution
        com_error = self._com_task.error(kin)
        com_velocity = self._com_task.velocity(com_error, cfg.gain_com)
        sway = self._sway_mps()
        if sway is not None:
            com_velocity = com_velocity - cfg.sway_damping * sway
        com_velocity = com_velocity + self._zmp_correction_mps
        pelvis_velocity = self._pelvis_task.velocity(self._pelvis_task.error(kin), cfg.gain_pelvis_orientation)
        rocking = self._rocking_radps()
        if rocking is not None:
            pelvis_velocity = pelvis_velocity - cfg.rocking_damping * rocking
        for i, (task, velocity, weight) in enumerate(((self._com_task, com_velocity, cfg.weight_com),
                                                      (self._pelvis_task, pelvis_velocity,
                                                       cfg.weight_pelvis_orientation))):
            rows = j1[3 * i:3 * i + 3]
            task.jacobian_into(kin, rows)
            level1.jacobian_rows(i)[...] = rows
            level1.weigh(i, weight, velocity)
        gains = {"legs": (cfg.weight_legs, cfg.gain_legs), "arms": (cfg.weight_arms, cfg.gain_arms),
                 "upper_body": (cfg.weight_upper_body, cfg.gain_upper_body)}
        for i, (task, group) in enumerate(self._level2_tasks):
            weight, gain = gains[group]
            task.jacobian_into(kin, level2.jacobian_rows(i))
            level2.weigh(i, weight, task.velocity(task.error(kin), gain))

        lower, upper, from_position_low, from_position_high = self._velocity_bounds()
        first = self._level1.solve(level1.problem(cfg.damping, lower, upper))
        dq1 = (first.x if first.solved else np.zeros_like(lower)).clip(lower, upper)
        j1_qp = j1[:, self._columns]
        second = self._level2.solve(level2.problem(cfg.damping, lower, upper, j1_qp, j1_qp @ dq1))
        dq2 = second.x.clip(lower, upper) if second.solved else dq1

        joint_dq = dq2[6:]
        at_low = joint_dq <= lower[6:] + _ACTIVE_TOLERANCE
        at_high = joint_dq >= upper[6:] - _ACTIVE_TOLERANCE
        count = np.count_nonzero
        dq1_full, dq2_full = np.zeros(self._robot.nv), np.zeros(self._robot.nv)  # wheels stay at zero
        dq1_full[self._columns] = dq1
        dq2_full[self._columns] = dq2
        return HierarchySolution(
            level1=first,
            level2=second,
            dq1=dq1_full,
            dq2=dq2_full,
            j1=j1,
            com_error_m=float(np.linalg.norm(com_error)),
            active_position_limits=int(count(at_low & from_position_low) + count(at_high & from_position_high)),
            active_velocity_limits=int(count(at_low & ~from_position_low) + count(at_high & ~from_position_high)),
        )

    def _zmp_feedback_mps(self, reference: ControllerReference) -> np.ndarray:
        """(3,) world: the ZMP feedback's CoM velocity for this tick (zero when off or without a base state)."""
        measured = self._measured
        if measured is None or self._config.zmp_feedback_gain == 0.0:
            return np.zeros(3)
        offset_m, rate_mps = self._zmp_feedback.step(reference.stamp_s, reference.com_position_m,
                                                     reference.com_velocity_mps, measured.anchor_m,
                                                     measured.contact_force_n, measured.in_stance)
        # the CoM task tracks the reference moved by the offset: v_ref + rate + K (c_ref + offset - c)
        return rate_mps + self._config.gain_com * offset_m

    def _rocking_radps(self) -> np.ndarray | None:
        """(3,) world: the measured pelvis roll and pitch rate (gyro) beyond what the last tick commanded; yaw 0."""
        measured, last = self._measured, self._last_solution
        if measured is None or last is None or self._config.rocking_damping == 0.0:
            return None
        rocking = measured.world_R_pelvis @ measured.angular_velocity_radps - last.j1[3:] @ last.dq2
        rocking[2] = 0.0
        return rocking

    def _sway_mps(self) -> np.ndarray | None:
        """(3,) world: the measured horizontal CoM velocity (base state) beyond what the last tick commanded; z 0."""
        measured, last = self._measured, self._last_solution
        if measured is None or last is None or self._config.sway_damping == 0.0:
            return None
        sway = measured.com_velocity_mps - last.j1[:3] @ last.dq2
        sway[2] = 0.0
        return sway

    def _checked_config(self, config: ControllerConfig) -> ControllerConfig:
        if not isinstance(config, ControllerConfig):
            raise ConfigError("config", f"expected a ControllerConfig, got {type(config).__name__}")
        return config

    def _velocity_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """QP bounds (n,) (free-flyer unbounded) and, per joint, whether a position limit set the lower/upper bound."""
        cfg = self._config
        v_max = cfg.velocity_limit_scale * self._v_max
        q = self._q[7 + self._joint_indices]
        q_lower, q_upper = self._q_lower, self._q_upper
        bend = cfg.front_landing_knee_rad
        bent = [leg for leg in FRONT_LEGS if self._tracking and bend > 0.0 and
                (self._stance_point_m[leg] is None or leg in self._foothold_m)]  # swinging, or down but not loaded
        if bent:
            q_lower, q_upper = q_lower.copy(), q_upper.copy()
            for leg in bent:
                column, negative = self._knee_columns[leg]
                if negative:
                    q_upper[column] = min(q_upper[column], -bend)
                else:
                    q_lower[column] = max(q_lower[column], bend)
        from_lower = (q_lower - q) / cfg.control_period_s
        from_upper = (q_upper - q) / cfg.control_period_s
        # clipping to +-v_max keeps lower <= upper even if a joint starts outside its range: it is pulled back in
        # (into arrays allocated once: the free-flyer's entries stay -inf / inf; read within the tick only)
        lower, upper = self._lower_bound, self._upper_bound
        from_lower.clip(-v_max, v_max, out=lower[6:])
        from_upper.clip(-v_max, v_max, out=upper[6:])
        return lower, upper, from_lower > -v_max, from_upper < v_max

    def _enter_hold(self) -> None:
        """Targets = the model now: CoM, pelvis orientation, every foot (point and tilt) latched where it is."""
        self._tracking = False
        self._foothold_m = {}
        self._swing_start_z_m, self._landing_window, self._landed_in_swing_m = {}, set(), {}  # every foot latched
        kin = self._kin
        self._hold_com_m = kin.com_m.copy()
        self._hold_rotation = kin.placement(self._robot.frame_id(BASE_FRAME)).rotation.copy()
        self._com_task.set_target(self._hold_com_m, np.zeros(3))
        self._pelvis_task.set_target(self._hold_rotation, np.zeros(3))
        self._zmp_feedback.reset()
        self._zmp_correction_mps = np.zeros(3)
        self._tilt_m = {}
        for leg, task in self._foot_tasks.items():
            point = task.position_m(kin)
            self._stance_point_m[leg] = point
            task.set_target(point, np.zeros(3))
            self._tilt_m[leg] = self._tilt_tasks[leg].direction(kin)
            self._tilt_tasks[leg].set_target(self._tilt_m[leg], np.zeros(3))

    @property
    def frame_joins(self) -> int:
        """How often the model and the base state joined the planner's frame (see `_join_frame`)."""
        return self._frame_joins

    @property
    def last_frame_shift_m(self) -> float:
        """|shift| [m] of the last join: how far this controller's own frame was from the planner's."""
        return self._last_frame_shift_m

    def _join_frame(self, reference: ControllerReference, measured: BaseState) -> BaseState | None:
        """After a (re)start, move the base state and the model onto the frame the planner plans in.

        The base state starts from the standing pose, the planner (and the estimator it follows) from where the
        robot was when they started: a controller restarted in a running graph is that far from their frame. The
        shift that maps the feet both have in stance (the measured anchors onto the reference's footholds, mean in
        the plane; the IMU's yaw is common to all) is applied once to the odometry, and to the model and what it
        holds; restarted in a running graph, the model is instead put where the base state has the robot (the
        IMU's orientation, the odometry's position) and holds every target from there: reset to the standing
        orientation, a model restarted mid-walk was 1-4 deg off the tilted robot (measured) and nothing brought
        roll and pitch back. The joints, hence the command, do not move. Returns
        the measurement in the joined frame, or None while fewer than two feet agree (`frame_shift_xy`): the
        controller holds the posture until then."""
        shift = frame_shift_xy(measured, reference.foot_position_m, reference.in_contact)
        if shift is None:
            return None
        shift3 = np.array([*shift, 0.0])
        self._base_state.shift_xy(shift)
        joined = replace(measured, pelvis_position_m=measured.pelvis_position_m + shift3,
                         foot_position_m=measured.foot_position_m + shift3, anchor_m=measured.anchor_m + shift3)
        if self._model_from_base_state:
            self._q[:3] = joined.pelvis_position_m
            self._q[3:7] = xyzw_from_rotation(joined.world_R_pelvis)
            self._kin.update(self._q)
            self._model_placed = True
            self._enter_hold()
            # a foot the robot does not stand on was left mid-swing (by a dead predecessor, or during the missed
            # ticks): it lands by the plan, not latched in the air (headless replay of the respawn test heard 0.3 s
            # late: rh held 11 cm up, fell; docs/faults_history.md)
            self._held_mid_swing |= {leg for leg, stance in zip(LEG_KEYS, joined.in_stance) if not stance}
        else:
            self._q[:2] += shift
            self._kin.update(self._q)
            for leg, point in self._stance_point_m.items():
                if point is not None:
                    moved = self._stance_point_m[leg] = point + shift3
                    self._foot_tasks[leg].set_target(moved, np.zeros(3))
            self._hold_com_m = self._hold_com_m + shift3
            self._com_task.set_target(self._hold_com_m, np.zeros(3))
        self._frame_joins += 1
        self._last_frame_shift_m = float(np.linalg.norm(shift))
        self._joined = True
        return joined

    def _measure(self, joints: JointStateSample | None, imu: ImuSample | None) -> BaseState | None:
        if joints is None or imu is None:
            return None
        try:
            return self._base_state.step(joints, imu)
        except InputError as err:
            self._base_state_rejections += 1
            self._last_base_state_error = str(err)
            return None

    def _align(self, measured: BaseState) -> tuple[float, float]:
        """Move the model, rigidly in the plane, a step of alignment_gain * dt towards where the stance feet are.

        The planar motion that maps the model's held stance points onto the feet the base state has in stance
        (least squares) is applied in part to the model's base and to everything it holds (stance points, foot
        tilts, hold targets): the IK sees no new error from it, only the planner's references (world) move relative
        to the model, so the real robot is brought onto the plan. Returns the full motion's (offset [m], yaw [rad]).
        """
        legs = [i for i, leg in enumerate(LEG_KEYS) if measured.in_stance[i] and self._stance_point_m[leg] is not None]
        if len(legs) < 2:
            return 0.0, 0.0
        model_xy = np.array([self._stance_point_m[LEG_KEYS[i]][:2] for i in legs])  # type: ignore[index]
        yaw, model_centre, real_centre = planar_registration(model_xy, measured.anchor_m[legs, :2])
        offset, fraction = real_centre - model_centre, self._config.alignment_gain * self._config.control_period_s
        if fraction > 0.0:
            rotation_z = pin.utils.rpyToMatrix(0.0, 0.0, fraction * yaw)
            rotation_xy = rotation_z[:2, :2]

            def moved(point: np.ndarray) -> np.ndarray:
                result = np.array(point, dtype=float)
                result[:2] = rotation_xy @ (result[:2] - model_centre) + model_centre + fraction * offset
                return result

            base = pin.XYZQUATToSE3(self._q[:7])
            self._q[:7] = pin.SE3ToXYZQUAT(pin.SE3(rotation_z @ base.rotation, moved(base.translation)))
            for leg, task in self._foot_tasks.items():  # new arrays each tick, never changed in place: held as they are
                point = self._stance_point_m[leg]
                if point is not None:
                    point = moved(point)
                    self._stance_point_m[leg] = point
                    task.hold(point)
                elif leg in self._landed_in_swing_m:
                    self._hold_in_plane(leg, moved(self._landed_in_swing_m[leg]))
                self._tilt_m[leg] = rotation_z @ self._tilt_m[leg]
                self._tilt_tasks[leg].hold(self._tilt_m[leg])
            if not self._tracking:
                self._hold_com_m, self._hold_rotation = moved(self._hold_com_m), rotation_z @ self._hold_rotation
                self._com_task.set_target(self._hold_com_m, np.zeros(3))
                self._pelvis_task.set_target(self._hold_rotation, np.zeros(3))
            self._kin.update(self._q)
        return float(np.linalg.norm(offset)), float(yaw)

    def _touchdown_totals(self) -> tuple[int, int, float]:
        """Both leg pairs together: touchdowns, how many straight, smallest bend [rad] (inf before the first)."""
        pairs = self._touchdown_knees.values()
        return (sum(k.touchdowns for k in pairs), sum(k.straight for k in pairs),
                min((k.min_rad for k in pairs if k.touchdowns), default=float("inf")))

    def _count_touchdowns(self, legs: list[str], joints: JointStateSample) -> None:
        """The measured knee bend of each leg touching down this tick (the planned instant)."""
        for leg in legs:
            bend = abs(float(joints.position_rad[joints.names.index(self._knee_names[leg])]))
            front = leg in FRONT_LEGS
            self._touchdown_bends_rad[front].append(bend)
            self._touchdown_knees[front] = TouchdownKnees.of(self._touchdown_bends_rad[front])

    def _count_landings(self, in_contact: dict[str, bool], measured: BaseState, joints: JointStateSample) -> None:
        """The measured knee bend of each foot the base state has loaded again after it lifted in its swing (once
        per swing: an early foot can bounce off and land again before its planned touchdown)."""
        for i, leg in enumerate(LEG_KEYS):
            unloaded = not measured.in_stance[i] and not in_contact[leg]
            self._unloaded_ticks[leg] = self._unloaded_ticks[leg] + 1 if unloaded else 0
            if not measured.in_stance[i]:
                if self._unloaded_ticks[leg] * self._config.control_period_s >= LIFTED_AFTER_S - 1e-9 and \
                        leg not in self._landed:
                    self._lifted.add(leg)
            elif leg in self._lifted:
                self._lifted.discard(leg)
                self._landed.add(leg)
                front = leg in FRONT_LEGS
                self._landing_bends_rad[front].append(
                    abs(float(joints.position_rad[joints.names.index(self._knee_names[leg])])))
                self._landing_knees[front] = TouchdownKnees.of(self._landing_bends_rad[front])
                foothold = self._foothold_m.pop(leg, None)
                if foothold is not None:  # landed after its planned touchdown: held there, not pushed on
                    point = self._stance_point_m[leg] = self._held_where_it_is(leg, foothold)
                    self._foot_tasks[leg].set_target(point, np.zeros(3))
                elif leg in self._landing_window:  # early, late in its swing: held there, not dragged on
                    self._hold_in_plane(leg, self._foot_tasks[leg].position_m(self._kin))
            if in_contact[leg] and leg not in self._lifted:
                self._landed.discard(leg)

    def _set_reference_targets(self, reference: ControllerReference) -> list[str]:
        """Targets from the planner; returns the legs that touch down at this tick."""
        touched_down = []
        x, y, z, w = reference.pelvis_orientation_xyzw
        rotation = pin.Quaternion(w, x, y, z).toRotationMatrix()
        self._pelvis_task.set_target(rotation, reference.pelvis_angular_velocity_radps)
        window_m = self._config.early_landing_height_m
        for leg, task in self._foot_tasks.items():
            if reference.in_contact[leg]:
                self._swing_start_z_m.pop(leg, None)
                self._landing_window.discard(leg)
                point = self._stance_point_m[leg]
                landed = self._landed_in_swing_m.pop(leg, None)
                if point is None and landed is not None:  # touchdown of a foot loaded late in its swing: held there
                    point = self._held_where_it_is(leg, reference.foot_position_m[leg], landed)
                    self._early_landings_held += 1
                    self._last_early_landing_m = float(np.linalg.norm(point[:2] - reference.foot_position_m[leg][:2]))
                    self._stance_point_m[leg] = point
                    touched_down.append(leg)
                elif point is None:  # touchdown: hold the planner's foothold from now on
                    point = reference.foot_position_m[leg].copy()
                    if leg in FRONT_LEGS and self._config.front_landing_knee_rad > 0.0:
                        if leg in self._lifted:  # still up: towards the foothold, knee bent, until loaded
                            self._foothold_m[leg] = point.copy()  # (_count_landings)
                        else:  # loaded already (landed early, or never seen up): held where it is
                            point = self._held_where_it_is(leg, point)
                    self._stance_point_m[leg] = point
                    touched_down.append(leg)
                task.set_target(point, np.zeros(3))
            else:
                position, velocity = reference.foot_position_m[leg], reference.foot_velocity_mps[leg]
                if self._stance_point_m[leg] is not None:  # the planned lift-off
                    self._swing_start_z_m[leg] = float(position[2])
                self._stance_point_m[leg] = None
                self._foothold_m.pop(leg, None)
                start_z = self._swing_start_z_m.get(leg)
                # the swing's last part: coming down, within window_m of the lift-off height (a foot that catches
                # the ground earlier, or on a step's riser, is a scuff and swings on)
                if window_m > 0.0 and start_z is not None and velocity[2] < 0.0 and position[2] - start_z <= window_m:
                    self._landing_window.add(leg)
                else:
                    self._landing_window.discard(leg)
                task.set_target(position, velocity)
                if leg in self._landed_in_swing_m:
                    self._hold_in_plane(leg, self._landed_in_swing_m[leg])
        # after the feet: a front foot touching down unloaded this tick is in _foothold_m already
        lowering = self._config.front_swing_lowering_m
        low = any(not reference.in_contact[leg] or leg in self._foothold_m for leg in FRONT_LEGS)
        self._com_lowered_m, lowering_mps = rate_limited(
            self._com_lowered_m, lowering if low else 0.0,
            lowering / self._config.front_swing_lowering_ramp_s, self._config.control_period_s)
        com_m, com_mps = reference.com_position_m.copy(), reference.com_velocity_mps.copy()
        com_m[2] -= self._com_lowered_m
        com_mps[2] -= lowering_mps
        self._com_task.set_target(com_m, com_mps)
        return touched_down

    def _held_where_it_is(self, leg: str, foothold_m: np.ndarray, where_m: np.ndarray | None = None) -> np.ndarray:
        """A landed foot's stance point: in the plane `where_m` (3,), or the model's foot (the model is aligned with
        the measured stance feet, so that is where the real foot is), the foothold's height; a front foot is counted
        if short of the foothold."""
        point = (self._foot_tasks[leg].position_m(self._kin) if where_m is None else where_m).copy()
        point[2] = foothold_m[2]
        short = float(np.linalg.norm(point[:2] - foothold_m[:2]))
        if leg in FRONT_LEGS and short >= SHORTENED_TOUCHDOWN_M:
            self._touchdowns_shortened += 1
            self._last_shortening_m = short
        return point

    def _hold_in_plane(self, leg: str, point_m: np.ndarray) -> None:
        """A foot loaded again late in its planned swing: its target held at `point_m` (3,) in x, y from now on;
        the height (and its rate) still follows the swing down to the foothold's."""
        task = self._foot_tasks[leg]
        target, velocity = task.target_m.copy(), task.target_velocity.copy()
        target[:2], velocity[:2] = point_m[:2], 0.0
        self._landed_in_swing_m[leg] = target
        task.set_target(target, velocity)

    def _set_upper_body_targets(self) -> None:
        arm = self._arm_target
        self._posture_task.set_target(
            np.concatenate([arm.position_rad, self._head_rad]),
            np.concatenate([arm.velocity_radps, np.zeros_like(self._head_rad)]),
        )
        q_ref = self._q.copy()
        q_ref[7 + self._arm_indices] = arm.position_rad
        self._reference_kin.update(q_ref)
        moving = bool(arm.velocity_radps.any())  # at rest (most ticks) the hands' velocity is J @ 0: no Jacobian
        for task in self._hand_tasks.values():
            placement = task.relative_placement(self._reference_kin)
            hand_velocity = (task.jacobian(self._reference_kin)[:, 6 + self._arm_indices] @ arm.velocity_radps
                             if moving else np.zeros(6))
            task.set_target(placement, hand_velocity)
