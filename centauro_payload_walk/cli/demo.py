"""The main job. `--scenario stand`: sim_bridge in lockstep with a stand commander, 2 x 10 kg in the hands for 10 s of
sim time; prints pelvis height drift, the true CoM shift the payload causes, and contact forces vs weight."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from centauro_payload_walk.cli.process_graph import NodeProcess, ProcessGraph
from centauro_payload_walk.resources import config_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="stand", choices=["stand"], help="what to run (default: %(default)s)")
    parser.add_argument("--payload-kg", type=float, default=10.0, help="payload per hand [kg] (default: %(default)s)")
    parser.add_argument("--duration", type=float, default=10.0, help="sim time to hold [s] (default: %(default)s)")
    parser.add_argument("--wall-timeout", type=float, default=300.0, help="give up after this wall time [s]")


def run(args: argparse.Namespace) -> int:
    return run_stand(args.payload_kg, args.duration, args.wall_timeout)


def run_stand(payload_kg: float, duration_s: float, wall_timeout_s: float) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from centauro_payload_walk.ros.ground_truth_monitor import GroundTruthMonitor

    nodes = [
        NodeProcess("sim_bridge", "sim_bridge", (config_file("shared"), config_file("sim_bridge")),
                    {"payload_mass_left": payload_kg, "payload_mass_right": payload_kg}, use_sim_time=False),
        NodeProcess("stand_commander", "stand_commander", use_sim_time=True),
    ]
    rclpy.init()
    monitor = GroundTruthMonitor()
    executor = SingleThreadedExecutor()
    executor.add_node(monitor)
    started = time.monotonic()
    try:
        with ProcessGraph(nodes) as graph:
            while monitor.latest_time_s() < duration_s:
                executor.spin_once(timeout_sec=0.1)
                if graph.dead():
                    print(f"nodes died: {graph.dead()}", file=sys.stderr)
                    return 1
                if time.monotonic() - started > wall_timeout_s:
                    print(f"no {duration_s} s of sim time after {wall_timeout_s} s wall", file=sys.stderr)
                    return 1
        wall_s = time.monotonic() - started
        report = monitor.standing_report()
    finally:
        executor.shutdown()
        monitor.destroy_node()
        rclpy.try_shutdown()
    print()
    print(f"Standing with {payload_kg:g} kg in each hand for {duration_s:g} s of sim time ({wall_s:.1f} s wall)")
    print("| quantity | value |")
    print("|---|---|")
    print(f"| pelvis height drift (max abs) | {1e3 * report['pelvis_height_drift_m']:.1f} mm |")
    print(f"| true CoM shift by the payload (x, y) | {1e3 * report['com_offset_x_m']:.1f} mm, "
          f"{1e3 * report['com_offset_y_m']:.1f} mm |")
    print(f"| sum of vertical contact forces | {report['sum_fz_n']:.1f} N |")
    error_pct = 100 * report["sum_fz_n"] / report["weight_n"] - 100
    print(f"| total weight | {report['weight_n']:.1f} N ({error_pct:+.2f} %) |")
    print(f"| non-foot ground contacts | {int(report['non_foot_contacts'])} |")
    ok = report["pelvis_height_drift_m"] < 0.02 and abs(report["sum_fz_n"] / report["weight_n"] - 1) < 0.02
    return 0 if ok and np.isfinite(report["sum_fz_n"]) else 1
