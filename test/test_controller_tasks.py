"""Whole-body controller tasks: every Jacobian against central finite differences of its error."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from centauro_payload_walk.controller.kinematics import Kinematics
from centauro_payload_walk.controller.tasks import (
    ComTask,
    FrameAxisTask,
    FrameOrientationTask,
    FramePositionTask,
    PostureTask,
    RelativePoseTask,
    Task,
)
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import (
    BASE_FRAME,
    CONTACT_FRAMES,
    HAND_FRAMES,
    UPPER_BODY_JOINTS,
    load_robot_model,
)

EPS = 1e-6


def random_configuration(rng: np.random.Generator) -> np.ndarray:
    robot = load_robot_model()
    q = robot.q_standing.copy()
    q[:3] = rng.uniform(-1.0, 1.0, 3)
    quaternion = rng.normal(size=4)
    q[3:7] = quaternion / np.linalg.norm(quaternion)
    limited = robot.has_position_limits
    q[7:][limited] = rng.uniform(robot.joint_lower_rad[limited], robot.joint_upper_rad[limited])
    return q


def make_tasks() -> list[Task]:
    robot = load_robot_model()
    base = robot.frame_id(BASE_FRAME)
    tasks: list[Task] = [ComTask(), FrameOrientationTask("pelvis", base)]
    tasks += [FramePositionTask(leg, robot.frame_id(frame)) for leg, frame in CONTACT_FRAMES.items()]
    tasks += [FrameAxisTask(f"tilt_{leg}", robot.frame_id(frame)) for leg, frame in CONTACT_FRAMES.items()]
    tasks += [RelativePoseTask(side, robot.frame_id(frame), base) for side, frame in HAND_FRAMES.items()]
    tasks.append(PostureTask("upper", tuple(robot.joint_index(n) for n in UPPER_BODY_JOINTS), robot.nv))
    return tasks


def target_at_current(task: Task, kin: Kinematics, rng: np.random.Generator) -> None:
    """Orientation errors are linear in the motion only around zero error, so those targets sit at q."""
    if isinstance(task, ComTask):
        task.set_target(kin.com_m + rng.normal(size=3), np.zeros(3))
    elif isinstance(task, FrameOrientationTask):
        task.set_target(kin.placement(task._frame_id).rotation.copy(), np.zeros(3))
    elif isinstance(task, FramePositionTask):
        task.set_target(task.position_m(kin) + rng.normal(size=3), np.zeros(3))
    elif isinstance(task, FrameAxisTask):
        task.set_target(pin.exp3(rng.normal(size=3))[:, 2], np.zeros(3))
    elif isinstance(task, RelativePoseTask):
        task.set_target(task.relative_placement(kin), np.zeros(6))
    elif isinstance(task, PostureTask):
        task.set_target(rng.normal(size=task.size), np.zeros(task.size))


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("index", range(13))
def test_jacobian_matches_finite_differences(seed: int, index: int) -> None:
    robot = load_robot_model()
    rng = np.random.default_rng(seed)
    task = make_tasks()[index]
    q = random_configuration(rng)
    kin = Kinematics(robot)
    kin.update(q)
    target_at_current(task, kin, rng)
    jacobian = task.jacobian(kin).copy()
    assert jacobian.shape == (task.size, robot.nv)
    numeric = np.zeros_like(jacobian)
    for column in range(robot.nv):
        step = np.zeros(robot.nv)
        step[column] = EPS
        kin.update(pin.integrate(robot.model, q, step))
        plus = task.error(kin)
        kin.update(pin.integrate(robot.model, q, -step))
        minus = task.error(kin)
        numeric[:, column] = -(plus - minus) / (2 * EPS)  # error = x_ref - x
    assert np.abs(jacobian - numeric).max() < 1e-6 * max(1.0, np.abs(numeric).max())


def test_velocity_is_feedforward_plus_gain_times_error() -> None:
    robot = load_robot_model()
    kin = Kinematics(robot)
    task = ComTask()
    task.set_target(kin.com_m + np.array([0.1, 0.0, -0.05]), np.array([0.0, 0.2, 0.0]))
    np.testing.assert_allclose(task.velocity(task.error(kin), gain=10.0), [1.0, 0.2, -0.5], atol=1e-12)


def test_jacobian_into_rows_equals_the_new_array() -> None:
    """A task writes the same Jacobian into a row block of a larger stack as it returns on its own."""
    robot = load_robot_model()
    rng = np.random.default_rng(5)
    kin = Kinematics(robot)
    kin.update(random_configuration(rng))
    tasks = make_tasks()
    stack = np.full((sum(task.size for task in tasks), robot.nv), np.nan)
    row = 0
    for task in tasks:
        task.jacobian_into(kin, stack[row:row + task.size])
        np.testing.assert_array_equal(stack[row:row + task.size], task.jacobian(kin))
        row += task.size
    assert np.isfinite(stack).all()


def test_hand_jacobian_ignores_the_floating_base() -> None:
    """Moving the whole robot rigidly leaves the hands' pelvis-relative pose unchanged."""
    robot = load_robot_model()
    kin = Kinematics(robot)
    base = robot.frame_id(BASE_FRAME)
    task = RelativePoseTask("left", robot.frame_id(HAND_FRAMES["left"]), base)
    before = task.relative_placement(kin)
    moved = robot.q_standing.copy()
    moved[:7] = pin.SE3ToXYZQUAT(pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 1.0), np.array([1.0, -2.0, 0.5])))
    kin.update(moved)
    assert np.allclose(task.relative_placement(kin).homogeneous, before.homogeneous, atol=1e-12)
    assert np.all(task.jacobian(kin)[:, :6] == 0.0)


def test_foot_tilt_task_ignores_rotation_about_its_axis() -> None:
    """The tilt task constrains two rotations; spinning the foot about its own z axis is in its null space."""
    robot = load_robot_model()
    kin = Kinematics(robot)
    task = FrameAxisTask("tilt", robot.frame_id(CONTACT_FRAMES["lf"]))
    jacobian = task.jacobian(kin)
    assert np.linalg.matrix_rank(jacobian, tol=1e-9) == 2
    spin = kin.frame_jacobian(robot.frame_id(CONTACT_FRAMES["lf"]))[3:]  # angular rows, world axes
    axis = task.direction(kin)
    # any joint motion that only spins the foot about `axis` leaves the axis unchanged
    null_motion = np.linalg.pinv(spin) @ axis
    assert np.abs(jacobian @ null_motion).max() < 1e-9


def test_bad_targets_are_rejected() -> None:
    with pytest.raises(InputError):
        ComTask().set_target(np.array([0.0, np.nan, 0.0]), np.zeros(3))
    with pytest.raises(InputError):
        ComTask().set_target(np.zeros(2), np.zeros(3))
    with pytest.raises(InputError):
        FrameAxisTask("tilt", 0).set_target(np.array([0.0, 0.0, 2.0]), np.zeros(3))
