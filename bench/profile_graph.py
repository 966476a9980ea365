"""Where each node's CPU goes: py-spy samples of every node process during one node-graph run, in categories.

    .venv/bin/python bench/profile_graph.py [--py-spy /path/to/py-spy] [--seconds 30] [--record] [--realtime]

Runs test-1 (reactive, shortened to `--seconds` of sim time) through `payload_walk up`'s node list, attaches
`py-spy record --format raw` to each node process after start-up, and sorts every sample by the first frame from the
leaf up that falls in a category (publish = serialisation + DDS write inside rclpy's publish; take = DDS read +
deserialisation inside the executor's take; conversion = ros/to_msg.py, ros/from_msg.py and the generated message
classes; core = the estimator/planner/controller packages with pinocchio/proxsuite below them; physics =
sim_bridge/simulation.py with MuJoCo below it; executor = the rest of rclpy). py-spy sees Python threads only:
py-spy samples wall time (a thread waiting for a core counts too), so each category's CPU is the main thread's
CPU time (from /proc) times the category's share of the samples that were not idle in rcl_wait; "other threads" is
the CPU of every other thread of the process (Fast DDS's receive and event threads), also from /proc.
py-spy is a developer tool (pip install py-spy; it needs root or ptrace rights), never a project dependency.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from graph_run import short_scenario, thread_cpu_seconds

from centauro_payload_walk.cli.process_graph import ProcessGraph
from centauro_payload_walk.graph_parameters import graph_starts
from centauro_payload_walk.ros_env import apply_local_dds_defaults

RATE_HZ = 100
IDLE = "idle (in rcl_wait)"
# (category, predicate on "file:function"), checked from the leaf frame up; the first frame that matches decides.
CATEGORIES: list[tuple[str, tuple[str, ...]]] = [
    ("publish (serialize + DDS write)", ("rclpy/publisher.py",)),
    ("take (DDS read + deserialize)", ("executors.py:_take_subscription", "executors.py:take_message",
                                       "rclpy/subscription.py")),
    ("message conversion", ("ros/to_msg.py", "ros/from_msg.py", "_msgs/msg/_", "builtin_interfaces/msg/",
                            "rosgraph_msgs/msg/")),
    ("bag writing", ("recording/",)),
    ("judging (analysis)", ("analysis/",)),
    ("physics (MuJoCo + ground truth)", ("sim_bridge/simulation.py", "sim_bridge/mujoco_model.py")),
    ("core compute", ("centauro_payload_walk/estimator/", "centauro_payload_walk/controller/",
                      "centauro_payload_walk/planner/", "centauro_payload_walk/qp_solver.py",
                      "centauro_payload_walk/geometry2d.py", "centauro_payload_walk/sensor_samples.py",
                      "centauro_payload_walk/validation.py")),
    ("diagnostics + loop stats", ("ros/diagnostics.py", "loop_stats.py")),
    ("node glue (callbacks)", ("centauro_payload_walk/ros/", "sim_bridge/bridge_node.py", "ros/input_wait.py")),
    ("executor (rclpy)", ("rclpy/",)),
]


def _wait_line() -> str:
    """'rclpy/executors.py:<line>' of the executor's blocking wait_set.wait call."""
    import rclpy.executors

    lines = Path(rclpy.executors.__file__).read_text(encoding="utf-8").splitlines()
    return f"rclpy/executors.py:{next(i + 1 for i, line in enumerate(lines) if 'wait_set.wait(' in line)})"


WAIT_LINE = _wait_line()


def categorise(stack: str) -> str:
    """`stack`: py-spy raw frames root;...;leaf, each 'function (file:line)'."""
    frames = stack.split(";")
    if frames[-1].endswith(f"({WAIT_LINE})"):
        return IDLE
    for frame in reversed(frames):
        function, _, location = frame.partition(" (")
        key = f"{location.rsplit(':', 1)[0]}:{function.strip()}"
        for category, patterns in CATEGORIES:
            if any(p in key for p in patterns):
                return category
    return "other (imports, start-up, threads)"


def read_raw(path: Path, leaves: Counter[tuple[str, str]] | None = None) -> Counter[str]:
    counts: Counter[str] = Counter()
    if not path.exists():
        return counts
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        stack, _, count = line.rpartition(" ")
        if stack and count.isdigit():
            category = categorise(stack)
            counts[category] += int(count)
            if leaves is not None:
                leaves[(category, ";".join(stack.split(";")[-3:]))] += int(count)
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--py-spy", default=shutil.which("py-spy") or "py-spy")
    parser.add_argument("--seconds", type=float, default=30.0, help="sim time of the shortened test-1")
    parser.add_argument("--mode", default="reactive", choices=("reactive", "nominal"))
    parser.add_argument("--record", action="store_true", help="also run and profile the bag recorder")
    parser.add_argument("--realtime", action="store_true", help="real-time mode instead of lockstep")
    parser.add_argument("--settle-s", type=float, default=8.0, help="wall time before sampling starts")
    args = parser.parse_args()
    apply_local_dds_defaults()
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    with tempfile.TemporaryDirectory() as tmp:
        scenario = short_scenario(Path(tmp), args.seconds)
        bag = Path(tmp) / "bag" if args.record else None
        nodes = graph_starts(str(scenario), args.mode, bag_path=None if bag is None else str(bag),
                             results_dir=str(Path(tmp) / "judged"), realtime=args.realtime)
        profiles: dict[str, Path] = {}
        spies: list[subprocess.Popen[bytes]] = []
        with ProcessGraph(nodes, quiet=True) as graph:
            time.sleep(args.settle_s)
            pids = graph.pids()
            cpu_before = {name: thread_cpu_seconds(pid) or (0.0, 0.0) for name, pid in pids.items()}
            started = time.monotonic()
            for name, pid in pids.items():
                profiles[name] = Path(tmp) / f"{name}.txt"
                spies.append(subprocess.Popen(
                    [args.py_spy, "record", "--pid", str(pid), "--rate", str(RATE_HZ), "--format", "raw", "--gil",
                     "--output", str(profiles[name])],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            cpu_now = dict(cpu_before)
            while "scenario_driver" not in graph.dead():
                for name, pid in pids.items():
                    cpu_now[name] = thread_cpu_seconds(pid) or cpu_now[name]
                time.sleep(0.2)
            sampled_s = time.monotonic() - started
            for spy in spies:
                spy.send_signal(2)
            for spy in spies:
                spy.wait(timeout=60)
        print(f"\nprofile: test-1 {args.mode}, {args.seconds:g} s sim, "
              f"{'real-time' if args.realtime else 'lockstep'}{', recording' if args.record else ''}, "
              f"{os.cpu_count()} cores, sampled {sampled_s:.0f} s wall at {RATE_HZ} Hz with py-spy")
        for name, path in profiles.items():
            leaves: Counter[tuple[str, str]] = Counter()
            counts = read_raw(path, leaves)
            if os.environ.get("PROFILE_LEAVES"):
                for (category, leaf), n in leaves.most_common(12):
                    print(f"    {n / RATE_HZ:6.1f} s  {category}: {leaf}")
            idle = counts.pop(IDLE, 0)
            busy = max(sum(counts.values()), 1)
            main_s = cpu_now[name][0] - cpu_before[name][0]
            others_s = cpu_now[name][1] - cpu_before[name][1]
            cpu_s = main_s + others_s
            print(f"\n{name}: {cpu_s:.1f} s CPU in {sampled_s:.0f} s wall ({cpu_s / sampled_s:.2f} of a core); "
                  f"main thread idle in {100 * idle / max(idle + busy, 1):.0f} % of the samples")
            print("| category | CPU [s] | share of the process [%] |")
            print("|---|---:|---:|")
            rows = [(c, main_s * n / busy) for c, n in counts.most_common()]
            rows.append(("other threads (Fast DDS)", others_s))
            for category, seconds in sorted(rows, key=lambda row: -row[1]):
                print(f"| {category} | {seconds:.1f} | {100 * seconds / max(cpu_s, 1e-9):.0f} |")


if __name__ == "__main__":
    main()
