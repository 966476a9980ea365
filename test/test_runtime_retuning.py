"""Retuning the running graph through the parameter services changes the next plan / filter step (tier 2, DDS).

Bridge (2 x 10 kg, arms in the carrying pose), estimator, planner and controller nodes in one process, standing.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState

from centauro_payload_walk.contract import topic_name
from centauro_payload_walk.robot_model import ARM_JOINTS
from centauro_payload_walk.ros.com_estimator_node import ComEstimatorNode
from centauro_payload_walk.ros.com_planner_node import ComPlannerNode
from centauro_payload_walk.ros.from_msg import stamp_s
from centauro_payload_walk.ros.whole_body_controller_node import WholeBodyControllerNode
from centauro_payload_walk.scenario import arm_pose_table
from sim_bridge.bridge_node import SimBridgeNode

SIM_TIME = [Parameter("use_sim_time", value=True)]


class PlanWatcher(Node):
    def __init__(self) -> None:
        super().__init__("retuning_watcher")
        self.plans: list[tuple[float, float]] = []  # (stamp, mean planned CoM x over the horizon)
        self.offset_x = 0.0
        self.create_subscription(PathMsg, topic_name("planner_plan"), self._on_plan, 10)
        self.create_subscription(Vector3Stamped, topic_name("est_com_offset"),
                                 lambda m: setattr(self, "offset_x", m.vector.x), 10)
        self.arm = self.create_publisher(JointState, topic_name("arm_reference"), 10)

    def _on_plan(self, msg: PathMsg) -> None:
        if msg.poses:
            self.plans.append((stamp_s(msg.header.stamp), float(np.mean([p.pose.position.x for p in msg.poses]))))

    def latest_after(self, t: float) -> float | None:
        later = [x for s, x in self.plans if s > t]
        return later[-1] if later else None


def _set(client: AsyncParameterClient, spinner, **values: object) -> None:  # type: ignore[no-untyped-def]
    result = spinner.set_parameters(client, atomic=True, **values)[0]
    assert result.successful, result.reason


@pytest.mark.scenario
def test_mode_gamma_and_filter_changes_apply_to_the_next_step(spinner) -> None:  # type: ignore[no-untyped-def]
    bridge = spinner.add(SimBridgeNode(parameter_overrides=[Parameter("payload_mass_left", value=10.0),
                                                            Parameter("payload_mass_right", value=10.0)]))
    estimator = spinner.add(ComEstimatorNode(parameter_overrides=SIM_TIME))
    planner = spinner.add(ComPlannerNode(parameter_overrides=SIM_TIME))
    spinner.add(WholeBodyControllerNode(parameter_overrides=SIM_TIME))
    watcher = spinner.add(PlanWatcher())
    pose = arm_pose_table()["pose-1"]
    spinner.wait_for(lambda: bridge.sim.time_s > 0.5, 60.0, "graph running")
    watcher.arm.publish(JointState(name=list(ARM_JOINTS), position=list(pose)))
    spinner.wait_for(lambda: bridge.sim.time_s > 5.0, 180.0, "5 s of sim time (arms moved, offset estimated)")
    reactive_x = watcher.latest_after(bridge.sim.time_s - 0.3)
    offset_x = watcher.offset_x
    assert reactive_x is not None and offset_x > 0.04  # the estimator sees the payload in front

    planner_client = AsyncParameterClient(watcher, "com_planner")
    assert planner_client.wait_for_services(timeout_sec=10.0)
    switched_at = bridge.sim.time_s
    _set(planner_client, spinner, use_estimated_offset=False)
    spinner.wait_for(lambda: bridge.sim.time_s > switched_at + 2.0, 120.0, "2 s in nominal mode")
    nominal_x = watcher.latest_after(switched_at + 1.5)
    assert nominal_x is not None
    # Reactive mode plans the nominal CoM behind by part of c_e (beta trades it against gamma); nominal does not.
    assert nominal_x - reactive_x > 0.2 * offset_x, (reactive_x, nominal_x, offset_x)
    assert planner.core.config.use_estimated_offset is False

    before = planner.core.config.gamma
    _set(planner_client, spinner, gamma=0.0, alpha=2e-6)
    assert (planner.core.config.gamma, planner.core.config.alpha, before) == (0.0, 2e-6, 1.0)

    estimator_client = AsyncParameterClient(watcher, "com_estimator")
    assert estimator_client.wait_for_services(timeout_sec=10.0)
    _set(estimator_client, spinner, preset="param-2")
    assert estimator.core.config.process_noise_diag[4] == pytest.approx(1e-6)
