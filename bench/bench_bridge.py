"""Real-time factor of the MuJoCo bridge alone (physics + publishing), lockstep and real-time modes.

`--core-only`: only the simulator's own step (no ROS), per phase: physics (Simulation.step), sensors (joint state
+ IMU samples), ground truth; p50 / p99 wall and mean thread CPU per tick [us]. With `--against NAME:BIN` these
rows before / after in one run (bench/ab_runs.py: alternating fresh processes of this script under each venv).

    .venv/bin/python bench/bench_bridge.py [--sim-seconds 10] [--core-only [--against NAME:BIN] [--rounds N]]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from ab_runs import add_arguments, alternate, print_json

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


def _core_phases(sim_seconds: float) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(label, wall [us], thread CPU [us]) per tick of each phase of the simulator's step, standing with 2 x 10 kg."""
    from sim_bridge.simulation import SimConfig, Simulation

    sim = Simulation(SimConfig(payload_mass_left_kg=10.0, payload_mass_right_kg=10.0))
    ticks = int(sim_seconds / sim.config.control_period_s)
    phases = {"physics (Simulation.step)": lambda: sim.step(),
              "sensors (joint state + IMU samples)": lambda: (sim.joint_state(), sim.imu()),
              "ground truth": lambda: sim.ground_truth()}
    wall, cpu = np.empty((len(phases), ticks)), np.empty((len(phases), ticks))
    for k in range(ticks):
        for i, call in enumerate(phases.values()):
            started, cpu_started = time.perf_counter(), time.thread_time()
            call()
            wall[i, k], cpu[i, k] = time.perf_counter() - started, time.thread_time() - cpu_started
    return [(f"core: {name}", 1e6 * wall[i], 1e6 * cpu[i]) for i, name in enumerate(phases)]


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
    parser.add_argument("--core-only", action="store_true", help="only the simulator's step, by phase (no ROS)")
    add_arguments(parser)
    args = parser.parse_args()
    if args.core_only:
        if args.against:
            alternate(__file__, ["--sim-seconds", str(args.sim_seconds), "--core-only"], args.against, args.rounds)
            return
        rows = _core_phases(args.sim_seconds)
        if args.json:
            print_json([(label, *np.percentile(w, [50, 99]).tolist(), float(c.mean())) for label, w, c in rows])
            return
        print(f"| phase ({args.sim_seconds:g} s standing) | p50 [us] | p99 [us] | thread CPU mean [us] |")
        print("|---|---:|---:|---:|")
        for label, w, c in rows:
            p50, p99 = np.percentile(w, [50, 99])
            print(f"| {label} | {p50:.1f} | {p99:.1f} | {c.mean():.1f} |")
        return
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
