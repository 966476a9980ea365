"""Timing of the whole node graph on a test-1 run (separate processes over DDS, lockstep):
real-time factor, and each node's loop time p50/p99/max and deadline misses from its /diagnostics.

    .venv/bin/python bench/bench_graph.py [--scenario test-1] [--mode reactive]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from centauro_payload_walk.cli.up import run_graph
from centauro_payload_walk.graph_parameters import graph_starts
from centauro_payload_walk.ros_env import apply_local_dds_defaults
from centauro_payload_walk.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="test-1")
    parser.add_argument("--mode", default="reactive", choices=("reactive", "nominal"))
    args = parser.parse_args()
    apply_local_dds_defaults()
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    with tempfile.TemporaryDirectory() as tmp:
        results = Path(tmp)
        started = time.monotonic()
        nodes = graph_starts(args.scenario, args.mode, results_dir=str(results))
        code = run_graph(nodes, 1800.0, quiet=True, total_sim_s=load_scenario(args.scenario).duration_s)
        wall = time.monotonic() - started
        metrics = json.loads((results / "metrics.json").read_text())
    sim = metrics["duration_s"]
    print(f"\nnode graph, {args.scenario} {args.mode}, lockstep, {os.cpu_count()} cores, exit {code}")
    print(f"sim time {sim:.1f} s, wall time {wall:.1f} s (incl. ~5 s start-up): real-time factor {sim / wall:.2f}")
    print("| node | loop p50 [ms] | loop p99 [ms] | loop max [ms] | deadline misses | rejected inputs |")
    print("|---|---:|---:|---:|---:|---:|")
    for node, values in sorted(metrics["loop_times"].get("nodes", {}).items()):
        print(f"| {node} | {values['loop_time_p50_ms']:.2f} | {values['loop_time_p99_ms']:.2f} | "
              f"{values['loop_time_max_ms']:.2f} | {values['deadline_misses']:.0f} | {values['rejected_inputs']:.0f} |")


if __name__ == "__main__":
    main()
