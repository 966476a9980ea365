"""The whole-body controller inside the simulator's 200 Hz loop: which nodes, which executable, what it refuses
(ROS-free; `payload_walk up --controller-in-bridge`, launch `controller_in_bridge:=true`).

As on CENTAURO's own software (XBot2 runs controllers as plugins in the real-time loop of the hardware process), the
simulator steps the controller's core with the sensors of the tick it just published and applies the command
returned, with no DDS hop between them (sim_bridge/bridge_with_controller.py). Both stay ROS nodes in that one
process, each with its own name, parameter file, services and /diagnostics; the controller still subscribes to the
planner's topics and publishes its command and model odometry. `whole_body_controller` and `sim_bridge` alone, and
the default (lockstep) graph, are unchanged.

The default (`choose`): in real time, where the separate processes missed 1300-2800 of the controller's 6000 ticks
in 30 s even on a quiet machine and the loop in one process misses none (README, "Timing of the node graph",
eighth round), unless the run restarts dead nodes (the controller must then be its own process) or groups either
node with others. Lockstep keeps the separate processes: the same outcome either way.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

from centauro_payload_walk.errors import ConfigError

NODES = ("sim_bridge", "whole_body_controller")  # one process, built in this order's reverse (controller first)
EXECUTABLE = "sim_bridge_with_controller"


def choose(requested: bool | None, realtime: bool, respawn: bool, groups: Sequence[Collection[str]] = ()) -> bool:
    """Whether the run puts the controller in the bridge: `requested` if given (True: ConfigError if the run
    cannot, `check_layout`), else real time without respawn and without a group holding either node."""
    if requested is None:
        return realtime and not respawn and not any(set(group) & set(NODES) for group in groups)
    if requested:
        check_layout(respawn, groups)
    return requested


def check_layout(respawn: bool, groups: Sequence[Collection[str]] = ()) -> None:
    """ConfigError for what cannot go with the controller in the bridge: a restart of the controller alone
    (`respawn`), or a group (ros/node_group.py) holding the simulator or the controller."""
    if respawn:
        raise ConfigError("controller_in_bridge", "the controller runs in the simulator's process, so it cannot be "
                                                  "restarted alone: not with respawn")
    for group in groups:
        taken = sorted(set(group) & set(NODES))
        if taken:
            raise ConfigError("controller_in_bridge", f"{taken} run in the simulator's process: not in a group "
                                                      f"{'+'.join(group)}")
