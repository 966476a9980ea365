"""`stand_commander`: answers every /joint_states with a command holding the standing pose (lockstep partner).

The smallest controller there is: for demos of the bridge alone, tests and benchmarks.
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from centauro_payload_walk.contract import topic_name
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.ros.node_main import run_node


class StandCommander(Node):
    def __init__(self, node_name: str = "stand_commander") -> None:
        super().__init__(node_name)
        robot = load_robot_model()
        self._names = list(robot.joint_names)
        self._positions = np.asarray(robot.q_standing[7:]).tolist()
        self._publisher = self.create_publisher(JointState, topic_name("joint_command"), 10)
        self.create_subscription(JointState, topic_name("joint_states"), self._on_joint_states, 10)
        self.commands_sent = 0

    def _on_joint_states(self, msg: JointState) -> None:
        command = JointState(name=self._names, position=self._positions)
        command.header.stamp = msg.header.stamp
        self._publisher.publish(command)
        self.commands_sent += 1


def main() -> int:
    return run_node(StandCommander)
