"""The DDS slice of the fuzz: real nodes (in this process, spun by their own executors) get random, malformed and
extreme messages on their input topics from another node over real DDS, and random parameter sets through their
real parameter services. Properties: the node never dies; every message its converters reject (the raw-path ones it
subscribes with, fed the same messages in the same order: test/fuzz_messages.RawInputs) is counted by the
node (its `rejected_*` counters); nothing it publishes is NaN or inf; a refused parameter set says why and
changes nothing (atomic: none of it), an accepted one takes exactly the values sent. Counts printed at the end."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from fuzz_messages import (
    EXTREME_FLOATS,
    RawInputs,
    float_array,
    imu_msgs,
    joint_names,
    joint_state_msgs,
    non_finite_numbers,
    reference_msgs,
    set_stamp,
    stamp_after,
)
from geometry_msgs.msg import Twist, Vector3Stamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from centauro_payload_walk.contract import topic, topic_name
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.ros import from_msg, to_msg
from centauro_payload_walk.ros.com_estimator_node import ComEstimatorNode
from centauro_payload_walk.ros.com_planner_node import ComPlannerNode
from centauro_payload_walk.ros.whole_body_controller_node import WholeBodyControllerNode
from sim_bridge.bridge_node import SimBridgeNode
from sim_bridge.simulation import Simulation

MESSAGES = 60  # per node, over DDS
PARAMETER_SETS = 60  # per node, over the parameter services
SLICE = settings(deadline=None, database=None, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                        HealthCheck.data_too_large])
COUNTS: Counter[tuple[str, str]] = Counter()  # (node, what) -> count


@pytest.fixture(scope="module", autouse=True)
def _print_counts():  # type: ignore[no-untyped-def]
    yield
    print("\n| node | messages sent | rejected by the converters | counted by the node | parameter sets | "
          "refused (unchanged) | accepted (exact) |\n|---|---:|---:|---:|---:|---:|---:|")
    for node in sorted({n for n, _ in COUNTS}):
        print(f"| {node} | {COUNTS[node, 'sent']} | {COUNTS[node, 'expected']} | {COUNTS[node, 'counted']} | "
              f"{COUNTS[node, 'sets']} | {COUNTS[node, 'refused']} | {COUNTS[node, 'accepted']} |")


class Base:
    """Real messages of a robot standing with 2 x 10 kg (the simulator's first state), to be broken."""

    def __init__(self) -> None:
        robot = load_robot_model()
        sim = Simulation(robot=robot)
        sim.set_payload(10.0, 10.0)
        for _ in range(20):
            sim.step()
        self.joint_state = to_msg.joint_state(sim.joint_state())
        self.imu = to_msg.imu(sim.imu(), topic("imu").frame)
        self.stamp_s = sim.time_s
        self.joint_names = robot.joint_names
        from centauro_payload_walk.planner.com_planner import ComPlanner
        from centauro_payload_walk.planner.config import PlannerConfig
        from centauro_payload_walk.resources import parameter_defaults
        from centauro_payload_walk.terrain import Terrain

        planner = ComPlanner(PlannerConfig.from_parameters(parameter_defaults("com_planner")), robot, Terrain())
        positions = from_msg.joint_positions(from_msg.joint_state(self.joint_state), robot.joint_names)
        self.reference = to_msg.planner_reference(planner.step(self.stamp_s, None, None, positions, None))


@pytest.fixture(scope="module")
def base() -> Base:
    return Base()


# Per node: its input topics -> (message type, strategy of a message, the converter call that must accept it).
# Called once per node test: the raw converters start as the node's do, without a layout.
def _inputs(base: Base) -> dict[str, dict[str, tuple[type, Any, Callable[[Any], object]]]]:
    known = frozenset(base.joint_names)
    raw = {node: RawInputs(known) for node in ("com_estimator", "com_planner", "whole_body_controller", "sim_bridge")}
    t = base.stamp_s

    def joints(node: str) -> tuple[type, Any, Callable[[Any], object]]:
        return JointState, joint_state_msgs(base.joint_state, t), raw[node].joint_state

    def imu(node: str) -> tuple[type, Any, Callable[[Any], object]]:
        return Imu, imu_msgs(base.imu, t), raw[node].imu

    twist = st.tuples(float_array([0.05, 0.0, 0.0]), float_array([0.0, 0.0, 0.0])).map(_twist)
    offset = float_array([-0.08, 0.0, 0.0]).map(_vector3_stamped)
    command = st.builds(_joint_command, joint_names(list(base.joint_state.name)),
                        float_array(list(base.joint_state.position)), stamp_after(t))
    arm = st.builds(lambda names, values: JointState(name=names, position=values),
                    joint_names(["j_arm1_1", "j_arm1_2", "j_arm2_1"]), float_array([0.3, 0.2, 0.3]))
    return {
        "com_estimator": {"joint_states": joints("com_estimator"), "imu": imu("com_estimator")},
        "com_planner": {
            "cmd_vel": (Twist, twist, lambda m: from_msg.velocity_command(m, 0.0)),
            "est_com_offset": (Vector3Stamped, offset, lambda m: from_msg.vector3(m.vector)),
            "joint_states": (JointState, joint_state_msgs(base.joint_state, t),
                             lambda m: from_msg.joint_positions(raw["com_planner"].joint_state(m), base.joint_names)),
        },
        "whole_body_controller": {
            "planner_reference": (MultiDOFJointTrajectory, reference_msgs(base.reference, t),
                                  raw["whole_body_controller"].reference),
            "planner_contacts": (UInt8MultiArray, st.lists(st.integers(0, 255), max_size=6).map(
                lambda v: UInt8MultiArray(data=v)), from_msg.contact_flags),
            "arm_reference": (JointState, arm, lambda m: from_msg.joint_state(
                m, frozenset(("torso_yaw", *(f"j_arm{s}_{i}" for s in (1, 2) for i in range(1, 7)))))),
            "imu": imu("whole_body_controller"),
            "joint_states": joints("whole_body_controller"),
        },
        "sim_bridge": {"joint_command": (JointState, command, raw["sim_bridge"].joint_command)},
    }


def _twist(values: tuple[list[float], list[float]]) -> Twist:
    msg = Twist()
    (lx, ly, lz), (ax, ay, az) = ([*v, 0.0, 0.0, 0.0][:3] for v in values)
    msg.linear.x, msg.linear.y, msg.linear.z, msg.angular.x, msg.angular.y, msg.angular.z = lx, ly, lz, ax, ay, az
    return msg


def _vector3_stamped(values: list[float]) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.vector.x, msg.vector.y, msg.vector.z = [*values, 0.0, 0.0, 0.0][:3]
    return msg


def _joint_command(names: list[str], positions: list[float], stamp: tuple[int, int]) -> JointState:
    msg = JointState(name=names, position=positions)
    set_stamp(msg.header, stamp)
    return msg


# What each node publishes that must stay finite, and how the node counts its rejections.
OUTPUTS = {
    "com_estimator": ("est_com_offset", Vector3Stamped),
    "com_planner": ("planner_reference", MultiDOFJointTrajectory),
    "whole_body_controller": ("joint_command", JointState),
    "sim_bridge": ("joint_states", JointState),
}


def _make(name: str) -> Node:
    if name == "sim_bridge":
        return SimBridgeNode(parameter_overrides=[Parameter("lockstep_outputs", value=["joint_command"]),
                                                  Parameter("command_timeout", value=0.05)])
    return {"com_estimator": ComEstimatorNode, "com_planner": ComPlannerNode,
            "whole_body_controller": WholeBodyControllerNode}[name]()


def _rejected_inputs(node: Node) -> int:
    return int(node.diagnostics.stats.rejected_inputs)  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", list(OUTPUTS))
def test_node_survives_fuzzed_inputs_and_parameters(spinner, base: Base, name: str) -> None:  # type: ignore[no-untyped-def]
    node = spinner.add(_make(name))
    probe = spinner.add(Node(f"fuzz_probe_{name}"))
    inputs = _inputs(base)[name]
    publishers = {key: probe.create_publisher(msg_type, topic_name(key), 100) for key, (msg_type, _, _) in
                  inputs.items()}
    output_key, output_type = OUTPUTS[name]
    bad_outputs: list[list[float]] = []
    outputs = [0]

    def on_output(msg: Any) -> None:
        outputs[0] += 1
        bad = non_finite_numbers(msg)
        if bad:
            bad_outputs.append(bad)

    probe.create_subscription(output_type, topic_name(output_key), on_output, 100)
    statuses: list[DiagnosticArray] = []
    probe.create_subscription(DiagnosticArray, topic_name("diagnostics"), statuses.append, 50)
    spinner.wait_for(lambda: all(p.get_subscription_count() > 0 for p in publishers.values()), 20.0,
                     f"{name} subscribed")
    expected = [0]

    @given(key=st.sampled_from(sorted(inputs)), data=st.data())
    @settings(SLICE, max_examples=MESSAGES)
    def send(key: str, data: st.DataObject) -> None:
        _, strategy, convert = inputs[key]
        msg = data.draw(strategy)
        try:
            convert(msg)
        except InputError:
            expected[0] += 1
        before = _rejected_inputs(node)
        publishers[key].publish(msg)
        # wait for the node to have it (a rejection shows at once; an accepted message gets a moment)
        try:
            spinner.wait_for(lambda: _rejected_inputs(node) > before, 0.05, "")
        except AssertionError:
            pass

    send()
    spinner.wait_for(lambda: _rejected_inputs(node) >= expected[0], 10.0,
                     f"{name} counted {expected[0]} rejected messages")
    COUNTS[name, "sent"] += MESSAGES
    COUNTS[name, "expected"] += expected[0]
    COUNTS[name, "counted"] += _rejected_inputs(node)
    assert not bad_outputs, bad_outputs[:3]

    _fuzz_parameters(spinner, probe, name)
    assert not bad_outputs, bad_outputs[:3]
    spinner.wait_for(lambda: any(s.name == node.get_fully_qualified_name() for a in statuses for s in a.status),
                     10.0, f"{name} still reports on /diagnostics")


# rclpy's own, or the launcher's: changing them is not what a user retunes (use_sim_time would stop the simulator,
# which makes the clock, from stepping)
_NOT_FUZZED = {"use_sim_time", "start_type_description_service"}


def _fuzz_parameters(spinner, probe: Node, name: str) -> None:  # type: ignore[no-untyped-def]
    client = AsyncParameterClient(probe, name)
    assert client.wait_for_services(timeout_sec=10.0)
    listed = client.list_parameters()
    spinner.wait_for(listed.done, 10.0, "list parameters")
    names = sorted(set(listed.result().result.names) - _NOT_FUZZED)
    current = _get(spinner, client, names)
    initial = dict(current)  # what the values are drawn around (not the changing state: replayable cases)

    def value_for(current_value: Any) -> Any:
        return st.one_of(
            _near(current_value), st.booleans(), st.integers(-(2**40), 2**40), EXTREME_FLOATS,
            st.text(max_size=8), st.lists(st.floats(allow_nan=True), min_size=1, max_size=8),
            st.lists(st.integers(-100, 100), min_size=1, max_size=8), st.just(["a", "b"]))

    @given(data=st.data(), atomic=st.booleans())
    @settings(SLICE, max_examples=PARAMETER_SETS)
    def set_some(data: st.DataObject, atomic: bool) -> None:
        chosen = data.draw(st.lists(st.sampled_from([*names, "no_such_parameter"]), min_size=1, max_size=3,
                                    unique=True))
        values = {n: data.draw(value_for(initial.get(n))) for n in chosen}
        results = spinner.set_parameters(client, atomic=atomic, **values)
        after = _get(spinner, client, names)
        COUNTS[name, "sets"] += 1
        if atomic:
            outcomes = [(list(values), results[0])]
        else:
            outcomes = [([n], r) for n, r in zip(values, results)]
        for group, result in outcomes:
            if result.successful:
                COUNTS[name, "accepted"] += 1
                for n in group:
                    assert _same(after[n], values[n]), (n, values[n], after[n])
            else:
                COUNTS[name, "refused"] += 1
                assert result.reason, (group, values)
                for n in group:
                    if n in current:
                        assert _same(after[n], current[n]), (n, values[n], after[n], result.reason)
        current.update(after)

    set_some()


def _near(value: Any) -> st.SearchStrategy[Any]:
    """Values of the current one's type around it: most land inside the descriptor ranges."""
    if isinstance(value, bool):
        return st.booleans()
    if isinstance(value, int):
        return st.integers(value // 2 - 1, 2 * value + 1)
    if isinstance(value, float):
        return st.floats(min(0.5 * value, 2.0 * value), max(0.5 * value, 2.0 * value, 1e-3))
    if isinstance(value, list) and value and isinstance(value[0], float):
        return st.lists(st.floats(0.0, 2.0 * max(abs(v) for v in value) + 1e-3), min_size=len(value),
                        max_size=len(value))
    return st.nothing() if value is None else st.just(value)


def _get(spinner, client: AsyncParameterClient, names: list[str]) -> dict[str, Any]:  # type: ignore[no-untyped-def]
    future = client.get_parameters(names)
    spinner.wait_for(future.done, 10.0, "get parameters")
    values = future.result().values
    return {n: parameter_value_to_python(v) for n, v in zip(names, values) if v.type != ParameterType.PARAMETER_NOT_SET}


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if hasattr(a, "__len__") and not isinstance(a, str):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b and type(a) is type(b)
