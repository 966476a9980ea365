"""WholeBodyController behaviour without the simulator: hold, staleness, stance latching, swing, arms, bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from controller_scenarios import standing_reference

from centauro_payload_walk.controller.config import ControllerConfig, default_config, default_parameters
from centauro_payload_walk.controller.whole_body_controller import (
    ARM_TARGET_JOINTS,
    LIFTED_AFTER_S,
    WholeBodyController,
    rate_limited,
)
from centauro_payload_walk.errors import ConfigError, InputError
from centauro_payload_walk.estimator.base_state import BaseStateEstimator, ContactThresholds
from centauro_payload_walk.planner.swing import SwingTrajectory
from centauro_payload_walk.robot_model import LEG_KEYS, foot_positions, load_robot_model
from centauro_payload_walk.sensor_samples import ImuSample, JointStateSample

DT = 0.005


@pytest.fixture
def controller() -> WholeBodyController:
    return WholeBodyController(default_config(), load_robot_model())


def standing_measurement(stamp_s: float) -> tuple[JointStateSample, ImuSample]:
    """Joints and IMU of the robot standing still at the standing pose."""
    robot = load_robot_model()
    zeros = np.zeros(robot.n_joints)
    joints = JointStateSample(stamp_s, robot.joint_names, robot.q_standing[7:].copy(), zeros, zeros)
    imu = ImuSample(stamp_s, np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3), np.array([0.0, 0.0, 9.81]))
    return joints, imu


def model_feet(controller: WholeBodyController) -> dict[str, np.ndarray]:
    robot = load_robot_model()
    return foot_positions(robot, robot.model.createData(), controller.model_configuration)


def model_com(controller: WholeBodyController) -> np.ndarray:
    robot = load_robot_model()
    return pin.centerOfMass(robot.model, robot.model.createData(), controller.model_configuration)


def test_holds_the_posture_without_a_reference(controller: WholeBodyController) -> None:
    robot = load_robot_model()
    joints = robot.q_standing[7:].copy()
    joints[robot.joint_index("knee_pitch_1")] -= 0.05  # measured posture differs from the standing pose
    joints[robot.joint_index("j_wheel_2")] = 1.3  # a wheel angle is held, whatever it is
    controller.reset(joints)
    for k in range(50):
        command = controller.step(k * DT, None)
        assert command.stamp_s == k * DT
        assert command.names == robot.joint_names
        np.testing.assert_allclose(command.position_rad, joints, atol=1e-9)
        assert np.abs(command.velocity_radps).max() < 1e-9
    assert not controller.stats.tracking


def test_a_stale_reference_is_not_tracked(controller: WholeBodyController) -> None:
    com_start = model_com(controller)
    far = standing_reference(0.0)
    far = replace(far, com_position_m=far.com_position_m + np.array([0.0, 0.05, 0.0]))
    timeout = controller.config.reference_timeout_s
    for k in range(40):  # the reference stays at t = 0: tracked until it is older than the timeout
        controller.step(k * DT, far)
        assert controller.stats.tracking == (k * DT <= timeout + 1e-12)
    moved = model_com(controller)
    assert 0.0 < moved[1] - com_start[1] < 0.05  # followed for `timeout`, then stopped where it was
    for k in range(40, 80):
        controller.step(k * DT, far)
    np.testing.assert_allclose(model_com(controller), moved, atol=1e-5)  # held since the reference went stale
    controller.step(80 * DT, replace(far, stamp_s=80 * DT))  # fresh again: tracking resumes
    assert controller.stats.tracking


def test_a_controller_back_from_missed_ticks_holds_until_a_reference_made_after_its_return(
        controller: WholeBodyController) -> None:
    """Paused for 0.3 s (the simulator held its last command): the reference it finds ran on meanwhile (the CoM
    5 cm ahead); it holds where it was until the planner's re-plan, a reference stamped after its return."""
    reference = standing_reference(0.0)
    for k in range(20):
        controller.step(k * DT, replace(reference, stamp_s=k * DT))
    held_com = model_com(controller)
    ahead = replace(reference, com_position_m=reference.com_position_m + np.array([0.05, 0.0, 0.0]))
    back_s = 19 * DT + 0.3
    for k in range(3):  # the plan that ran on, stamped up to its return
        t = back_s + k * DT
        controller.step(t, replace(ahead, stamp_s=back_s - 0.01))
        assert not controller.stats.tracking
    np.testing.assert_allclose(model_com(controller), held_com, atol=1e-5)
    controller.step(back_s + 3 * DT, replace(reference, stamp_s=back_s + 2 * DT))  # the re-plan
    assert controller.stats.tracking
    controller.step(back_s + 4 * DT + 0.05, replace(reference, stamp_s=back_s + 4 * DT + 0.05))  # a 50 ms gap
    assert controller.stats.tracking


def test_a_controller_back_from_missed_ticks_joins_the_robot_that_tipped_meanwhile(
        controller: WholeBodyController) -> None:
    """Held in its last command for 1.4 s, the robot tipped 5 deg (over its stance diagonal, measured headless):
    on the re-plan after its return the model is put where the base state has the robot (the IMU's orientation)
    and its feet are latched there. Before, the model stayed level: it held a foot that had come down 7 cm up as a
    stance foot, and the one that had come up on the ground."""
    reference = standing_reference(0.0)
    for k in range(21):
        controller.step(k * DT, replace(reference, stamp_s=k * DT), *standing_measurement(k * DT))
    assert controller.frame_joins == 1  # the start of the run: joined at once, nothing moved
    tipped = replace(standing_measurement(0.0)[1],
                     orientation_xyzw=pin.Quaternion(pin.rpy.rpyToMatrix(0.06, -0.06, 0.0)).coeffs())  # ~5 deg
    back_s = 20 * DT + 1.4
    for k in range(3):  # the planner's re-plan is stamped after the return from the third tick on
        t = back_s + k * DT
        joints, _ = standing_measurement(t)
        controller.step(t, replace(reference, stamp_s=t - DT), joints, replace(tipped, stamp_s=t))
        assert controller.stats.tracking == (k == 2) and controller.frame_joins == 1 + (k == 2)
    assert np.degrees(controller.orientation_discrepancy_rad(tipped)) < 0.5
    measured = controller.measured_base_state
    assert measured is not None
    for i, (leg, point) in enumerate(model_feet(controller).items()):
        np.testing.assert_allclose(point, measured.foot_position_m[i], atol=0.01, err_msg=leg)


def test_a_controller_restarted_mid_walk_starts_at_the_setpoint_the_servos_hold(
        controller: WholeBodyController) -> None:
    """The joints sag under the load below the command they hold: a restarted controller's model (hence its first
    command) starts at that setpoint, read back from the measured torques, not at the sagged joints (which it then
    commanded, and the robot sagged once more); at the start of a run, or without torques, at the measured joints."""
    robot = load_robot_model()
    kp, kd = controller.config.servo_gains(robot.joint_names)
    setpoint = robot.q_standing[7:].copy()
    sag = np.zeros(robot.n_joints)
    for name, rad in (("knee_pitch_1", 0.03), ("ankle_pitch_4", -0.03), ("j_arm1_2", 0.025), ("hip_pitch_2", 0.01)):
        sag[robot.joint_index(name)] = rad
    velocity = np.zeros(robot.n_joints)
    velocity[robot.joint_index("knee_pitch_1")] = -0.2  # still settling: the damping's share of the torque
    measured = setpoint - sag
    effort = kp * (setpoint - measured) - kd * velocity
    controller.reset(measured, in_running_graph=True, joint_velocities_radps=velocity, joint_efforts_nm=effort)
    np.testing.assert_allclose(controller.step(20.0, None).position_rad, setpoint, atol=1e-12)
    for running, velocities, efforts in ((True, None, None), (False, velocity, effort)):
        controller.reset(measured, in_running_graph=running, joint_velocities_radps=velocities,
                         joint_efforts_nm=efforts)
        np.testing.assert_allclose(controller.step(20.0, None).position_rad, measured, atol=1e-12)
    effort[3] = np.nan
    with pytest.raises(InputError):
        controller.reset(measured, in_running_graph=True, joint_velocities_radps=velocity, joint_efforts_nm=effort)


def test_a_controller_restarted_in_a_running_graph_tracks_and_joins_only_a_reference_made_after_its_start(
        controller: WholeBodyController) -> None:
    """The plan it finds was made while the robot stood without a controller: it holds, and joins the planner's
    frame on the re-plan the planner makes once it hears it."""
    assert controller.model_placed  # started with the robot standing as the model does
    controller.reset(load_robot_model().q_standing[7:].copy(), in_running_graph=True)
    start_s = 20.0
    stale = replace(standing_reference(0.0), stamp_s=start_s - DT)
    for k in range(3):
        controller.step(start_s + k * DT, stale, *standing_measurement(start_s + k * DT))
        assert not controller.stats.tracking and controller.frame_joins == 0
        assert not controller.model_placed  # its pose is no estimate yet: the node does not publish it
    replanned = replace(standing_reference(0.0), stamp_s=start_s + 2 * DT)
    controller.step(start_s + 3 * DT, replanned, *standing_measurement(start_s + 3 * DT))
    assert controller.stats.tracking and controller.frame_joins == 1 and controller.model_placed


def test_stance_feet_hold_touchdown_and_swing_feet_follow(controller: WholeBodyController) -> None:
    start = model_feet(controller)
    base = standing_reference(0.0)
    lift = np.array([0.05, 0.0, 0.08])
    for k in range(200):
        t = k * DT
        reference = replace(
            base,
            stamp_s=t,
            # the planner's stance-foot positions wander: a stance foot must not follow them
            foot_position_m={leg: base.foot_position_m[leg] + (lift if leg == "lf" else 0.02) for leg in LEG_KEYS},
            in_contact={leg: leg != "lf" for leg in LEG_KEYS},
        )
        controller.step(t, reference)
    feet = model_feet(controller)
    np.testing.assert_allclose(feet["lf"], start["lf"] + lift, atol=2e-3)
    for leg in ("rf", "lh", "rh"):
        np.testing.assert_allclose(feet[leg], start[leg], atol=2e-4)

    touchdown = start["lf"] + np.array([0.05, 0.0, 0.0])
    for k in range(200, 400):  # lf touches down at `touchdown`, then the planner's lf point wanders off
        t = k * DT
        wander = np.zeros(3) if k < 201 else np.array([0.1, 0.1, 0.0])
        positions = dict(base.foot_position_m) | {"lf": touchdown + wander}
        controller.step(t, replace(base, stamp_s=t, foot_position_m=positions))
    np.testing.assert_allclose(model_feet(controller)["lf"], touchdown, atol=1e-3)


def test_a_foot_held_mid_swing_lands_when_the_reference_has_it_down(controller: WholeBodyController) -> None:
    """The planner died while rh swung: the controller held it where it was, in the air. The restarted planner's
    first references reached the controller 0.3 s after its join, once that plan had landed rh (graph run,
    2026-12-18: rh commanded 3.7-4.2 cm up as a stance foot from 11.1 s to 17 s, the robot on two feet whenever
    another foot swung). Back from the hold, rh goes down to the reference's foothold, not on standing in the air."""
    start = model_feet(controller)
    base = standing_reference(0.0)
    up = dict(base.foot_position_m) | {"rh": start["rh"] + np.array([0.0, 0.0, 0.05])}
    for k in range(100):  # rh in its planned swing, 5 cm up
        controller.step(k * DT, replace(base, stamp_s=k * DT, foot_position_m=up,
                                        in_contact={leg: leg != "rh" for leg in LEG_KEYS}))
    assert model_feet(controller)["rh"][2] > start["rh"][2] + 0.04
    for k in range(100, 200):  # no reference: held, rh latched in the air
        controller.step(k * DT, None)
    assert not controller.stats.tracking and model_feet(controller)["rh"][2] > start["rh"][2] + 0.04
    down = dict(base.foot_position_m) | {"rh": start["rh"]}
    for k in range(200, 400):  # the new plan has rh down (all four in contact)
        controller.step(k * DT, replace(base, stamp_s=k * DT, foot_position_m=down))
    assert controller.stats.tracking
    np.testing.assert_allclose(model_feet(controller)["rh"], start["rh"], atol=2e-3)
    for leg in ("lf", "rf", "lh"):  # the feet the hold latched on the ground stay there
        np.testing.assert_allclose(model_feet(controller)[leg], start[leg], atol=2e-4)


@pytest.mark.parametrize("foothold_ahead_m", [0.0, 0.3])
def test_a_restarted_controller_lands_a_foot_its_predecessor_left_in_the_air(
        controller: WholeBodyController, monkeypatch: pytest.MonkeyPatch, foothold_ahead_m: float) -> None:
    """The controller died while rh swung: the simulator held rh in the air, and a restarted controller starts its
    model at those joints and holds every foot where its model has it. The planner, back from its own rest, had
    landed rh below where it hangs by the time the new controller tracked its first reference. Joined, rh goes down
    to the reference's foothold (the base state has it unloaded), instead of being held in the air as a stance
    foot. A foothold 0.3 m ahead is a plan that walked on while rh hung (the dead controller's): rh is not dragged
    there, it stays where it hangs until a plan swings it."""
    start = model_feet(controller)
    base = standing_reference(0.0)
    up = dict(base.foot_position_m) | {"rh": start["rh"] + np.array([0.0, 0.0, 0.05])}
    for k in range(100):  # the dead controller's last commands: rh in its planned swing, 5 cm up
        controller.step(k * DT, replace(base, stamp_s=k * DT, foot_position_m=up,
                                        in_contact={leg: leg != "rh" for leg in LEG_KEYS}))
    held = controller.model_configuration[7:].copy()
    restarted = WholeBodyController(default_config(), load_robot_model())
    restarted.reset(held, in_running_graph=True)
    original = restarted._measure

    def rh_unloaded(*args: object) -> object:  # the real rh hangs where the held command has it
        measured = original(*args)  # type: ignore[arg-type]
        return replace(measured, in_stance=np.array([leg != "rh" for leg in LEG_KEYS]))

    monkeypatch.setattr(restarted, "_measure", rh_unloaded)
    robot = load_robot_model()
    zeros = np.zeros(robot.n_joints)
    landed = dict(base.foot_position_m) | {"rh": start["rh"] + np.array([foothold_ahead_m, 0.0, 0.0])}
    for k in range(200, 400):  # the plan has rh down (all four in contact), from after the restart
        t = k * DT
        joints = JointStateSample(t, robot.joint_names, held, zeros, zeros)
        restarted.step(t, replace(base, stamp_s=t, foot_position_m=landed), joints, standing_measurement(t)[1])
    assert restarted.frame_joins == 1 and restarted.stats.tracking
    feet = model_feet(restarted)
    if foothold_ahead_m == 0.0:
        assert feet["rh"][2] < start["rh"][2] + 2e-3, feet["rh"]
        np.testing.assert_allclose(feet["rh"][:2], start["rh"][:2], atol=2e-3)
    else:  # held where it hangs
        assert feet["rh"][2] > start["rh"][2] + 0.03, feet["rh"]
        np.testing.assert_allclose(feet["rh"][:2], start["rh"][:2], atol=5e-3)


def test_arm_target_is_reached_under_the_velocity_cap(controller: WholeBodyController) -> None:
    robot = load_robot_model()
    cap = 0.4
    controller.set_config(replace(controller.config, arm_velocity_cap_radps=cap))
    index = [robot.joint_index(n) for n in ARM_TARGET_JOINTS]
    goal = robot.q_standing[7:][index] + np.linspace(-0.3, 0.3, len(index))
    controller.set_arm_target(ARM_TARGET_JOINTS, goal)
    fastest = 0.0
    reference = standing_reference(0.0)
    for k in range(800):
        command = controller.step(k * DT, replace(reference, stamp_s=k * DT))
        fastest = max(fastest, float(np.abs(command.velocity_radps[index]).max()))
    np.testing.assert_allclose(controller.model_configuration[7:][index], goal, atol=1e-3)
    assert cap * 0.9 < fastest < cap * 1.1  # the cap (plus a little feedback) sets the pace
    np.testing.assert_allclose(model_com(controller), reference.com_position_m, atol=1e-4)  # level 1 unaffected


def test_bad_arm_targets_change_nothing(controller: WholeBodyController) -> None:
    before = controller.model_configuration
    for names, values in (
        (["knee_pitch_1"], [0.1]),  # not an arm joint
        (["j_arm1_2"], [10.0]),  # beyond the limit
        (["j_arm1_2"], [float("nan")]),
        (["j_arm1_2", "j_arm1_3"], [0.4]),  # lengths differ
        (["j_arm1_2", "j_arm1_2"], [0.4, 0.4]),
    ):
        with pytest.raises(InputError):
            controller.set_arm_target(names, values)
    for k in range(20):
        controller.step(k * DT, None)
    np.testing.assert_allclose(controller.model_configuration, before, atol=1e-9)


def test_config_is_validated() -> None:
    values = default_parameters()
    assert ControllerConfig.from_parameters(values) == default_config()
    assert default_config().weight_pelvis_orientation == 0.1  # Table II
    for name, value in (
        ("damping", 0.0),
        ("weight_com", 0.0),  # a level-1 task may not be switched off
        ("velocity_limit_scale", 1.5),
        ("gain_com", float("nan")),
        ("reference_timeout_s", "long"),
    ):
        with pytest.raises(ConfigError) as error:
            ControllerConfig.from_parameters(values | {name: value})
        assert error.value.field == name
    with pytest.raises(ConfigError) as error:  # K * dt >= 1 would overshoot
        ControllerConfig.from_parameters(values | {"control_period_s": 0.02, "gain_legs": 60.0})
    assert error.value.field == "gain_legs"
    with pytest.raises(ConfigError):
        ControllerConfig.from_parameters({k: v for k, v in values.items() if k != "damping"})


def test_reference_and_step_inputs_are_validated(controller: WholeBodyController) -> None:
    good = standing_reference(0.0)
    with pytest.raises(InputError):
        replace(good, com_position_m=np.array([0.0, np.inf, 0.7]))
    with pytest.raises(InputError):
        replace(good, pelvis_orientation_xyzw=np.array([0.0, 0.0, 0.0, 2.0]))
    with pytest.raises(InputError):
        replace(good, in_contact={"lf": True})
    with pytest.raises(InputError):
        controller.step(float("nan"), good)
    with pytest.raises(InputError):
        controller.reset(np.zeros(5))


def test_a_restarted_controller_joins_the_planners_frame_once(controller: WholeBodyController) -> None:
    """A controller restarted in a running graph starts its base state and model at the standing pose; the planner
    plans where the robot is (here 0.4 m ahead and 3 cm to the side). The first tracked reference with measurements
    moves the odometry and the model there together: the joints (the command) stay, no foot is dragged, and the
    alignment to the measured feet does not pull the model back."""
    joints_before = controller.model_configuration[7:].copy()
    shift = np.array([0.4, 0.03, 0.0])
    for k in range(120):
        reference = standing_reference(k * DT)
        reference = replace(reference, com_position_m=reference.com_position_m + shift,
                            foot_position_m={leg: p + shift for leg, p in reference.foot_position_m.items()})
        command = controller.step(k * DT, reference, *standing_measurement(k * DT))
    assert controller.frame_joins == 1
    assert controller.last_frame_shift_m == pytest.approx(float(np.linalg.norm(shift)), abs=1e-3)
    assert controller.stats.alignment_offset_m < 1e-3
    np.testing.assert_allclose(controller.measured_base_state.pelvis_position_m[:2],
                               load_robot_model().q_standing[:2] + shift[:2], atol=2e-3)
    np.testing.assert_allclose(command.position_rad, joints_before, atol=2e-3)
    start = foot_positions(load_robot_model(), load_robot_model().model.createData(), load_robot_model().q_standing)
    for leg, point in model_feet(controller).items():
        np.testing.assert_allclose(point, start[leg] + shift, atol=2e-3)


def test_without_measurements_the_frame_is_not_joined(controller: WholeBodyController) -> None:
    for k in range(5):
        controller.step(k * DT, standing_reference(k * DT))
    assert controller.frame_joins == 0


def test_the_model_is_moved_onto_the_measured_stance_feet(controller: WholeBodyController,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    # the base state says the stance feet are where the model has them, moved by 3 cm, -2 cm and 0.05 rad
    robot = load_robot_model()
    held = np.array([model_feet(controller)[leg] for leg in LEG_KEYS])
    centre = held[:, :2].mean(axis=0)
    yaw, shift = 0.05, np.array([0.03, -0.02])
    c, s = np.cos(yaw), np.sin(yaw)
    real = held.copy()
    real[:, :2] = (held[:, :2] - centre) @ np.array([[c, -s], [s, c]]).T + centre + shift
    thresholds = ContactThresholds(120.0, 60.0, 0.0, 0.02, 0.0)
    state = BaseStateEstimator(thresholds, robot).step(*standing_measurement(0.0))
    # the first tick joins the planner's frame (the standing reference: no shift), then the feet are seen moved
    monkeypatch.setattr(controller._base_state, "step",
                        lambda joints, imu:
                        state if joints.stamp_s == 0.0 else replace(state, anchor_m=real))
    gain = controller.config.alignment_gain
    ticks = 100
    for k in range(ticks):
        controller.step(k * DT, standing_reference(k * DT), *standing_measurement(k * DT))
    moved = 1.0 - (1.0 - gain * DT) ** ticks  # each tick moves the model that share of what is left
    feet = model_feet(controller)
    for i, leg in enumerate(LEG_KEYS):
        expected = held[i, :2] + moved * (real[i, :2] - held[i, :2])
        np.testing.assert_allclose(feet[leg][:2], expected, atol=2e-3)  # the IK held its feet on the moved points
        assert feet[leg][2] == pytest.approx(held[i, 2], abs=1e-3)
    # the references are the world's: CoM and heading stay where the planner wants them, over the moved feet
    base_yaw = pin.log3(pin.XYZQUATToSE3(controller.model_configuration[:7]).rotation)[2]
    assert base_yaw == pytest.approx(0.0, abs=2e-3)
    np.testing.assert_allclose(model_com(controller), standing_reference(0.0).com_position_m, atol=2e-3)
    assert controller.stats.alignment_offset_m == pytest.approx((1.0 - moved) * np.linalg.norm(shift), abs=2e-3)
    assert controller.stats.alignment_yaw_rad == pytest.approx((1.0 - moved) * yaw, abs=2e-3)


def test_without_measurements_or_alignment_gain_the_model_runs_open_loop(controller: WholeBodyController) -> None:
    for k in range(20):
        controller.step(k * DT, standing_reference(k * DT))
    assert controller.stats.alignment_offset_m == 0.0
    open_loop = WholeBodyController(replace(default_config(), alignment_gain=0.0), load_robot_model())
    joints, imu = standing_measurement(0.0)
    open_loop.step(0.0, standing_reference(0.0), joints, replace(imu, stamp_s=-1.0))  # stale IMU: refused, counted
    assert open_loop.stats.base_state_rejections == 1 and "stale" in open_loop.last_base_state_error


def test_touchdowns_are_counted_with_the_measured_knee_bend(controller: WholeBodyController) -> None:
    robot = load_robot_model()
    base = standing_reference(0.0)
    knee = robot.joint_names.index("knee_pitch_1")  # lf
    swinging = {leg: leg != "lf" for leg in LEG_KEYS}
    for k, (contact, knee_rad) in enumerate([(swinging, None), (base.in_contact, 0.35),  # lands straight
                                             (base.in_contact, 0.35), (swinging, None), (base.in_contact, None)]):
        joints, imu = standing_measurement(k * DT)
        if knee_rad is not None:
            position = joints.position_rad.copy()
            position[knee] = knee_rad
            joints = replace(joints, position_rad=position)
        controller.step(k * DT, replace(base, stamp_s=k * DT, in_contact=contact), joints, imu)
    stats = controller.stats
    assert stats.touchdowns == 2  # a foot staying down is not a new touchdown
    assert stats.straight_touchdowns == 1  # 0.35 rad: within 0.4 rad of straight, though past the IK's 0.1 rad bound
    assert stats.min_touchdown_knee_bend_rad == pytest.approx(0.35)
    standing_bend = abs(float(robot.q_standing[7 + robot.joint_index("knee_pitch_1")]))
    front, hind = stats.front_knees, stats.hind_knees
    assert (front.touchdowns, front.straight, hind.touchdowns, hind.straight) == (2, 1, 0, 0)
    assert front.min_rad == pytest.approx(0.35) and front.median_rad == pytest.approx((0.35 + standing_bend) / 2)
    assert front.min_rad < front.p10_rad < front.median_rad and math.isnan(hind.median_rad)


@pytest.mark.parametrize("sway_damping", [0.0, 0.5])
def test_the_com_moves_against_the_measured_sway(sway_damping: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """The base state measures the CoM moving at v (the model commands none): the model's CoM velocity is
    -sway_damping v in x, y (the body's sway on the compliant legs is damped), nothing in z."""
    robot = load_robot_model()
    controller = WholeBodyController(replace(default_config(), sway_damping=sway_damping), robot)
    thresholds = ContactThresholds(120.0, 60.0, 0.0, 0.02, 0.0)
    state = BaseStateEstimator(thresholds, robot).step(*standing_measurement(0.0))
    sway = np.array([0.04, -0.03, 0.02])
    monkeypatch.setattr(controller._base_state, "step",
                        lambda joints, imu:
                        state if joints.stamp_s == 0.0 else replace(state, com_velocity_mps=sway))
    for k in range(2):
        controller.step(k * DT, standing_reference(k * DT), *standing_measurement(k * DT))
    solution = controller.last_solution
    assert solution is not None
    commanded = solution.j1[:3] @ solution.dq2
    np.testing.assert_allclose(commanded, [-sway_damping * sway[0], -sway_damping * sway[1], 0.0], atol=2e-3)


@pytest.mark.parametrize("gain", [0.0, 1.5])
def test_the_com_moves_after_a_cop_that_runs_ahead_of_the_plan(gain: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """The base state's forces move its CoP forward (the hind feet unload) while the plan stands: the CoM reference
    moves forward at zmp_feedback_gain x the CoP's (high-passed) lead, nothing in z; off at 0."""
    robot = load_robot_model()
    controller = WholeBodyController(replace(default_config(), sway_damping=0.0, zmp_feedback_gain=gain), robot)
    thresholds = ContactThresholds(120.0, 60.0, 0.0, 0.02, 0.0)
    state = BaseStateEstimator(thresholds, robot).step(*standing_measurement(0.0))
    leaning = state.contact_force_n.copy()
    leaning[:2, 2] *= 1.3  # lf, rf
    leaning[2:, 2] *= 0.7  # lh, rh
    monkeypatch.setattr(controller._base_state, "step",
                        lambda joints, imu: state if joints.stamp_s == 0.0 else replace(state, contact_force_n=leaning))
    for k in range(2):
        controller.step(k * DT, standing_reference(k * DT), *standing_measurement(k * DT))
    solution = controller.last_solution
    assert solution is not None
    commanded = solution.j1[:3] @ solution.dq2
    lead, offset = controller._zmp_feedback.error_m, controller._zmp_feedback.offset_m
    if gain:
        assert lead[0] > 0.05  # the CoP well ahead of the plan's ZMP
    else:
        assert not lead.any()  # not even computed
    # the reference moved by the offset, at its rate: v_ref + rate + K offset (the plan stands)
    expected = gain * lead + controller.config.gain_com * offset[:2]
    np.testing.assert_allclose(commanded, [*expected, 0.0], atol=2e-3)


def test_the_odometry_parameters_reach_the_base_state(controller: WholeBodyController) -> None:
    assert controller._base_state.thresholds.odometry_full_load_n == controller.config.odometry_full_load_n
    controller.set_config(replace(controller.config, odometry_full_load_n=123.0))
    assert controller._base_state.thresholds.odometry_full_load_n == 123.0


def test_a_landing_is_counted_with_the_knee_when_the_base_state_has_the_foot_loaded_again(
    controller: WholeBodyController,
) -> None:
    """The knee at the planned touchdown says nothing of a foot still in the air then: the landing is when the base
    state has the foot loaded again after it lifted in its planned swing (here late: after the planned instant)."""
    robot = load_robot_model()
    base = standing_reference(0.0)
    joints, imu = standing_measurement(0.0)
    controller.step(0.0, base, joints, imu)
    measured = controller.measured_base_state
    assert measured is not None
    knee = robot.joint_names.index("knee_pitch_1")  # lf
    swinging = {leg: leg != "lf" for leg in LEG_KEYS}
    up = np.array([leg != "lf" for leg in LEG_KEYS])
    down = np.ones(4, dtype=bool)
    # (planned contact, measured stance, lf knee, ticks): loaded in the planned swing, unloaded 25 ms and touching
    # again (a lift-off drag: not a landing), lifted, planned touchdown while still up, loaded at 0.12 rad a tick
    # later, then stays loaded; next swing: lands early at 0.7 rad, bounces, lands again
    lifted = round(LIFTED_AFTER_S / DT)
    for contact, stance, knee_rad, ticks in ((swinging, down, 1.0, 1), (swinging, up, 0.3, 5),
                                             (swinging, down, 0.19, 2), (swinging, up, 0.5, lifted),
                                             (base.in_contact, up, 0.4, 1), (base.in_contact, down, 0.12, 1),
                                             (base.in_contact, down, 0.6, 1), (swinging, up, 0.9, lifted),
                                             (swinging, down, 0.7, 1), (swinging, up, 0.8, 3),
                                             (swinging, down, 0.75, 1), (base.in_contact, down, 0.75, 1)):
        position = joints.position_rad.copy()
        position[knee] = knee_rad
        for _ in range(ticks):
            controller._count_landings(contact, replace(measured, in_stance=stance),
                                       replace(joints, position_rad=position))
    landing = controller._landing_knees[True]
    assert (landing.touchdowns, landing.straight) == (2, 1) and landing.min_rad == pytest.approx(0.12)
    assert landing.median_rad == pytest.approx((0.12 + 0.7) / 2)  # the bounce's second landing is not counted
    assert controller._landing_knees[False].touchdowns == 0


def test_rate_limited_moves_at_most_the_rate_and_stops_at_the_goal() -> None:
    assert rate_limited(0.0, 0.02, 0.04, DT) == pytest.approx((0.0002, 0.04))
    assert rate_limited(0.0199, 0.02, 0.04, DT) == pytest.approx((0.02, 0.02))
    assert rate_limited(0.02, 0.0, 0.04, DT) == pytest.approx((0.0198, -0.04))
    assert rate_limited(0.01, 0.01, 0.04, DT) == (0.01, 0.0)


def loading_as_told(controller: WholeBodyController, monkeypatch: pytest.MonkeyPatch, leg: str = "lf"
                    ) -> dict[str, bool]:
    """The controller's base state as measured, but `leg` loaded or not as the returned dict's entry says."""
    loaded = {leg: True}
    original = controller._measure

    def measure(*args: object) -> object:
        measured = original(*args)  # type: ignore[arg-type]
        stance = measured.in_stance.copy()
        stance[LEG_KEYS.index(leg)] = loaded[leg]
        return replace(measured, in_stance=stance)

    monkeypatch.setattr(controller, "_measure", measure)
    return loaded


def test_the_com_target_is_lowered_while_a_front_foot_is_up_and_comes_back_once_it_is_loaded(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """front_swing_lowering_m 0.02 with a 0.5 s ramp: from lf's planned lift-off the CoM target sinks 4 cm/s below
    the planner's (its velocity too) to 2 cm; with front_landing_knee_rad it stays down past the planned touchdown
    while the base state has lf unloaded, and rises at the same rate once lf is loaded; a hind swing does not lower."""
    config = replace(default_config(), front_landing_knee_rad=0.4, front_swing_lowering_m=0.02,
                     front_swing_lowering_ramp_s=0.5, alignment_gain=0.0)
    controller = WholeBodyController(config, load_robot_model())
    joints, imu = standing_measurement(0.0)
    controller.step(0.0, standing_reference(0.0), joints, imu)
    loaded = loading_as_told(controller, monkeypatch)
    base = standing_reference(0.0)
    targets = []
    for k in range(1, 501):  # lf: planned swing 1.0 s (lifted after 0.05 s), down but unloaded 0.3 s, then loaded
        t = k * DT
        loaded["lf"] = k < 10 or k >= 260
        in_contact = {leg: leg != "lf" for leg in LEG_KEYS} if k < 200 else base.in_contact
        if k >= 400:  # then rh swings
            in_contact = {leg: leg != "rh" for leg in LEG_KEYS}
        controller.step(t, replace(base, stamp_s=t, in_contact=in_contact), *standing_measurement(t))
        targets.append(controller._com_task._target_m.copy())
    below = np.array([base.com_position_m[2] - target[2] for target in targets])
    assert below[0] == pytest.approx(0.02 * DT / 0.5)
    assert below[49] == pytest.approx(0.01)
    np.testing.assert_allclose(below[99:260], 0.02, atol=1e-12)  # held past the planned touchdown until loaded
    # loaded at index 259: the tick after, the target rises (the landing is seen after the targets are set)
    assert below[260 + 49] == pytest.approx(0.01)
    np.testing.assert_allclose(below[260 + 99:], 0.0, atol=1e-12)  # and rh's swing (k >= 400) does not lower it
    assert controller._com_task._target_velocity[2] == pytest.approx(0.0)


@pytest.mark.parametrize("front_landing_knee_rad", [0.0, 0.4])
def test_a_front_knee_is_kept_bent_until_the_foot_is_loaded_and_the_foot_is_then_held_where_it_landed(
    front_landing_knee_rad: float, monkeypatch: pytest.MonkeyPatch,
) -> None:
    """lf swings to a foothold 0.25 m ahead on the ground, beyond the leg's reach from the standing pelvis. Off, the
    IK straightens the knee to its 0.1 rad bound and the touchdown holds the foothold. At 0.4 rad the knee stays that
    bent through the swing and past the planned touchdown while the base state has the foot unloaded; once loaded the
    foot is held where the model has it (short of the foothold, counted), not pushed on."""
    robot = load_robot_model()
    # alignment off: the measured robot stands still while the model swings, and would be moved onto it
    config = replace(default_config(), front_landing_knee_rad=front_landing_knee_rad, alignment_gain=0.0)
    controller = WholeBodyController(config, robot)
    joints, imu = standing_measurement(0.0)
    controller.step(0.0, standing_reference(0.0), joints, imu)
    standing = controller.measured_base_state
    assert standing is not None
    loaded = loading_as_told(controller, monkeypatch)
    knee = 7 + robot.joint_index("knee_pitch_1")
    base = standing_reference(0.0)
    foothold = model_feet(controller)["lf"] + np.array([0.25, 0.0, 0.0])
    swinging = {leg: leg != "lf" for leg in LEG_KEYS}
    positions = dict(base.foot_position_m) | {"lf": foothold}
    bends = []
    for k in range(1, 401):  # 1.5 s swing (lifted after 0.05 s), 0.25 s down but unloaded, then loaded
        t = k * DT
        loaded["lf"] = k < 10 or k >= 350
        joints, imu = standing_measurement(t)
        controller.step(t, replace(base, stamp_s=t, foot_position_m=positions,
                                   in_contact=base.in_contact if k >= 300 else swinging), joints, imu)
        bends.append(abs(float(controller.model_configuration[knee])))
        if k == 349:
            before_load = model_feet(controller)["lf"]
    stats = controller.stats
    if front_landing_knee_rad == 0.0:
        assert min(bends) == pytest.approx(0.1, abs=1e-3) and stats.touchdowns_shortened == 0
        return
    assert min(bends[:349]) >= 0.4 - 1e-6  # in the swing and while down but unloaded
    assert stats.touchdowns_shortened == 1 and stats.front_landing_knees.touchdowns == 1
    held = controller._stance_point_m["lf"]
    assert held is not None
    assert stats.last_shortening_m == pytest.approx(float(np.linalg.norm(foothold[:2] - before_load[:2])), abs=5e-3)
    assert stats.last_shortening_m > 0.05
    # the stance target: where it landed in the plane (at the foothold's height: the loaded real foot is on the
    # ground), not the foothold it would be pushed on to
    np.testing.assert_allclose(held, [*before_load[:2], foothold[2]], atol=5e-3)


def test_the_stance_feet_errors_show_a_stance_foot_the_com_task_pulls_out_of_reach() -> None:
    """Standing, every held stance foot is on its point. A CoM reference 15 cm back and 10 cm right of standing takes
    the pelvis beyond lf's reach: the CoM task (level 1) pulls lf's held foot up (the error's z < 0: the foot above
    its point) 4 cm while the other three stay within 0.5 cm of their heights; a swing foot has no stance error."""
    controller = WholeBodyController(replace(default_config(), alignment_gain=0.0), load_robot_model())
    base = standing_reference(0.0)
    controller.step(0.0, base, *standing_measurement(0.0))
    errors = controller.stance_foot_errors_m
    assert set(errors) == set(LEG_KEYS) and max(float(np.linalg.norm(e)) for e in errors.values()) < 1e-3
    reference = replace(base, com_position_m=base.com_position_m + np.array([-0.15, -0.10, 0.0]))
    for k in range(1, 201):
        t = k * DT
        controller.step(t, replace(reference, stamp_s=t), *standing_measurement(t))
    errors = controller.stance_foot_errors_m
    assert errors["lf"][2] < -0.03
    assert all(abs(errors[leg][2]) < 0.005 for leg in ("rf", "lh", "rh"))  # (they slide in the plane, up to 6 cm)
    swinging = {leg: leg != "rh" for leg in LEG_KEYS}
    controller.step(1.005, replace(reference, stamp_s=1.005, in_contact=swinging), *standing_measurement(1.005))
    assert set(controller.stance_foot_errors_m) == {"lf", "rf", "lh"}


@pytest.mark.parametrize(("early_landing_height_m", "loaded_again_at_s", "held"), [
    (0.05, 0.76, True),  # coming down, 4.2 cm above the lift-off height: held where it landed
    (0.0, 0.76, False),  # off: dragged on along the rest of its swing to the foothold
    (0.05, 0.65, False),  # coming down, 7.5 cm up: a scuff, swings on
    (0.05, 0.15, False),  # going up, right after it lifted: a scuff
])
def test_a_foot_loaded_again_late_in_its_swing_is_held_where_it_landed_not_dragged_on(
    early_landing_height_m: float, loaded_again_at_s: float, held: bool, monkeypatch: pytest.MonkeyPatch,
) -> None:
    """lh swings 1.0 s to a foothold 0.15 m ahead (apex 9 cm). Loaded again (the base state) 0.24 s before its
    planned touchdown, in the swing's last part, the foot is held in the plane where the model has it from then on
    (short of the foothold, counted), its height still coming down with the swing and then held at the foothold's;
    with the option off, or loaded earlier in the swing (a scuff: it is unloaded again 15 ms later), the foot goes
    on to the foothold."""
    robot = load_robot_model()
    # alignment off: the measured robot stands still while the model swings, and would be moved onto it
    config = replace(default_config(), early_landing_height_m=early_landing_height_m, alignment_gain=0.0)
    controller = WholeBodyController(config, robot)
    joints, imu = standing_measurement(0.0)
    controller.step(0.0, standing_reference(0.0), joints, imu)
    loaded = loading_as_told(controller, monkeypatch, "lh")
    base = standing_reference(0.0)
    start = model_feet(controller)["lh"]
    foothold = start + np.array([0.15, 0.0, 0.0])
    swing = SwingTrajectory("lh", 0.0, 1.0, start, foothold, float(start[2]) + 0.09)
    landing_tick = round(loaded_again_at_s / DT)
    for k in range(1, 301):  # planned swing 0.0-1.0 s, then stance
        t = k * DT
        scuff = not held and landing_tick <= k < landing_tick + 3
        loaded["lh"] = k < 10 or (k >= landing_tick if held else scuff or k >= 200)
        position, velocity, _ = swing.state(min(t, 1.0))  # held at the foothold after the touchdown (v = 0)
        reference = replace(base, stamp_s=t, foot_position_m=dict(base.foot_position_m) | {"lh": position},
                            foot_velocity_mps=dict(base.foot_velocity_mps) | {"lh": velocity},
                            in_contact={leg: leg != "lh" or t >= 1.0 for leg in LEG_KEYS})
        controller.step(t, reference, *standing_measurement(t))
        if k == landing_tick:
            landed = model_feet(controller)["lh"]
    feet = model_feet(controller)
    stats = controller.stats
    if not held:
        np.testing.assert_allclose(feet["lh"], foothold, atol=2e-3)
        assert stats.early_landings_held == 0
        return
    assert np.linalg.norm(foothold[:2] - landed[:2]) > 0.01  # it landed short (the model's foot 1.4 cm)
    np.testing.assert_allclose(feet["lh"][:2], landed[:2], atol=2e-3)
    assert feet["lh"][2] == pytest.approx(foothold[2], abs=2e-3)
    assert stats.early_landings_held == 1
    assert stats.last_early_landing_m == pytest.approx(float(np.linalg.norm(foothold[:2] - landed[:2])), abs=2e-3)
    assert stats.touchdowns_shortened == 0  # a hind foot: the front feet's count
