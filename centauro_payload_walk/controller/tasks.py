"""Whole-body controller tasks (Table II): each gives an error and a Jacobian, combined into a weighted QP term.

Every task velocity follows x_dot = v_ref + K (x_ref - x). Errors are expressed in the coordinates of the
task velocity J @ dq (world axes, or pelvis axes for the hands), so the feedback acts along J's rows.
Jacobians are over the full velocity vector (nv); the controller selects the columns its QP optimises. Each task
writes its Jacobian into rows the caller owns (`jacobian_into`: the controller's preallocated level stack,
controller.qp.StackedLevel), so a tick builds no per-task arrays or term objects.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin

from centauro_payload_walk.controller.kinematics import Kinematics
from centauro_payload_walk.errors import InputError


class Task(ABC):
    """A task of dimension `size` with a target velocity (feed-forward) set with its target."""

    def __init__(self, name: str, size: int) -> None:
        self.name = name
        self.size = size
        self._target_velocity = np.zeros(size)
        self._still = np.zeros(size)  # the zero feed-forward of a held target (never written in place)
        self._still.setflags(write=False)

    @abstractmethod
    def error(self, kin: Kinematics) -> np.ndarray:
        """(size,) x_ref - x."""

    @abstractmethod
    def jacobian_into(self, kin: Kinematics, out: np.ndarray) -> None:
        """Writes the (size, nv) d x / d q, in the coordinates of `error`, into `out` (C-contiguous rows)."""

    def jacobian(self, kin: Kinematics) -> np.ndarray:
        """(size, nv) d x / d q in the coordinates of `error`, a new array."""
        out = np.empty((self.size, kin.robot.nv))
        self.jacobian_into(kin, out)
        return out

    @property
    def target_velocity(self) -> np.ndarray:
        """(size,) the feed-forward of the current target (not to be changed in place)."""
        return self._target_velocity

    def velocity(self, error: np.ndarray, gain: float) -> np.ndarray:
        """(size,) the desired task velocity x_dot = v_ref + gain * error, for this tick's `error`."""
        return self._target_velocity + gain * error

    def _set_velocity(self, velocity: np.ndarray) -> None:
        self._target_velocity = _checked(self.name, velocity, (self.size,))


class ComTask(Task):
    """Whole-body CoM of the nominal model, world frame."""

    def __init__(self) -> None:
        super().__init__("com", 3)
        self._target_m = np.zeros(3)

    def set_target(self, position_m: np.ndarray, velocity_mps: np.ndarray) -> None:
        self._target_m = _checked(self.name, position_m, (3,))
        self._set_velocity(velocity_mps)

    def error(self, kin: Kinematics) -> np.ndarray:
        return self._target_m - kin.com_m

    def jacobian_into(self, kin: Kinematics, out: np.ndarray) -> None:
        out[...] = kin.com_jacobian


class FrameOrientationTask(Task):
    """Orientation of a frame in the world; error = rotation vector from current to target, world axes."""

    def __init__(self, name: str, frame_id: int) -> None:
        super().__init__(name, 3)
        self._frame_id = frame_id
        self._target_rotation = np.eye(3)

    def set_target(self, world_R_frame: np.ndarray, angular_velocity_radps: np.ndarray) -> None:
        self._target_rotation = _checked(self.name, world_R_frame, (3, 3))
        self._set_velocity(angular_velocity_radps)

    def error(self, kin: Kinematics) -> np.ndarray:
        rotation = kin.placement(self._frame_id).rotation
        return rotation @ pin.log3(rotation.T @ self._target_rotation)

    def jacobian_into(self, kin: Kinematics, out: np.ndarray) -> None:
        out[...] = kin.frame_jacobian(self._frame_id)[3:]


class FramePositionTask(Task):
    """Position of a frame origin (a foot's contact point), world frame."""

    def __init__(self, name: str, frame_id: int) -> None:
        super().__init__(name, 3)
        self._frame_id = frame_id
        self._target_m = np.zeros(3)

    def set_target(self, position_m: np.ndarray, velocity_mps: np.ndarray) -> None:
        self._target_m = _checked(self.name, position_m, (3,))
        self._set_velocity(velocity_mps)

    def hold(self, position_m: np.ndarray) -> None:
        """Hold `position_m` (3,) still, taken as it is (no copy, no check): a target the caller moved rigidly from a
        checked one (the controller's alignment, every tick), which it does not change in place."""
        self._target_m = position_m
        self._target_velocity = self._still

    @property
    def target_m(self) -> np.ndarray:
        """(3,) the current target (not to be changed in place)."""
        return self._target_m

    def position_m(self, kin: Kinematics) -> np.ndarray:
        return kin.placement(self._frame_id).translation.copy()

    def error(self, kin: Kinematics) -> np.ndarray:
        return self._target_m - kin.placement(self._frame_id).translation

    def jacobian_into(self, kin: Kinematics, out: np.ndarray) -> None:
        out[...] = kin.frame_jacobian(self._frame_id)[:3]


class FrameAxisTask(Task):
    """Direction of one axis of a frame in the world (3,), e.g. a foot's z axis: keeps the foot's tilt.

    a_dot = omega x a = -[a]x J_angular dq; rank 2, rotation about the axis itself is left free.
    """

    def __init__(self, name: str, frame_id: int, axis: int = 2) -> None:
        super().__init__(name, 3)
        self._frame_id = frame_id
        self._axis = axis
        self._target = np.eye(3)[axis]

    def set_target(self, direction: np.ndarray, velocity: np.ndarray) -> None:
        """direction (3,) unit vector in world; velocity (3,) its rate of change."""
        self._set_unit(_checked(self.name, direction, (3,)))
        self._set_velocity(velocity)

    def hold(self, direction: np.ndarray) -> None:
        """Hold the unit vector `direction` (3,) still, without the finiteness check: a target the caller rotated from
        a checked one (the controller's alignment, every tick); normalised as set_target does."""
        self._set_unit(direction)
        self._target_velocity = self._still

    def _set_unit(self, direction: np.ndarray) -> None:
        norm = math.sqrt(direction.dot(direction))  # np.linalg.norm's own arithmetic, without its wrapper
        if abs(norm - 1.0) > 1e-6:
            raise InputError(f"task {self.name}: target direction must be a unit vector, has norm {norm:.6f}")
        self._target = direction / norm

    def direction(self, kin: Kinematics) -> np.ndarray:
        return kin.placement(self._frame_id).rotation[:, self._axis].copy()

    def error(self, kin: Kinematics) -> np.ndarray:
        return self._target - kin.placement(self._frame_id).rotation[:, self._axis]

    def jacobian_into(self, kin: Kinematics, out: np.ndarray) -> None:
        np.matmul(-pin.skew(self.direction(kin)), kin.frame_jacobian(self._frame_id)[3:], out=out)


class RelativePoseTask(Task):
    """Pose of a frame (a hand) relative to the base, in base axes: [position; rotation vector] (6,).

    Relative to the pelvis so the arms keep their pose while the body walks; the free-flyer moves base and hand
    together, so its columns are zero.
    """

    def __init__(self, name: str, frame_id: int, base_frame_id: int) -> None:
        super().__init__(name, 6)
        self._frame_id = frame_id
        self._base_frame_id = base_frame_id
        self._target = pin.SE3.Identity()

    def set_target(self, base_T_frame: pin.SE3, velocity: np.ndarray) -> None:
        """velocity (6,): [linear of the frame origin; angular], relative to the base, base axes."""
        self._target = pin.SE3(base_T_frame)
        self._set_velocity(velocity)

    def relative_placement(self, kin: Kinematics) -> pin.SE3:
        return kin.placement(self._base_frame_id).actInv(kin.placement(self._frame_id))

    def error(self, kin: Kinematics) -> np.ndarray:
        current = self.relative_placement(kin)
        rotation = current.rotation
        return np.concatenate(
            [self._target.translation - current.translation, rotation @ pin.log3(rotation.T @ self._target.rotation)]
        )

    def jacobian_into(self, kin: Kinematics, out: np.ndarray) -> None:
        base_rotation_t = kin.placement(self._base_frame_id).rotation.T
        out[...] = kin.frame_jacobian(self._frame_id)  # (6, nv) world axes
        out[:, :6] = 0.0
        out[:3] = base_rotation_t @ out[:3]
        out[3:] = base_rotation_t @ out[3:]


class PostureTask(Task):
    """Joint angles of a set of joints (indices into the 39 actuated joints)."""

    def __init__(self, name: str, joint_indices: tuple[int, ...], nv: int) -> None:
        super().__init__(name, len(joint_indices))
        self._q_indices = np.array([7 + i for i in joint_indices])
        self._jacobian = np.zeros((len(joint_indices), nv))
        self._jacobian[np.arange(len(joint_indices)), [6 + i for i in joint_indices]] = 1.0
        self._target_rad = np.zeros(len(joint_indices))

    def set_target(self, position_rad: np.ndarray, velocity_radps: np.ndarray) -> None:
        self._target_rad = _checked(self.name, position_rad, (self.size,))
        self._set_velocity(velocity_radps)

    def error(self, kin: Kinematics) -> np.ndarray:
        return self._target_rad - kin.q[self._q_indices]

    def jacobian_into(self, kin: Kinematics, out: np.ndarray) -> None:
        out[...] = self._jacobian


def _checked(name: str, values: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    array = np.array(values, dtype=float)
    if array.shape != shape or not np.isfinite(array).all():
        raise InputError(f"task {name}: target must be a finite array of shape {shape}, got {array.shape}")
    return array
