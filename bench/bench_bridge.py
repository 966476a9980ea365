"""Real-time factor of the MuJoCo bridge alone (physics + publishing), lockstep and real-time modes.

    .venv/bin/python bench/bench_bridge.py [--sim-seconds 10]
"""

from __future__ import annotations

import argparse
import os
import time

from centauro_payload_walk.ros_env import apply_local_dds_defaults


def _core(sim_seconds: float) -> float:
    from sim_bridge.simulation import SimConfig, Simulation

    sim = Simulation(SimConfig(payload_mass_left_kg=10.0, payload_mass_right_kg=10.0))
    ticks = int(sim_seconds / sim.config.control_period_s)
    started = time.perf_counter()
    for _ in range(ticks):
        sim.step()
        sim.joint_state()
        sim.imu()
        sim.ground_truth()
    return sim_seconds / (time.perf_counter() - started)


def _node(sim_seconds: float, lockstep: bool, with_commander: bool) -> tuple[float, int]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from centauro_payload_walk.cli.process_graph import ProcessGraph
    from centauro_payload_walk.graph_parameters import NodeStart
    from sim_bridge.bridge_node import SimBridgeNode

    rclpy.init()
    bridge = SimBridgeNode(parameter_overrides=[Parameter("lockstep", value=lockstep),
                                                Parameter("lockstep_outputs", value=["joint_command"]),
                                                Parameter("command_timeout", value=0.05)])
    executor = SingleThreadedExecutor()
    executor.add_node(bridge)
    commander = [NodeStart("stand_commander", "stand_commander", {"use_sim_time": True})] if with_commander else []
    try:
        with ProcessGraph(commander, quiet=True) if commander else _Null():
            if with_commander:  # let discovery settle, then measure
                while bridge.sim.time_s < 1.0:
                    executor.spin_once(timeout_sec=0.01)
            start_sim, start_wall, start_miss = bridge.sim.time_s, time.perf_counter(), bridge.missed_ticks
            if lockstep and not with_commander:
                while bridge.sim.time_s < start_sim + sim_seconds:  # physics + publishing, nobody answering
                    bridge._advance()
            else:
                while bridge.sim.time_s < start_sim + sim_seconds:
                    executor.spin_once(timeout_sec=0.01)
            rtf = (bridge.sim.time_s - start_sim) / (time.perf_counter() - start_wall)
            misses = bridge.missed_ticks - start_miss
    finally:
        executor.shutdown()
        bridge.destroy_node()
        rclpy.try_shutdown()
    return rtf, misses


class _Null:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sim-seconds", type=float, default=10.0)
    args = parser.parse_args()
    apply_local_dds_defaults()
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    rows = [("core: Simulation.step + sensors + ground truth (no ROS)", _core(args.sim_seconds), "-")]
    rtf, _ = _node(args.sim_seconds, lockstep=True, with_commander=False)
    rows.append(("node: step + publish 17 topics, no command awaited", rtf, "-"))
    rtf, misses = _node(args.sim_seconds, lockstep=True, with_commander=True)
    rows.append(("node lockstep, stand_commander in another process", rtf, str(misses)))
    rtf, misses = _node(args.sim_seconds, lockstep=False, with_commander=True)
    rows.append(("node real-time mode (target 1.0)", rtf, "-"))
    print(f"\nsim_bridge real-time factor, {args.sim_seconds:g} s of sim time, {os.cpu_count()} cores")
    print("| configuration | real-time factor | missed ticks |")
    print("|---|---:|---:|")
    for name, value, misses in rows:
        print(f"| {name} | {value:.2f} | {misses} |")


if __name__ == "__main__":
    main()
