"""The nominal pinocchio model and the MuJoCo model built from the same URDF agree (tier 1, ROS-free)."""

from __future__ import annotations

import subprocess
import sys

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from centauro_payload_walk.robot_model import (
    ARM_JOINTS,
    CONTACT_FRAMES,
    HAND_FRAMES,
    STANDING_FOOT_XY_M,
    foot_positions,
    load_robot_model,
)
from sim_bridge.mujoco_model import build_mujoco_model

ROBOT = load_robot_model()
MJ = build_mujoco_model(ROBOT)
COMPARED_FRAMES = (*CONTACT_FRAMES.values(), *HAND_FRAMES.values(), "imu_link")


def _mujoco_data_at(q: np.ndarray) -> mujoco.MjData:
    data = mujoco.MjData(MJ.model)
    data.qpos[0:3] = q[0:3]
    data.qpos[3:7] = [q[6], q[3], q[4], q[5]]
    data.qpos[MJ.qpos_address] = q[7:]
    mujoco.mj_kinematics(MJ.model, data)
    mujoco.mj_comPos(MJ.model, data)
    return data


def _random_configuration(rng: np.random.Generator) -> np.ndarray:
    lower = np.where(ROBOT.has_position_limits, ROBOT.joint_lower_rad, -np.pi)
    upper = np.where(ROBOT.has_position_limits, ROBOT.joint_upper_rad, np.pi)
    rotation = pin.Quaternion(pin.exp3(rng.normal(size=3))).coeffs()
    return np.concatenate([rng.normal(size=3), rotation, rng.uniform(lower, upper)])


def test_joint_order_and_names() -> None:
    assert ROBOT.nq == 46 and ROBOT.nv == 45 and ROBOT.n_joints == 39
    assert ROBOT.joint_names[:6] == ("hip_yaw_1", "hip_pitch_1", "knee_pitch_1", "ankle_pitch_1", "ankle_yaw_1",
                                     "j_wheel_1")
    assert set(ARM_JOINTS) <= set(ROBOT.joint_names)
    for frame in COMPARED_FRAMES:
        ROBOT.frame_id(frame)
    assert ROBOT.total_mass_kg == pytest.approx(117.118, abs=1e-3)


def test_standing_configuration_has_level_feet_on_the_ground() -> None:
    data = ROBOT.model.createData()
    feet = foot_positions(ROBOT, data, ROBOT.q_standing)
    for leg, (x, y) in STANDING_FOOT_XY_M.items():
        np.testing.assert_allclose(feet[leg], [x, y, 0.0], atol=1e-8)
    lower_ok = ROBOT.q_standing[7:] >= ROBOT.joint_lower_rad - 1e-9
    upper_ok = ROBOT.q_standing[7:] <= ROBOT.joint_upper_rad + 1e-9
    assert np.all((lower_ok & upper_ok) | ~ROBOT.has_position_limits)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_zero_payload_mass_and_com_match_pinocchio(seed: int) -> None:
    q = _random_configuration(np.random.default_rng(seed))
    data = _mujoco_data_at(q)
    robot_bodies = slice(1, MJ.model.nbody)  # body 0 is the world
    mj_mass = float(MJ.model.body_mass[robot_bodies].sum())
    mj_com = MJ.model.body_mass[robot_bodies] @ data.xipos[robot_bodies] / mj_mass
    pin_com = pin.centerOfMass(ROBOT.model, ROBOT.model.createData(), q)
    assert mj_mass == pytest.approx(ROBOT.total_mass_kg, abs=1e-6)
    np.testing.assert_allclose(mj_com, pin_com, atol=1e-3)


@pytest.mark.parametrize("joint", ROBOT.joint_names)
def test_moving_one_joint_moves_the_same_frames_the_same_way(joint: str) -> None:
    q = np.array(ROBOT.q_standing)
    pin_data = ROBOT.model.createData()

    def frame_positions(q_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin.framesForwardKinematics(ROBOT.model, pin_data, q_)
        pin_pos = np.array([pin_data.oMf[ROBOT.frame_id(f)].translation for f in COMPARED_FRAMES])
        mj_data = _mujoco_data_at(q_)
        mj_pos = np.array([mj_data.body(f).xpos for f in COMPARED_FRAMES])
        return pin_pos, mj_pos

    before_pin, before_mj = frame_positions(q)
    np.testing.assert_allclose(before_mj, before_pin, atol=1e-6)
    q[7 + ROBOT.joint_index(joint)] += 0.2
    after_pin, after_mj = frame_positions(q)
    np.testing.assert_allclose(after_mj, after_pin, atol=1e-6)
    np.testing.assert_allclose(after_mj - before_mj, after_pin - before_pin, atol=1e-6)


def test_core_modules_do_not_import_rclpy() -> None:
    code = (
        "import sys, pkgutil, importlib, centauro_payload_walk, sim_bridge\n"
        "for pkg in (centauro_payload_walk, sim_bridge):\n"
        "    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "        if '.ros' in m.name or m.name.endswith('_node') or '.cli' in m.name:\n"
        "            continue\n"
        "        importlib.import_module(m.name)\n"
        "print('rclpy' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False", result.stdout + result.stderr
