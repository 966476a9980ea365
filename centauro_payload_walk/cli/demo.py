"""The main job: the paper's test-1 (flat ground, 2 x 10 kg in the hands) walked by the node graph in reactive and
in nominal mode, each recorded as an MCAP bag under bags/, then both bags analysed side by side (report, plots).

`--scenario stand` instead holds the robot standing with the payload (bridge + stand commander) and prints pelvis
height drift, the true CoM shift the payload causes and the sum of contact forces against the weight.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from centauro_payload_walk.cli.process_graph import ProcessGraph
from centauro_payload_walk.graph_parameters import NodeStart, graph_starts, node_start


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="test-1",
                        help="a walking scenario run in both modes, or 'stand' (default: %(default)s)")
    parser.add_argument("--bags", type=Path, default=Path("bags"), help="where the bags go (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=Path("results"), help="analysis output (default: %(default)s)")
    parser.add_argument("--payload-kg", type=float, default=10.0, help="stand: payload per hand [kg]")
    parser.add_argument("--duration", type=float, default=10.0, help="stand: sim time to hold [s]")
    parser.add_argument("--wall-timeout", type=float, default=1800.0,
                        help="give up a run after this wall time [s]; a loaded 2-core machine runs the graph "
                             "at ~0.2x real time (default: %(default)s)")
    parser.add_argument("--verbose", action="store_true", help="print the nodes' logs")


def run(args: argparse.Namespace) -> int:
    if args.scenario == "stand":
        return run_stand(args.payload_kg, args.duration, args.wall_timeout)
    return run_walk(args.scenario, args.bags, args.out, args.wall_timeout, not args.verbose)


def run_walk(scenario: str, bags_dir: Path, out_dir: Path, wall_timeout_s: float, quiet: bool) -> int:
    """Both modes through the node graph, recorded; then `payload_walk analyze` on the two bags."""
    from centauro_payload_walk.cli import analyze
    from centauro_payload_walk.cli.up import run_graph
    from centauro_payload_walk.scenario import load_scenario

    stamp = time.strftime("%Y%m%d_%H%M%S")
    bags = []
    for mode in ("reactive", "nominal"):
        bag = bags_dir / f"{scenario}-{mode}-{stamp}"
        print(f"== {scenario} in {mode} mode, recording {bag} ...", flush=True)
        started = time.monotonic()
        nodes = graph_starts(scenario, mode, bag_path=str(bag), results_dir=str(out_dir / f"{scenario}-{mode}"))
        code = run_graph(nodes, wall_timeout_s, quiet, load_scenario(scenario).duration_s)
        print(f"   done in {time.monotonic() - started:.0f} s wall (exit {code})", flush=True)
        if code != 0:
            return code
        bags.append(bag)
    print(f"== analysing {len(bags)} bags -> {out_dir}", flush=True)
    args = argparse.Namespace(bags=bags, out=out_dir, label=[f"{scenario} reactive", f"{scenario} nominal"],
                              no_plots=False, quiet=False)
    code = analyze.run(args)
    if code == 0:
        print((out_dir / "report.md").read_text(encoding="utf-8").split("## Plots")[0])
    return code


def run_stand(payload_kg: float, duration_s: float, wall_timeout_s: float) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from centauro_payload_walk.ros.ground_truth_monitor import GroundTruthMonitor

    nodes = [
        node_start("sim_bridge", {"payload_mass_left": payload_kg, "payload_mass_right": payload_kg,
                                  "lockstep_outputs": ["joint_command"]}),  # only a stand commander answers
        NodeStart("stand_commander", "stand_commander", {"use_sim_time": True}),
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
