"""The fault table of README "Faults": real signals to the node processes of `payload_walk up` (test-1 reactive,
2 x 10 kg, walking at 0.05 m/s from 2 s), one graph run per row group, the same runs as test/test_fault_injection.py.

    .venv/bin/python bench/bench_faults.py [--only respawn,kill,stop]

Rows: SIGKILL of the estimator, planner and controller with `--respawn` (one run, 4 / 11 / 18 s); SIGKILL of each
without it (one run each, at 5 s); SIGSTOP of each, then SIGCONT once the sim clock went 1.4 s on (one run, 4 / 9 /
14 s; CI's 2 s wall-clock pauses at ~1x real time, the same fault on any machine's load).
Columns (sim time unless said): fell (judged metrics of the run), time from the signal to the degraded mode of the
node that notices (the planner for the estimator, the controller for the planner, the simulator for the
controller: its /diagnostics `degraded_*_since_s`), time from the signal to leaving that mode, how far the true
pelvis walked from then to the end of the run, and the graph's real-time factor (sim over wall time) in the 2 s
before the signal and from the signal to the recovery (or the end). Wall-clock figures depend on the machine's
load: its load average is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from conftest import SpinningExecutor
from fault_injection import PAUSE_RUN_S, RESPAWN_RUN_S, Fault, pause_faults, respawn_faults, run_with_faults

from centauro_payload_walk.ros_env import apply_local_dds_defaults

NODES = ("com_estimator", "com_planner", "whole_body_controller")
HEADER = ("| fault | respawn | fell | to degraded [s] | to recover [s] | walked after recovery [m] | "
          "real-time factor before / during |\n|---|---|---|---:|---:|---:|---|")


def runs(only: set[str]) -> list[tuple[str, list[Fault], float, bool]]:
    """(label, faults, duration [s], respawn) of each graph run."""
    plan = []
    if "respawn" in only:
        plan.append(("kill with respawn", respawn_faults(), RESPAWN_RUN_S, True))
    if "kill" in only:
        plan += [(f"kill {node}", [Fault(5.0, node, "kill")], 13.0, False) for node in NODES]
    if "stop" in only:
        plan.append(("stop 1.4 s of sim time", pause_faults(), PAUSE_RUN_S, False))
    return plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default="respawn,kill,stop")
    args = parser.parse_args()
    apply_local_dds_defaults()
    import rclpy

    rclpy.init()
    load_before = os.getloadavg()
    rows = []
    try:
        for label, faults, duration_s, respawn in runs(set(args.only.split(","))):
            print(f"== {label} (ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')})", flush=True)
            spinner = SpinningExecutor()
            with tempfile.TemporaryDirectory(prefix="bench_faults_") as tmp:
                try:
                    run = run_with_faults(spinner, Path(tmp), faults, duration_s, respawn)
                finally:
                    spinner.shutdown()
            rows += run.table_rows(respawn)
            print(f"   exit {run.returncode}\n" + "\n".join(run.table_rows(respawn)), flush=True)
    finally:
        rclpy.try_shutdown()
    load_after = os.getloadavg()
    print(f"\nload average (1, 5, 15 min) before: {' '.join(f'{v:.1f}' for v in load_before)}, after: "
          f"{' '.join(f'{v:.1f}' for v in load_after)} ({os.cpu_count()} cores)")
    print(HEADER)
    print("\n".join(rows))


if __name__ == "__main__":
    main()
