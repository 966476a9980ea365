"""The fault table of README "Faults": real signals to the node processes of `payload_walk up` (test-1 reactive,
2 x 10 kg, walking at 0.05 m/s from 2 s), one graph run per row group, the same runs as test/test_fault_injection.py.

    .venv/bin/python bench/bench_faults.py [--only respawn,kill,stop] [--repeat N] [--keep DIR]

Rows: SIGKILL of the estimator, planner and controller with `--respawn` (one run, 4 / 11 / 18 s, with the test's
runtime change of the planner's step_height_m at 8 s, read back from the restarted planner); SIGKILL of each
without it (one run each, at 5 s); SIGSTOP of each, then SIGCONT once the sim clock went 1.4 s on (one run, 4 / 9 /
14 s; CI's 2 s wall-clock pauses at ~1x real time, the same fault on any machine's load).
Columns (sim time unless said): fell (judged metrics of the run), time from the signal to the degraded mode of the
node that notices (the planner for the estimator, the controller for the planner, the simulator for the
controller: its /diagnostics `degraded_*_since_s`), time from the signal to leaving that mode, how far the true
pelvis walked from then to the end of the run, and the graph's real-time factor (sim over wall time) in the 2 s
before the signal and from the signal to the recovery (or the end). Wall-clock figures depend on the machine's
load: its load average is printed. `--repeat N` plays each run N times and counts the falls; `--keep DIR` records
each run (`payload_walk up --record`, the topics of RECORDED: not the 200 Hz joint states, which slow the graph
most) and keeps its bag, judged metrics.json and log in DIR/<run>-<k>/, so a rare failure comes with its data.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import tempfile
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))
from conftest import SpinningExecutor
from fault_injection import (
    PAUSE_RUN_S,
    RESPAWN_RUN_S,
    Fault,
    FaultRun,
    PlannerRetune,
    pause_faults,
    respawn_faults,
    run_with_faults,
)

from centauro_payload_walk.ros_env import apply_local_dds_defaults

NODES = ("com_estimator", "com_planner", "whole_body_controller")
# What --keep records: enough to replay a fall (truth, estimate, references and contact flags, model, commands,
# degraded modes), without the joint states (`payload_walk analyze` judges the bag all the same)
RECORDED = ("/clock /sim/ground_truth/odom /imu/data /com_estimator/base_odom /com_estimator/com_offset "
            "/com_planner/reference /com_planner/contacts /cmd_vel /whole_body_controller/model_odom "
            "/whole_body_controller/joint_command /diagnostics /rosout")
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
    parser.add_argument("--repeat", type=int, default=1, help="plays of each run")
    parser.add_argument("--keep", type=Path, default=None, help="record each run and keep it here")
    args = parser.parse_args()
    apply_local_dds_defaults()
    import rclpy

    rclpy.init()
    load_before = os.getloadavg()
    rows: list[str] = []
    falls: list[tuple[str, bool, float | None]] = []  # (run, fell, at [s])
    try:
        only = set(args.only.split(","))
        for index, play in itertools.product(range(len(runs(only))), range(args.repeat)):
            label, faults, duration_s, respawn = runs(only)[index]  # fresh Fault rows: a run fills them in
            print(f"== {label}, play {play + 1} of {args.repeat} (ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')}, "
                  f"load {os.getloadavg()[0]:.1f})", flush=True)
            run, read_back = _play(faults, duration_s, respawn, args.keep, f"{label.replace(' ', '_')}-{play + 1}")
            rows += run.table_rows(respawn)
            fell = run.metrics.get("falls", {})  # no metrics: counted as fallen (the run did not judge itself)
            falls.append((label, bool(fell.get("fell", True)), fell.get("time_s")))
            print(f"   exit {run.returncode}, fell: {fell.get('time_s') if falls[-1][1] else 'no'}"
                  + (f", step_height_m read back {read_back}" if respawn else "") + "\n"
                  + "\n".join(run.table_rows(respawn)), flush=True)
    finally:
        rclpy.try_shutdown()
    load_after = os.getloadavg()
    print(f"\nload average (1, 5, 15 min) before: {' '.join(f'{v:.1f}' for v in load_before)}, after: "
          f"{' '.join(f'{v:.1f}' for v in load_after)} ({os.cpu_count()} cores)")
    print(HEADER)
    print("\n".join(rows))
    for label in dict.fromkeys(name for name, _, _ in falls):
        plays = [(fell, at) for name, fell, at in falls if name == label]
        print(f"{label}: fell in {sum(fell for fell, _ in plays)} of {len(plays)} plays "
              f"(at {[at for fell, at in plays if fell]} s)")


def _play(faults: list[Fault], duration_s: float, respawn: bool, keep: Path | None,
          name: str) -> tuple[FaultRun, list[object]]:
    """One graph run and, with respawn, the step_height_m read back from the restarted planner; recorded into
    keep/name with its metrics and log if `keep`."""
    spinner = SpinningExecutor()
    with tempfile.TemporaryDirectory(prefix="bench_faults_") as tmp:
        out = Path(tmp) if keep is None else keep / name
        out.mkdir(parents=True, exist_ok=True)
        extra: tuple[str, ...] = ()
        if keep is not None:
            recorder = out / "recorder.yaml"
            recorder.write_text(yaml.safe_dump({"bag_recorder": {"ros__parameters": {"topics": RECORDED}}}))
            extra = ("--record", str(out / "bag"), "--params-file", str(recorder))
        try:
            retune = PlannerRetune(spinner) if respawn else None
            run = run_with_faults(spinner, out, faults, duration_s, respawn, extra_args=extra,
                                  actions=retune.actions(faults) if retune else ())
        finally:
            spinner.shutdown()
        if keep is not None:
            (out / "output.log").write_text(run.output)
    return run, retune.read_back_m if retune else []


if __name__ == "__main__":
    main()
