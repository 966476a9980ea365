"""What RViz and Foxglove need to show the simulated robot, published by the bridge (one helper, few calls).

/robot_description and /tf_static once (transient local: late joiners and recorders get them); /tf every 1 / tf_rate_hz
of sim time: world -> pelvis from the ground truth, each link from the measured joint angles (robot_transforms, the
nominal model; robot_state_publisher's job in a ROS install); the ground-truth markers every 1 / markers_rate_hz
(a MarkerArray costs ~5x a /tf message as precomputed CDR: bench/bench_tf.py); both only while a subscriber exists.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from centauro_payload_walk.contract import topic_name
from centauro_payload_walk.robot_model import RobotModel
from centauro_payload_walk.robot_transforms import RobotTransforms
from centauro_payload_walk.ros import to_msg

WORLD_FRAME = "world"
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)  # tf2_ros's default for /tf


class _Schedule:
    """Due every `period_s` of sim time; a clock that goes back (~/reset) restarts it."""

    def __init__(self, rate_hz: float) -> None:
        self._period_s = 1.0 / rate_hz if rate_hz > 0.0 else None
        self._last_s = -np.inf
        self._next_s = -np.inf

    def due(self, stamp_s: float) -> bool:
        if self._period_s is None or self._last_s <= stamp_s < self._next_s:
            return False
        self._last_s, self._next_s = stamp_s, stamp_s + self._period_s - 1e-9
        return True


class VisualsPublisher:
    def __init__(self, node: Node, robot: RobotModel, tf_rate_hz: float, markers_rate_hz: float) -> None:
        self._tf_due = _Schedule(tf_rate_hz)
        self._markers_due = _Schedule(markers_rate_hz)
        self._transforms = RobotTransforms(robot)
        self._description = node.create_publisher(String, topic_name("robot_description"), LATCHED)
        self._static = node.create_publisher(TFMessage, topic_name("tf_static"), LATCHED)
        self._tf = node.create_publisher(TFMessage, topic_name("tf"), TF_QOS)
        self._markers = node.create_publisher(MarkerArray, topic_name("gt_markers"), 10)
        self._description.publish(String(data=robot.robot_description()))
        self._static.publish(to_msg.tf_message(0.0, [self._transforms.static]))
        joints = self._transforms.moving(robot.q_standing[7:])
        self._encoder = to_msg.TfMessageEncoder(
            (WORLD_FRAME, *joints.parent_frames), (self._transforms.base_frame, *joints.child_frames)
        )

    def publish(self, stamp_s: float, joint_positions_rad: np.ndarray, truth: Any) -> None:
        """/tf and the markers, each when its period of sim time has passed.

        `truth`: the simulator's ground truth (sim_bridge.simulation.GroundTruth: pelvis pose, support polygon, CoM,
        ZMP).
        """
        # both only while someone subscribes (a viewer, a recorder): /tf costs the link transforms of the nominal model
        if self._tf_due.due(stamp_s) and self._tf.get_subscription_count():
            joints = self._transforms.moving(joint_positions_rad)
            self._tf.publish(self._encoder.encode(
                stamp_s,
                np.vstack([truth.pelvis_position_m, joints.translation_m]),
                np.vstack([truth.pelvis_orientation_xyzw, joints.rotation_xyzw]),
            ))
        if self._markers_due.due(stamp_s) and self._markers.get_subscription_count():
            self._markers.publish(to_msg.ground_truth_markers(
                stamp_s, WORLD_FRAME, truth.support_polygon_m, truth.com_m, truth.zmp_m
            ))
