"""A node's sim time from its inputs (ros/input_clock.py) over real DDS: no /clock subscription of its own, the
node clock at the stamp of the newest input, wall time without use_sim_time, and so after use_sim_time changes."""

from __future__ import annotations

import time
from dataclasses import replace

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from test_estimator_core import static_measurement

from centauro_payload_walk.contract import topic_name
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.ros import to_msg
from centauro_payload_walk.ros.com_estimator_node import ComEstimatorNode
from centauro_payload_walk.ros.input_clock import InputClock

SIM_TIME = [Parameter("use_sim_time", value=True)]


def _clock_readers(probe: Node) -> set[str]:
    return {info.node_name for info in probe.get_subscriptions_info_by_topic("/clock")}


def test_input_clock_replaces_the_time_source_subscription(spinner) -> None:  # type: ignore[no-untyped-def]
    probe = spinner.add(Node("input_clock_probe"))
    spinner.add(Node("sim_time_plain", parameter_overrides=SIM_TIME))  # rclpy's TimeSource alone
    node = spinner.add(Node("sim_time_from_inputs", parameter_overrides=SIM_TIME))
    clock = InputClock(node)
    # the control: the TimeSource's reader is on the graph, the InputClock node's is not
    spinner.wait_for(lambda: "sim_time_plain" in _clock_readers(probe), 10.0, "the TimeSource's /clock reader")
    time.sleep(0.5)  # discovery of a reader that should not be there
    assert "sim_time_from_inputs" not in _clock_readers(probe)
    assert node.get_clock().now().nanoseconds == 0  # sim time, none received yet
    clock.advance(12_345_000_000)
    assert node.get_clock().now().nanoseconds == 12_345_000_000
    clock.advance_s(0.005)  # a simulator reset: time goes back as /clock would
    assert node.get_clock().now().nanoseconds == 5_000_000
    clock.advance_s(-1.0)  # a garbage stamp (int32 seconds < 0): ignored, not raised in the input's callback
    clock.advance_s(1e12)
    assert node.get_clock().now().nanoseconds == 5_000_000

    assert node.set_parameters([Parameter("use_sim_time", value=False)])[0].successful
    clock.advance(7)  # ignored: wall time
    assert abs(node.get_clock().now().nanoseconds - time.time_ns()) < 1e9
    assert node.set_parameters([Parameter("use_sim_time", value=True)])[0].successful
    time.sleep(0.5)
    assert "sim_time_from_inputs" not in _clock_readers(probe)  # the TimeSource's new reader was dropped again
    clock.advance(9_000_000)
    assert node.get_clock().now().nanoseconds == 9_000_000


def test_estimator_reads_sim_time_from_its_joint_states(spinner) -> None:  # type: ignore[no-untyped-def]
    estimator = spinner.add(ComEstimatorNode(parameter_overrides=SIM_TIME))
    probe = spinner.add(Node("estimator_clock_probe"))
    robot = load_robot_model()
    joints, _, _ = static_measurement(robot, robot.model, robot.q_standing)
    publisher = probe.create_publisher(JointState, topic_name("joint_states"), 10)
    stamps: list[float] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        if any(status.name == "/com_estimator" for status in msg.status):
            stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)

    probe.create_subscription(DiagnosticArray, topic_name("diagnostics"), on_diagnostics, 10)
    spinner.wait_for(lambda: publisher.get_subscription_count() > 0, 10.0, "discovery")
    assert "com_estimator" not in _clock_readers(probe)
    last_s = 0.0
    for k in range(1, 301):  # 1.5 s of sim time, paced over ~1.5 s of wall time, no /clock at all
        last_s = 0.005 * k + 100.0
        publisher.publish(to_msg.joint_state(replace(joints, stamp_s=last_s)))
        time.sleep(0.005)
    spinner.wait_for(lambda: estimator.get_clock().now().nanoseconds == round(last_s * 1e9), 5.0, "the last stamp")
    count = len(stamps)
    spinner.wait_for(lambda: len(stamps) > count, 5.0, "a /diagnostics after the inputs")
    assert stamps[-1] == last_s  # its status is stamped with the sim time of its newest input
