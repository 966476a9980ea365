"""A node that keeps the simulator's ground truth for reports (evaluation only; controllers never see it)."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, UInt32

from centauro_payload_walk.contract import FOOT_KEYS, topic_name
from centauro_payload_walk.robot_model import GRAVITY_MPS2, load_robot_model
from centauro_payload_walk.ros.from_msg import stamp_s


class GroundTruthMonitor(Node):
    def __init__(self, node_name: str = "ground_truth_monitor") -> None:
        super().__init__(node_name)
        self._pelvis_z: list[tuple[float, float]] = []
        self._offset = np.zeros(3)
        self._fz = dict.fromkeys(FOOT_KEYS, 0.0)
        self._payload = (0.0, 0.0)
        self._non_foot = 0
        self.create_subscription(Odometry, topic_name("gt_odom"), self._on_odom, 50)
        self.create_subscription(Vector3Stamped, topic_name("gt_com_offset"), self._on_offset, 50)
        self.create_subscription(Float64MultiArray, topic_name("gt_payload_mass"), self._on_payload, 50)
        self.create_subscription(UInt32, topic_name("gt_non_foot_contacts"), self._on_non_foot, 50)
        for leg in FOOT_KEYS:
            self.create_subscription(WrenchStamped, topic_name(f"gt_contact_force_{leg}"),
                                     lambda m, leg=leg: self._fz.__setitem__(leg, m.wrench.force.z), 50)

    def _on_odom(self, msg: Odometry) -> None:
        self._pelvis_z.append((stamp_s(msg.header.stamp), msg.pose.pose.position.z))

    def _on_offset(self, msg: Vector3Stamped) -> None:
        self._offset = np.array([msg.vector.x, msg.vector.y, msg.vector.z])

    def _on_payload(self, msg: Float64MultiArray) -> None:
        self._payload = (float(msg.data[0]), float(msg.data[1]))

    def _on_non_foot(self, msg: UInt32) -> None:
        self._non_foot = max(self._non_foot, int(msg.data))

    def latest_time_s(self) -> float:
        return self._pelvis_z[-1][0] if self._pelvis_z else -1.0

    def standing_report(self) -> dict[str, float]:
        heights = np.array([z for _, z in self._pelvis_z])
        weight = (load_robot_model().total_mass_kg + sum(self._payload)) * GRAVITY_MPS2
        return {
            "pelvis_height_drift_m": float(np.max(np.abs(heights - heights[0]))) if len(heights) else float("nan"),
            "com_offset_x_m": float(self._offset[0]),
            "com_offset_y_m": float(self._offset[1]),
            "sum_fz_n": float(sum(self._fz.values())),
            "weight_n": float(weight),
            "non_foot_contacts": float(self._non_foot),
        }
