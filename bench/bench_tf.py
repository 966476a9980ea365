"""CPU cost of showing the robot (/tf, ground-truth markers): per message and per simulated second.

    .venv/bin/python bench/bench_tf.py [--messages 400] [--sim-seconds 5]

Part 1 times one /tf message three ways (link transforms + conversion + rclpy publish): as rclpy messages, as
the precomputed CDR the bridge sends, and the ground-truth MarkerArray. Part 2 runs the bridge node's step +
publish loop (lockstep, nobody answering) with the visuals off, at the defaults (/tf 50 Hz, markers 10 Hz) and at
every tick (both 200 Hz), twice each in turn, and reports CPU seconds per simulated second, all in one process.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np

from centauro_payload_walk.analysis.progress import StderrProgress
from centauro_payload_walk.ros_env import apply_local_dds_defaults


def _cpu_per_call_ms(work: Callable[[], object], calls: int) -> float:
    work()  # warm-up
    started = time.process_time()
    for _ in range(calls):
        work()
    return 1e3 * (time.process_time() - started) / calls


def _messages(calls: int) -> list[tuple[str, float]]:
    import rclpy
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import MarkerArray

    from centauro_payload_walk.robot_model import load_robot_model
    from centauro_payload_walk.robot_transforms import FrameTransforms, RobotTransforms
    from centauro_payload_walk.ros import to_msg
    from sim_bridge.simulation import Simulation

    robot = load_robot_model()
    transforms = RobotTransforms(robot)
    truth = Simulation().ground_truth()
    q = robot.q_standing[7:]
    base = FrameTransforms(("world",), ("pelvis",), truth.pelvis_position_m[None], truth.pelvis_orientation_xyzw[None])
    moving = transforms.moving(q)
    encoder = to_msg.TfMessageEncoder(base.parent_frames + moving.parent_frames,
                                      base.child_frames + moving.child_frames)
    rclpy.init()
    node = rclpy.create_node("bench_tf")
    tf = node.create_publisher(TFMessage, "/tf", 100)
    markers = node.create_publisher(MarkerArray, "/sim/ground_truth/markers", 10)

    def as_messages() -> None:
        tf.publish(to_msg.tf_message(1.0, [base, transforms.moving(q)]))

    def as_cdr() -> None:
        joints = transforms.moving(q)
        tf.publish(encoder.encode(1.0, np.vstack([base.translation_m, joints.translation_m]),
                                  np.vstack([base.rotation_xyzw, joints.rotation_xyzw])))

    def ground_truth_markers() -> None:
        markers.publish(to_msg.ground_truth_markers(1.0, "world", truth.support_polygon_m, truth.com_m, truth.zmp_m))

    rows = [
        ("link transforms only (robot_transforms, 39 joints)", _cpu_per_call_ms(lambda: transforms.moving(q), calls)),
        ("/tf as rclpy messages: transforms + 40 TransformStamped + publish", _cpu_per_call_ms(as_messages, calls)),
        ("/tf as precomputed CDR: transforms + encode + publish (bridge)", _cpu_per_call_ms(as_cdr, calls)),
        ("/sim/ground_truth/markers: 5 markers + publish", _cpu_per_call_ms(ground_truth_markers, calls)),
    ]
    node.destroy_node()
    rclpy.try_shutdown()
    return rows


def _bridge_cpu_per_sim_s(tf_hz: float, markers_hz: float, sim_seconds: float) -> float:
    import rclpy
    from rclpy.parameter import Parameter

    from sim_bridge.bridge_node import SimBridgeNode

    rclpy.init()
    bridge = SimBridgeNode(parameter_overrides=[Parameter("tf_rate_hz", value=tf_hz),
                                                Parameter("ground_truth_markers_rate_hz", value=markers_hz)])
    progress = StderrProgress(f"bridge, /tf {tf_hz:g} Hz, markers {markers_hz:g} Hz", unit="s of sim", scale=1.0)
    try:
        for _ in range(20):
            bridge._advance()  # warm-up
        start_sim, started = bridge.sim.time_s, time.process_time()
        while bridge.sim.time_s < start_sim + sim_seconds:
            bridge._advance()  # step + publish every topic, nobody answering
            progress.update(bridge.sim.time_s - start_sim, sim_seconds)
        cpu_s = time.process_time() - started
    finally:
        progress.finish()
        bridge.destroy_node()
        rclpy.try_shutdown()
    return cpu_s / (bridge.sim.time_s - start_sim)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--messages", type=int, default=400)
    parser.add_argument("--sim-seconds", type=float, default=5.0)
    args = parser.parse_args()
    apply_local_dds_defaults()
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    rows = _messages(args.messages)
    print(f"\nCPU per message ({args.messages} messages, {os.cpu_count()} cores)")
    print("| what | CPU per message [ms] | at 200 Hz [ms per sim s] | at 50 Hz [ms per sim s] |")
    print("|---|---:|---:|---:|")
    for name, ms in rows:
        print(f"| {name} | {ms:.3f} | {200 * ms:.0f} | {50 * ms:.0f} |")
    settings = ((0.0, 0.0), (50.0, 10.0), (200.0, 200.0))
    cpu: dict[tuple[float, float], list[float]] = {rates: [] for rates in settings}
    for _ in range(2):  # interleaved: the machine's load drifts
        for rates in settings:
            cpu[rates].append(_bridge_cpu_per_sim_s(*rates, args.sim_seconds))
    off = float(np.mean(cpu[settings[0]]))
    print(f"\nsim_bridge step + publish, lockstep without a commander, 2 x {args.sim_seconds:g} s of sim time")
    print("| tf_rate_hz, ground_truth_markers_rate_hz | CPU [s per sim s], two runs | added [ms per sim s] |")
    print("|---|---:|---:|")
    for rates, values in cpu.items():
        print(f"| {rates[0]:g}, {rates[1]:g} | {values[0]:.3f}, {values[1]:.3f} | "
              f"{1e3 * (float(np.mean(values)) - off):.0f} |")


if __name__ == "__main__":
    main()
