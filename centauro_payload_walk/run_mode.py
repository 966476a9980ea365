"""Lockstep or real time: the parameters that choose how the node graph keeps time (ROS-free).

Lockstep (the config/ defaults): the simulator steps a tick once every output due at the last one has arrived,
deterministic at whatever speed the CPU allows. Real time: the simulator steps on the wall clock and no node holds
a step for an input, as on the robot. `payload_walk up --realtime` and the launch file's `realtime:=true` both apply
these overrides, after config/*.yaml.

CPU priority: in real time the loop-critical processes (simulator, controller, estimator, planner) must answer
within a tick, the evaluation-only ones (scenario driver, bag recorder) only keep up on average (deep queues), as
on a robot whose logging runs below its control loop. So real time starts the evaluation nodes with a higher nice
value (a lower priority; no privilege is needed to lower one's own priority, and none to raise is asked for).
Lockstep keeps every node at the launcher's priority: the graph uses all the CPU there is, and a niced judge would
fall behind it and drop samples. Real time also runs the loop nodes under SCHED_FIFO (`default_rt_priority`,
rt_scheduling.py), where the OS allows it.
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


EVALUATION_NODES = ("scenario_driver", "bag_recorder")  # judge and record; nothing in the loop waits for them
MAX_NICENESS = 19


def evaluation_niceness(realtime: bool) -> int:
    """The default nice increment of the evaluation nodes (`payload_walk up --evaluation-nice`)."""
    return 10 if realtime else 0


REALTIME_RT_PRIORITY = 80  # the simulator + controller; estimator 79, planner 78 (rt_scheduling.graph_rt_priorities)


def default_rt_priority(realtime: bool) -> int:
    """The default top SCHED_FIFO priority of the loop nodes (`payload_walk up --rt-priority`; rt_scheduling.py).

    Real time: 80. Measured under load (docs/timing_history.md, "Real-time scheduling, under load"), it took the
    bridge's loop p99 from 15-33 to 6-14 ms and the real-time factor from 0.46-0.74 to 0.78-0.97; 1 of 10 runs fell,
    against 3 of 10 without. The driver and recorder then get 1 (rt_scheduling.EVALUATION_RT_PRIORITY). Where the OS
    refuses, each node warns and runs with the normal policy. Lockstep: 0. There the graph uses all the CPU it gets,
    so real-time priorities would take the cores from everything else on the machine (and, at the normal policy,
    from the judge: a third of the ZMP samples judged in the one run measured)."""
    return REALTIME_RT_PRIORITY if realtime else 0
