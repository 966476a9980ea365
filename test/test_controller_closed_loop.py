"""Controller core wired to the ROS-free MuJoCo simulation (no planner, no DDS): standing CoM sway, arm-pose change.

The scenario of the DDS test (test_controller_node.py), fast and deterministic: the same core, the same simulator.
Errors are measured on the simulator's ground truth; the controller only ever sees its own model and the joints.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from controller_scenarios import ARM_POSE_2, hand_positions_in_pelvis, standing_reference

from centauro_payload_walk.controller.config import default_config
from centauro_payload_walk.controller.reference import ControllerReference
from centauro_payload_walk.controller.whole_body_controller import ARM_TARGET_JOINTS, WholeBodyController
from centauro_payload_walk.robot_model import LEG_KEYS, foot_positions, load_robot_model
from sim_bridge.simulation import SimConfig, Simulation

SETTLE_S = 0.5


@pytest.fixture
def loop() -> tuple[Simulation, WholeBodyController]:
    robot = load_robot_model()
    sim = Simulation(SimConfig(), robot)
    controller = WholeBodyController(default_config(), robot)
    controller.reset(sim.joint_state().position_rad)
    return sim, controller


def run(sim: Simulation, controller: WholeBodyController, duration_s: float, reference_at) -> list:  # type: ignore[no-untyped-def]
    truths = []
    for _ in range(round(duration_s / sim.config.control_period_s)):
        command = controller.step(sim.time_s, reference_at(sim.time_s))
        assert np.all(np.isfinite(command.position_rad))
        sim.step(command)
        truths.append(sim.ground_truth())
    return truths


def test_standing_robot_tracks_a_com_sinusoid(loop) -> None:  # type: ignore[no-untyped-def]
    sim, controller = loop
    robot = load_robot_model()
    amplitude_m, frequency_hz = 0.03, 0.2
    start = standing_reference(0.0)

    def reference_at(t: float) -> ControllerReference:
        return standing_reference(t, com_sway_m=amplitude_m, sway_hz=frequency_hz, sway_start_s=SETTLE_S)

    run(sim, controller, SETTLE_S, reference_at)
    feet_start = {leg: p.copy() for leg, p in sim.ground_truth().foot_position_m.items()}
    truths = run(sim, controller, 1.0 / frequency_hz, reference_at)

    errors = np.array([truth.com_m - reference_at(truth.stamp_s).com_position_m for truth in truths])
    rms_m = float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))
    sway = np.array([truth.com_m[1] for truth in truths])
    foot_drift = max(
        np.linalg.norm(truth.foot_position_m[leg] - feet_start[leg]) for truth in truths for leg in LEG_KEYS
    )
    assert sway.max() - sway.min() > 1.8 * amplitude_m  # the true CoM did sway
    assert rms_m < 0.01
    assert foot_drift < 0.005
    # the model's feet did not move either: stance targets were held
    model_feet = foot_positions(robot, robot.model.createData(), controller.model_configuration)
    assert all(np.linalg.norm(model_feet[leg] - start.foot_position_m[leg]) < 1e-3 for leg in LEG_KEYS)


def test_arm_pose_change_keeps_the_com(loop) -> None:  # type: ignore[no-untyped-def]
    sim, controller = loop
    robot = load_robot_model()
    run(sim, controller, SETTLE_S, standing_reference)
    hands_before = hand_positions_in_pelvis(robot, sim.joint_state().position_rad)
    controller.set_arm_target(ARM_TARGET_JOINTS, [ARM_POSE_2[name] for name in ARM_TARGET_JOINTS])
    truths = run(sim, controller, 3.0, standing_reference)

    target_joints = robot.q_standing[7:].copy()
    for name, value in ARM_POSE_2.items():
        target_joints[robot.joint_index(name)] = value
    hands_target = hand_positions_in_pelvis(robot, target_joints)
    hands_measured = hand_positions_in_pelvis(robot, sim.joint_state().position_rad)
    hands_model = hand_positions_in_pelvis(robot, controller.model_configuration[7:])
    for side in hands_target:
        assert np.linalg.norm(hands_target[side] - hands_before[side]) > 0.1  # a real move
        assert np.linalg.norm(hands_model[side] - hands_target[side]) < 1e-3
        # the rest is the simulated joint impedance sagging under gravity (~7 mm here, no gravity feed-forward)
        assert np.linalg.norm(hands_measured[side] - hands_target[side]) < 0.015
    com_reference = standing_reference(0.0).com_position_m
    com_error = max(np.linalg.norm(truth.com_m - com_reference) for truth in truths)
    assert com_error < 0.01
    assert pin.centerOfMass(robot.model, robot.model.createData(), controller.model_configuration) == pytest.approx(
        com_reference, abs=1e-4
    )
