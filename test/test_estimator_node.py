"""com_estimator node over real DDS: outputs, dropped bad input (NaN, wrong length, stale), parameters, reset."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import InertiaStamped, PointStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from test_estimator_core import static_measurement, with_hand_payloads

from centauro_payload_walk.contract import FOOT_KEYS, service_name, topic, topic_name
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.ros import to_msg
from centauro_payload_walk.ros.com_estimator_node import ComEstimatorNode

OUTPUT_TYPES: dict[str, Any] = {
    "est_com": PointStamped,
    "est_com_offset": Vector3Stamped,
    "est_com_velocity": Vector3Stamped,
    "est_cop": PointStamped,
    "est_base_odom": Odometry,
    **{f"est_contact_force_{leg}": WrenchStamped for leg in FOOT_KEYS},
    "est_payload_mass": InertiaStamped,
    "est_payload_location": PointStamped,
    "est_payload_hands": Float64MultiArray,
    "est_payload_confidence": Float64MultiArray,
}


def numbers(msg: Any) -> list[float]:
    """Every float field of a message, recursively."""
    values: list[float] = []
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if isinstance(value, float):
            values.append(value)
        elif hasattr(value, "get_fields_and_field_types"):
            values.extend(numbers(value))
        elif hasattr(value, "__len__") and not isinstance(value, str):
            values.extend(float(v) for v in value if isinstance(v, float))
    return values


class Probe(Node):
    """Feeds /joint_states + /imu/data from one static measurement and records everything the estimator says."""

    def __init__(self) -> None:
        super().__init__("estimator_probe")
        robot = load_robot_model()
        joints, imu, _ = static_measurement(robot, with_hand_payloads(robot.model, 10.0), robot.q_standing)
        self.joints, self.imu_sample = joints, imu
        self.joint_pub = self.create_publisher(JointState, topic_name("joint_states"), 10)
        self.imu_pub = self.create_publisher(Imu, topic_name("imu"), 10)
        self.received: dict[str, list[Any]] = {key: [] for key in OUTPUT_TYPES}
        for key, msg_type in OUTPUT_TYPES.items():
            self.create_subscription(msg_type, topic_name(key), lambda m, k=key: self.received[k].append(m), 100)
        self.diagnostics: list[DiagnosticArray] = []
        self.create_subscription(DiagnosticArray, topic_name("diagnostics"), self.diagnostics.append, 10)

    def joint_msg(self, stamp_s: float) -> JointState:
        return to_msg.joint_state(replace(self.joints, stamp_s=stamp_s))

    def imu_msg(self, stamp_s: float) -> Imu:
        return to_msg.imu(replace(self.imu_sample, stamp_s=stamp_s), topic("imu").frame)

    def feed(self, first_tick: int, ticks: int, with_imu: bool = True) -> None:
        """Like the bridge at 200 Hz: per 5 ms tick the joint state, then the IMU (so the estimator must wait)."""
        for k in range(first_tick, first_tick + ticks):
            self.joint_pub.publish(self.joint_msg(0.005 * k))
            if with_imu:
                self.imu_pub.publish(self.imu_msg(0.005 * k))
            time.sleep(0.002)  # paced, so the two topics arrive interleaved as from the bridge

    def count(self) -> int:
        return len(self.received["est_com"])


@pytest.fixture
def graph(spinner):  # type: ignore[no-untyped-def]
    estimator = spinner.add(ComEstimatorNode())
    probe = spinner.add(Probe())
    spinner.wait_for(
        lambda: probe.joint_pub.get_subscription_count() > 0
        and probe.imu_pub.get_subscription_count() > 0
        and all(probe.count_publishers(topic_name(key)) > 0 for key in OUTPUT_TYPES),
        10.0, "discovery",
    )
    return spinner, estimator, probe


def test_outputs_are_published_and_bad_input_is_dropped(graph) -> None:  # type: ignore[no-untyped-def]
    spinner, estimator, probe = graph
    def steps() -> int:
        return estimator._stats.iterations

    def all_received() -> bool:  # every step published all outputs and the probe has them
        return all(len(messages) == steps() for messages in probe.received.values())

    probe.feed(1, 20)  # 5 ... 100 ms: the first joint state of each of the 11 estimator periods 0 ... 10
    spinner.wait_for(lambda: steps() >= 6 and all_received(), 10.0, "every output")  # (a loaded CI may go stale)
    assert probe.received["est_com"][-1].header.frame_id == "world"
    assert probe.received["est_base_odom"][-1].child_frame_id == "pelvis"
    mass = probe.received["est_payload_mass"][-1]  # the probe's robot holds 10 kg in each hand, standing still
    assert mass.header.frame_id == "pelvis" and mass.inertia.m == pytest.approx(20.0, abs=1.0)
    hands = probe.received["est_payload_hands"][-1]
    assert hands.layout.dim[0].label == "left,right" and list(hands.data) == pytest.approx([10.0, 10.0], abs=1.5)
    assert probe.received["est_payload_confidence"][-1].layout.dim[0].label == "mass,location"

    bad_joints = probe.joint_msg(0.150)
    bad_joints.position[3] = math.nan
    probe.joint_pub.publish(bad_joints)
    bad_imu = probe.imu_msg(0.150)
    bad_imu.linear_acceleration.x = math.inf
    probe.imu_pub.publish(bad_imu)
    short = probe.joint_msg(0.160)
    short.effort = short.effort[:-1]
    probe.joint_pub.publish(short)
    spinner.wait_for(
        lambda: estimator._rejected["joint_states"] == 2 and estimator._rejected["imu"] == 1, 5.0, "rejections"
    )

    # The IMU stops: joint states 100 ms past the last IMU sample are stale and produce nothing.
    stale_before, steps_before = estimator._rejected["estimator_step"], steps()
    probe.feed(40, 6, with_imu=False)
    spinner.wait_for(lambda: estimator._rejected["estimator_step"] >= stale_before + 2, 5.0, "stale rejections")
    assert steps() == steps_before and probe.count() == steps_before

    def newest_s() -> float:
        stamp = probe.received["est_com"][-1].header.stamp
        return stamp.sec + 1e-9 * stamp.nanosec

    probe.feed(50, 10)  # healthy again: 250 ... 295 ms
    # every period fed is stepped before time goes back below (else a late one reads as the reset's)
    spinner.wait_for(lambda: steps() >= steps_before + 3 and all_received() and newest_s() >= 0.29 - 1e-9, 5.0,
                     "outputs after recovery")
    for messages in probe.received.values():
        for msg in messages:
            assert all(math.isfinite(v) for v in numbers(msg))

    # Simulator reset: time starts again at 0; the estimator resets itself and carries on.
    steps_before = steps()
    probe.feed(1, 4)
    spinner.wait_for(lambda: steps() >= steps_before + 2 and all_received() and newest_s() < 0.25, 5.0,
                     "outputs after time went back")
    assert newest_s() <= 0.02
    spinner.wait_for(
        lambda: any(
            kv.key == "rejected_inputs" and float(kv.value) >= 5
            for array in probe.diagnostics for status in array.status if status.name == "/com_estimator"
            for kv in status.values
        ),
        5.0, "rejections on /diagnostics",
    )


def test_parameters_are_validated_and_applied(graph) -> None:  # type: ignore[no-untyped-def]
    spinner, estimator, probe = graph
    client = AsyncParameterClient(probe, "com_estimator")
    assert client.wait_for_services(timeout_sec=10.0)

    def set_atomically(*parameters: Parameter) -> Any:
        future = client.set_parameters_atomically(list(parameters))
        spinner.wait_for(future.done, 5.0, "set_parameters_atomically")
        return future.result().result

    before = estimator.core.config
    rejected = {
        "q_diag": set_atomically(Parameter("preset", value="custom"), Parameter("q_diag", value=[1e-8] * 5)),
        "r_diag": set_atomically(
            Parameter("preset", value="custom"), Parameter("r_diag", value=[1e-6, 0.0, 1e-2, 1e-2])
        ),
        "preset": set_atomically(Parameter("preset", value="param-9")),
        "contact_force_off_n": set_atomically(Parameter("contact_force_off_n", value=500.0)),
    }
    for field, result in rejected.items():
        assert not result.successful
        assert field in result.reason, result.reason
    assert estimator.core.config == before
    assert estimator.get_parameter("preset").value == "param-1"

    explicit = set_atomically(Parameter("q_diag", value=[1e-8] * 6))
    assert not explicit.successful and "custom" in explicit.reason

    assert set_atomically(Parameter("preset", value="param-3")).successful
    assert estimator.core.config.preset == "param-3"
    assert estimator.core.config.measurement_noise_diag[2] == pytest.approx(1e-4)
    q_custom = [2e-8, 2e-8, 1e-4, 1e-4, 1e-7, 1e-7]
    assert set_atomically(Parameter("preset", value="custom"), Parameter("q_diag", value=q_custom)).successful
    assert estimator.core.config.process_noise_diag == tuple(q_custom)

    reset = probe.create_client(Trigger, service_name("estimator_reset"))
    assert reset.wait_for_service(timeout_sec=5.0)
    future = reset.call_async(Trigger.Request())
    spinner.wait_for(future.done, 5.0, "reset")
    assert future.result().success
