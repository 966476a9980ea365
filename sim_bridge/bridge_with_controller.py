"""`sim_bridge_with_controller`: the simulator with the whole-body controller stepped inside its loop, one process
(`payload_walk up --controller-in-bridge`; why: centauro_payload_walk/controller_in_bridge.py).

    sim_bridge_with_controller --ros-args --params-file sim_bridge.yaml --params-file whole_body_controller.yaml

Two nodes in one rclpy context on one executor (ros/node_main.run_nodes), each under its own name and taking its own
entries of the parameter files (keyed by node name, as graph_parameters writes them; a `__node:=` remap would give
both one name and is refused). The controller is built first (`in_loop=True`: no /joint_states or /imu/data
subscription); the simulator then hands it every tick's sensors right after publishing them and applies the
command it returns (sim_bridge/bridge_node.py).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from centauro_payload_walk.errors import ConfigError


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if any("__node:=" in arg for arg in argv):
        print("sim_bridge_with_controller: a __node:= remap would give both nodes that name", file=sys.stderr)
        return 2
    from centauro_payload_walk.ros.node_main import run_nodes
    from centauro_payload_walk.ros.whole_body_controller_node import WholeBodyControllerNode
    from sim_bridge.bridge_node import SimBridgeNode

    controllers: list[WholeBodyControllerNode] = []

    def controller() -> WholeBodyControllerNode:
        controllers.append(WholeBodyControllerNode(in_loop=True))
        return controllers[-1]

    try:
        return run_nodes([controller, lambda: SimBridgeNode(controller=controllers[-1])], args=[sys.argv[0], *argv])
    except ConfigError as err:  # a node refused its parameters, as its own executable says
        print(f"sim_bridge_with_controller: error: {err}", file=sys.stderr)
        return 2
