"""Lockstep or real time: the parameters that choose how the node graph keeps time (ROS-free).

Lockstep (the config/ defaults): the simulator steps a tick once every output due at the last one has arrived,
deterministic at whatever speed the CPU allows. Real time: the simulator steps on the wall clock and no node holds
a step for an input, as on the robot. `payload_walk up --realtime` and the launch file's `realtime:=true` both apply
these overrides, after config/*.yaml.
"""

from __future__ import annotations


def timing_parameters(realtime: bool) -> dict[str, dict[str, object]]:
    """Node name -> parameter overrides for the chosen mode (empty for lockstep: the defaults are lockstep)."""
    if not realtime:
        return {}
    return {
        "sim_bridge": {"lockstep": False},
        "com_planner": {"input_wait_s": 0.0},
        "whole_body_controller": {"input_wait_s": 0.0},
    }
