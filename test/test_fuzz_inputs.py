"""Fuzz of every node's inputs at the converter and core level (no DDS): thousands of random, malformed and extreme
messages per node through exactly the calls its subscription callbacks make (serialised, through the raw-path
converters of ros/from_msg.py it subscribes with, then the core), with
the numbers of the same outputs as the node writes them (ros/to_msg.py). Property: each input is either rejected with
InputError (counted) or accepted, and then every float the node would publish is finite, and no arithmetic on
the way overflowed (numpy's warning is an error here); anything else (another
exception, a crash of pinocchio, proxsuite or MuJoCo, a NaN) fails. The counts are printed at the end (README,
"Faults")."""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import pytest
from fuzz_messages import (
    INT32,
    UINT32,
    RawInputs,
    Tally,
    float_array,
    imu_msgs,
    joint_names,
    joint_state_msgs,
    non_finite_numbers,
    reference_msgs,
    set_stamp,
    stamp_after,
)
from geometry_msgs.msg import Point, PointStamped, Twist, Vector3Stamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import UInt8MultiArray

from centauro_payload_walk.contract import FOOT_KEYS, topic
from centauro_payload_walk.controller.whole_body_controller import ARM_TARGET_JOINTS
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

_UNSTABLE = (mujoco.mjtWarning.mjWARN_BADCTRL, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
             mujoco.mjtWarning.mjWARN_BADQACC)
CASES = int(os.environ.get("FUZZ_CASES", "600"))  # per test (CI); each case is a sequence of 1-6 messages
FUZZ = settings(max_examples=CASES, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
TALLY = Tally()
# A value whose arithmetic overflows reaches neither a core nor a converter's own check (a huge finite value is
# refused with its reason, from_msg.MAX_ABS_VALUE); numpy's warning fails the case. Before, 1e308 joint efforts
# overflowed in the estimator's contact-force least squares (its result refused only afterwards).
pytestmark = pytest.mark.filterwarnings("error:overflow encountered:RuntimeWarning")


@dataclass(repr=False)
class Standing:
    """A standing robot with 2 x 10 kg after 0.5 s of the closed loop: the cores and real messages to break."""

    runner: HeadlessRunner
    joint_state: JointState
    imu: Imu
    reference: Any  # MultiDOFJointTrajectory of the planner
    stamp_s: float
    raw: dict[str, RawInputs]  # per node: its raw-path converters, kept over all cases as a node keeps them

    def __repr__(self) -> str:
        return f"Standing(at {self.stamp_s} s)"


@pytest.fixture(scope="module")
def standing() -> Iterator[Standing]:
    runner = HeadlessRunner(RunConfig(load_scenario("test-1"), duration_s=1.0))
    for _ in range(100):
        runner.tick()
    sim = runner.sim
    joints = sim.joint_state()
    plan = runner.planner.step(sim.time_s, None, None, joints.position_rad, None)
    known = frozenset(runner.robot.joint_names)
    raw = {node: RawInputs(known) for node in ("com_estimator", "com_planner", "whole_body_controller", "sim_bridge")}
    yield Standing(runner, to_msg.joint_state(joints), to_msg.imu(sim.imu(), topic("imu").frame),
                   to_msg.planner_reference(plan), sim.time_s, raw)
    print("\n" + TALLY.table())
    for (node, reason), count in sorted(TALLY.reasons.items()):
        print(f"  {node:22s} {count:6d}  {reason}")


def _step(node: str, what: str, function: Any, *args: Any) -> Any:
    """`function(*args)`; an InputError is a counted rejection (None), anything else raises."""
    try:
        return function(*args)
    except InputError as err:
        TALLY.reject(node, what, str(err))
        return None


def _accept(node: str, *messages: Any) -> None:
    bad = [non_finite_numbers(m) for m in messages]
    assert not any(bad), f"{node} would publish non-finite values {bad}"
    TALLY.accept(node)


def _xyz(draw: Any, base: tuple[float, float, float]) -> tuple[float, float, float]:
    values = (draw(float_array(base)) + list(base))[:3]
    return float(values[0]), float(values[1]), float(values[2])


@given(data=st.data())
@FUZZ
def test_estimator_inputs(standing: Standing, data: st.DataObject) -> None:
    """/joint_states and /imu/data in any order and shape -> com_estimator's step and all its outputs."""
    runner, node = standing.runner, "com_estimator"
    runner.estimator.reset()
    raw = standing.raw[node]
    t, imu = standing.stamp_s, None
    for _ in range(data.draw(st.integers(1, 6))):
        if data.draw(st.booleans()):
            imu = _step(node, "imu", raw.imu, data.draw(imu_msgs(standing.imu, t))) or imu
            continue
        msg = data.draw(joint_state_msgs(standing.joint_state, t))
        joints = _step(node, "joint_states", raw.joint_state, msg)
        if joints is None or imu is None:
            continue
        t = max(t, joints.stamp_s)
        estimate = _step(node, "estimator_step", runner.estimator.step, joints, imu)
        if estimate is not None:
            payload = runner.payload_id.step(estimate)
            _accept(node, *to_msg.com_estimate_values(estimate).values(),
                    *([] if payload is None else to_msg.payload_estimate_values(payload).values()))


@given(data=st.data())
@FUZZ
def test_planner_inputs(standing: Standing, data: st.DataObject) -> None:
    """/cmd_vel, the estimator's offset, CoM and odometry, /joint_states, the raw /joint_command stamp ->
    com_planner's step and its reference."""
    runner, node = standing.runner, "com_planner"
    runner.planner.reset()
    names = runner.robot.joint_names
    decoders = standing.raw[node]
    t = standing.stamp_s
    command = offset = pelvis = None
    for _ in range(data.draw(st.integers(1, 6))):
        kind = data.draw(st.sampled_from(["cmd_vel", "com_offset", "est_com", "base_odom", "joint_command",
                                          "joint_states", "joint_states"]))
        if kind == "cmd_vel":
            twist = Twist()
            twist.linear.x, twist.linear.y, twist.linear.z = _xyz(data.draw, (0.05, 0.0, 0.0))
            twist.angular.x, twist.angular.y, twist.angular.z = _xyz(data.draw, (0.0, 0.0, 0.0))
            command = _step(node, kind, from_msg.velocity_command, twist, t) or command
        elif kind == "com_offset":
            msg = Vector3Stamped()
            msg.vector.x, msg.vector.y, msg.vector.z = _xyz(data.draw, (-0.08, 0.0, 0.0))
            vector = _step(node, kind, from_msg.vector3, msg.vector)
            offset = offset if vector is None else vector[:2]
        elif kind == "est_com":
            point = PointStamped(point=Point())
            point.point.x, point.point.y, point.point.z = _xyz(data.draw, (0.0, 0.0, 0.7))
            _step(node, kind, from_msg.vector3, point.point)
        elif kind == "base_odom":
            odom = Odometry()
            odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = _xyz(
                data.draw, (0.0, 0.0, 0.9))
            q = [*data.draw(float_array([0.0, 0.0, 0.0, 1.0])), 0.0, 0.0, 0.0, 1.0][:4]
            o = odom.pose.pose.orientation
            o.x, o.y, o.z, o.w = (float(v) for v in q)
            pose = _step(node, kind, from_msg.pose, odom.pose.pose)
            pelvis = pelvis if pose is None else pose
        elif kind == "joint_command":
            raw = data.draw(st.one_of(st.binary(max_size=40),
                                      st.tuples(INT32, UINT32).map(lambda s: _cdr_header(*s))))
            _step(node, kind, from_msg.header_stamp_s, raw)
        else:
            msg = data.draw(joint_state_msgs(standing.joint_state, t))
            positions = _step(node, kind, lambda m: from_msg.joint_positions(decoders.joint_state(m), names), msg)
            if positions is None:
                continue
            stamp = from_msg.stamp_s(msg.header.stamp)
            t = max(t, stamp)
            reference = _step(node, "planner_step",
                              runner.planner.step, stamp, command, offset, positions, pelvis)
            if reference is not None:
                _accept(node, to_msg.planner_reference_values(reference),
                        to_msg.planner_markers(reference, "world"))


def _set_arm_goal(controller: Any, goal: JointState, arm: frozenset[str]) -> None:
    """As the controller node's ~/arm_reference callback."""
    target = from_msg.joint_state(goal, arm)
    controller.set_arm_target(target.names, target.position_rad)


def _cdr_header(sec: int, nanosec: int) -> bytes:
    return bytes([0, 1, 0, 0]) + sec.to_bytes(4, "little", signed=True) + nanosec.to_bytes(4, "little")


@given(data=st.data())
@FUZZ
def test_controller_inputs(standing: Standing, data: st.DataObject) -> None:
    """The planner's reference and contacts, arm goals, /imu/data, /joint_states -> whole_body_controller's step
    and its joint command."""
    runner, node = standing.runner, "whole_body_controller"
    raw = standing.raw[node]
    arm = frozenset(ARM_TARGET_JOINTS)
    order = {name: i for i, name in enumerate(runner.robot.joint_names)}
    positions = np.empty(len(order))
    positions[[order[n] for n in standing.joint_state.name]] = standing.joint_state.position
    runner.controller.reset(positions)  # as the node does on its first joint state
    t, contacts, reference = standing.stamp_s, None, None
    for _ in range(data.draw(st.integers(1, 6))):
        kind = data.draw(st.sampled_from(["reference", "reference", "contacts", "arm_reference", "imu",
                                          "joint_states", "joint_states"]))
        if kind == "reference":
            msg = data.draw(reference_msgs(standing.reference, t))
            reference = _step(node, kind, raw.reference, msg, contacts) or reference
        elif kind == "contacts":
            flags = UInt8MultiArray(data=data.draw(st.lists(st.integers(0, 255), max_size=6)))
            contacts = _step(node, kind, from_msg.contact_flags, flags) or contacts
        elif kind == "arm_reference":
            goal = JointState(name=data.draw(joint_names(list(ARM_TARGET_JOINTS))))
            goal.position = data.draw(float_array([0.3] * len(ARM_TARGET_JOINTS)))
            _step(node, kind, _set_arm_goal, runner.controller, goal, arm)
        elif kind == "imu":
            _step(node, kind, raw.imu, data.draw(imu_msgs(standing.imu, t)))
        else:
            msg = data.draw(joint_state_msgs(standing.joint_state, t))
            joints = _step(node, kind, raw.joint_state, msg)
            if joints is None:
                continue
            t = max(t, joints.stamp_s)
            command = _step(node, "controller_step", runner.controller.step, joints.stamp_s, reference)
            if command is not None:
                _accept(node, command.position_rad, command.velocity_radps)


@given(data=st.data())
@FUZZ
def test_bridge_inputs(standing: Standing, data: st.DataObject) -> None:
    """/joint_command of any shape -> the simulator's next tick and every sensor it publishes."""
    runner, node = standing.runner, "sim_bridge"
    sim = runner.sim
    raw = standing.raw[node]
    base = standing.joint_state
    for _ in range(data.draw(st.integers(1, 3))):
        msg = JointState(name=data.draw(joint_names(list(base.name))))
        set_stamp(msg.header, data.draw(stamp_after(sim.time_s)))
        msg.position = data.draw(float_array(list(base.position)))
        msg.velocity = data.draw(float_array([0.0] * len(base.position)))
        command = _step(node, "joint_command", raw.joint_command, msg)
        if command is not None:
            _step(node, "joint_command", sim.apply, command)
        before_s = sim.time_s
        sim.step()
        unstable = {w.name: sim.data.warning[int(w)].number for w in _UNSTABLE if sim.data.warning[int(w)].number}
        assert not unstable, f"MuJoCo reset the world ({unstable}) after {msg}"  # it does so on a huge control
        assert sim.time_s > before_s
        truth = sim.ground_truth()
        _accept(node, to_msg.joint_state(sim.joint_state()), to_msg.imu(sim.imu(), "imu"),
                truth.pelvis_position_m, truth.com_m)
        if sim.time_s > standing.stamp_s + 2.0 or not math.isfinite(truth.pelvis_position_m[2]):
            sim.reset()  # a robot thrown over by wild commands: stand it up again for the next cases


def _outcome(convert: Any, *args: Any) -> Any:
    try:
        return convert(*args)
    except InputError as err:
        return err


def _same(raw: Any, typed: Any) -> bool:
    """Both rejected, or both accepted with equal values (NaN equal to NaN: the cores decide about those)."""
    if isinstance(typed, InputError) or isinstance(raw, InputError):
        return isinstance(typed, InputError) and isinstance(raw, InputError)
    for name in typed.__dataclass_fields__:
        a, b = getattr(raw, name), getattr(typed, name)
        if isinstance(b, dict):
            same = a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in b)
        elif isinstance(b, np.ndarray):
            same = a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
        else:
            same = a == b
        if not same:
            return False
    return True


def test_raw_paths_agree_with_the_typed_converters(standing: Standing) -> None:
    """The raw paths the nodes subscribe with (bytes read straight with the last accepted layout, any other message
    deserialised) accept and reject exactly the messages the typed converters do, with the same values; most
    accepted messages had the layout learnt before, so their bytes were read directly."""
    known = frozenset(standing.runner.robot.joint_names)
    raw = RawInputs(known)  # kept over all cases, as a node keeps its converters
    tally = Tally()

    @given(data=st.data())
    @FUZZ
    def agree(data: st.DataObject) -> None:
        t = standing.stamp_s
        for _ in range(data.draw(st.integers(1, 6))):
            kind = data.draw(st.sampled_from(["joint_states", "joint_command", "imu", "reference", "reference"]))
            if kind == "joint_states":
                msg = data.draw(joint_state_msgs(standing.joint_state, t))
                pair = _outcome(raw.joint_state, msg), _outcome(from_msg.joint_state, msg, known)
            elif kind == "joint_command":
                msg = data.draw(joint_state_msgs(standing.joint_state, t))
                pair = _outcome(raw.joint_command, msg), _outcome(from_msg.joint_command, msg, known)
            elif kind == "imu":
                msg = data.draw(imu_msgs(standing.imu, t))
                pair = _outcome(raw.imu, msg), _outcome(from_msg.imu, msg)
            else:
                contacts = data.draw(st.sampled_from([None, dict.fromkeys(FOOT_KEYS, True),
                                                      {leg: leg != "lf" for leg in FOOT_KEYS}]))
                msg = data.draw(reference_msgs(standing.reference, t))
                pair = _outcome(raw.reference, msg, contacts), _outcome(from_msg.controller_reference, msg, contacts)
            assert _same(*pair), (kind, msg, pair)
            if isinstance(pair[1], InputError):
                tally.reject("raw = typed", kind, str(pair[1]))
            else:
                tally.accept("raw = typed")

    agree()
    accepted, rejected = tally.accepted["raw = typed"], tally.rejected["raw = typed"]
    print(f"\nraw = typed: {accepted} accepted, {rejected} rejected by both; {raw.fast_reads} read from the bytes")
    assert rejected > 0 and raw.fast_reads > 0.2 * accepted > 0
