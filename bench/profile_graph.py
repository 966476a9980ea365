"""Where each node's CPU goes: a profile of every node process during one node-graph run, in categories.

    .venv/bin/python bench/profile_graph.py [--profiler cprofile|py-spy] [--seconds 30] [--record] [--realtime]

Runs test-1 (reactive, shortened to `--seconds` of sim time) through `payload_walk up`'s node list and sorts each
node's main-thread CPU into categories: publish = serialisation + DDS write inside rclpy's publish; executor =
rclpy's EventsExecutor in C++ (DDS take, deserialisation into Python messages, dispatch; raw subscriptions skip the
deserialisation); conversion = ros/to_msg.py, ros/from_msg.py, ros/cdr_layout.py and the generated message classes;
core = the estimator/planner/controller packages with pinocchio/proxsuite below them; physics =
sim_bridge/simulation.py with MuJoCo below it; "other threads" = the CPU of every other thread of the process (Fast
DDS's receive and event threads), from /proc.

--profiler cprofile (default): every node runs cProfile on its main thread's CPU time (time.thread_time, so
waiting costs nothing) while it spins (ros/node_main.py, PAYLOAD_WALK_CPROFILE) and writes it at exit; a function's
own time goes to its file's category, a C function's (publish, spin_once, numpy) to its callers' in proportion.
cProfile's per-call overhead inflates the Python side somewhat: read shares, not absolute times.
--profiler py-spy: py-spy samples (wall time, GIL held) by the first frame from the leaf up that falls in a
category; a sample in the EventsExecutor's spin_once with no Python frame below it is executor work in C++ (it
releases the GIL while it waits). py-spy is a developer tool (pip install py-spy; needs ptrace rights), never a
project dependency.

Also, per process: where its main thread's wall time went (on a core, runnable but waiting for one, idle: /proc
schedstat), and with --record the messages per sim second of each topic (the bag's counts over its log-time span),
who writes and who reads it (the graph's endpoints, asked once after --settle-s), and per process the messages it
receives and the deliveries its writers make (one per reading process).
"""

from __future__ import annotations

import argparse
import os
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from graph_run import main_thread_schedstat_seconds, short_scenario, thread_cpu_seconds

from centauro_payload_walk import controller_in_bridge
from centauro_payload_walk.cli.process_graph import ProcessGraph
from centauro_payload_walk.graph_parameters import graph_starts
from centauro_payload_walk.ros.node_main import PROFILE_ENV
from centauro_payload_walk.ros_env import apply_local_dds_defaults

RATE_HZ = 100
IDLE = "idle (in rcl_wait)"
EXECUTOR_CPP = "executor (EventsExecutor C++: take, deserialise, dispatch)"
PUBLISH = "publish (serialize + DDS write)"
OTHER = "other (imports, start-up, threads)"
# (category, predicate on "file:function"), checked from the leaf frame up; the first frame that matches decides.
CATEGORIES: list[tuple[str, tuple[str, ...]]] = [
    (PUBLISH, ("rclpy/publisher.py", "method 'publish")),
    ("take (DDS read + deserialize)", ("executors.py:_take_subscription", "executors.py:take_message",
                                       "rclpy/subscription.py")),
    ("message conversion", ("ros/to_msg.py", "ros/from_msg.py", "ros/cdr_layout.py", "_msgs/msg/_",
                            "builtin_interfaces/msg/", "rosgraph_msgs/msg/", "rclpy/serialization.py")),
    ("bag writing", ("recording/",)),
    ("judging (analysis)", ("analysis/",)),
    ("physics (MuJoCo + ground truth)", ("sim_bridge/simulation.py", "sim_bridge/mujoco_model.py")),
    ("core compute", ("centauro_payload_walk/estimator/", "centauro_payload_walk/controller/",
                      "centauro_payload_walk/planner/", "centauro_payload_walk/qp_solver.py",
                      "centauro_payload_walk/geometry2d.py", "centauro_payload_walk/sensor_samples.py",
                      "centauro_payload_walk/validation.py")),
    ("diagnostics + loop stats", ("ros/diagnostics.py", "loop_stats.py")),
    (EXECUTOR_CPP, ("ros/node_main.py:run_node", "spin_once", "spin_until_future_complete")),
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
    return OTHER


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


def read_cprofile(path: Path) -> Counter[str]:
    """Own CPU time per category [s]; a function in no category (C functions, numpy, the standard library) passes
    its own time to its callers in proportion to the time it spent for each (cProfile's callers)."""
    counts: Counter[str] = Counter()
    if not path.exists():
        return counts
    stats = pstats.Stats(str(path)).stats  # type: ignore[attr-defined]
    shares: dict[tuple[str, int, str], dict[str, float]] = {}

    def own(func: tuple[str, int, str]) -> str | None:
        key = f"{func[0]}:{func[2]}"
        return next((category for category, patterns in CATEGORIES if any(p in key for p in patterns)), None)

    def share(func: tuple[str, int, str], depth: int) -> dict[str, float]:
        if func in shares:
            return shares[func]
        category = own(func)
        callers = stats[func][4] if func in stats else {}
        total = sum(v[2] for v in callers.values())
        if category is None and (depth > 40 or total <= 0.0):
            category = OTHER
        if category is not None:
            shares[func] = {category: 1.0}
            return shares[func]
        shares[func] = {OTHER: 1.0}  # while it is being worked out: a recursion ends here
        mix: Counter[str] = Counter()
        for caller, v in callers.items():
            for name, fraction in share(caller, depth + 1).items():
                mix[name] += fraction * v[2] / total
        shares[func] = dict(mix)
        return shares[func]

    for func, (_, _, own_s, _, _) in stats.items():
        for name, fraction in share(func, 0).items():
            counts[name] += own_s * fraction
    return counts


def topic_census() -> dict[str, tuple[set[str], set[str]]]:
    """topic -> (names of the nodes writing it, names of the nodes reading it), from the running graph (a listener
    in its own rclpy context; itself excluded)."""
    import rclpy
    import rclpy.signals

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("profile_graph_census", context=context)
    try:
        time.sleep(2.0)  # discovery
        census: dict[str, tuple[set[str], set[str]]] = {}
        for name, _ in node.get_topic_names_and_types():
            writers = {i.node_name for i in node.get_publishers_info_by_topic(name)} - {node.get_name()}
            readers = {i.node_name for i in node.get_subscriptions_info_by_topic(name)} - {node.get_name()}
            census[name] = (writers, readers)
        return census
    finally:
        node.destroy_node()
        context.try_shutdown()


def print_deliveries(census: dict[str, tuple[set[str], set[str]]], bag: Path, processes: list[str]) -> None:
    """Messages per sim second per topic (the recorder's bag: every topic; its metadata's counts over its log-time
    span) and, per process, what it receives and what its writers deliver (one delivery per reading process)."""
    info = yaml.safe_load((bag / "metadata.yaml").read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    span_s = info["duration"]["nanoseconds"] * 1e-9
    rates = {t["topic_metadata"]["name"]: t["message_count"] / span_s for t in info["topics_with_message_count"]}
    process_of = {node: process for process in processes for node in process.split("+")}
    received: Counter[str] = Counter()
    delivered: Counter[str] = Counter()
    topics: Counter[str] = Counter()
    print(f"\nmessages per sim second by topic (bag over {span_s:.1f} s of sim time; readers = reading processes)")
    print("| topic | msgs per sim s | writer | readers |")
    print("|---|---:|---|---|")
    for name, rate in sorted(rates.items(), key=lambda item: (-item[1], item[0])):
        writers, readers = census.get(name, (set(), set()))
        reading = sorted({process_of.get(r, r) for r in readers})
        for process in reading:
            received[process] += rate
            topics[process] += 1
        for process in sorted({process_of.get(w, w) for w in writers}):
            delivered[process] += rate * sum(1 for r in reading if r != process)
        print(f"| {name} | {rate:.0f} | {', '.join(sorted(writers)) or '-'} | {', '.join(reading) or '-'} |")
    print("\nper process: messages received, topics read, deliveries its writers make [per sim s]")
    print("| process | received | topics read | deliveries sent |")
    print("|---|---:|---:|---:|")
    for process in sorted(set(received) | set(delivered)):
        print(f"| {process} | {received[process]:.0f} | {topics[process]} | {delivered[process]:.0f} |")
    print(f"| all | {sum(received.values()):.0f} | - | {sum(delivered.values()):.0f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profiler", default="cprofile", choices=("cprofile", "py-spy"))
    parser.add_argument("--py-spy", default=shutil.which("py-spy") or "py-spy")
    parser.add_argument("--seconds", type=float, default=30.0, help="sim time of the shortened test-1")
    parser.add_argument("--mode", default="reactive", choices=("reactive", "nominal"))
    parser.add_argument("--record", action="store_true", help="also run and profile the bag recorder")
    parser.add_argument("--realtime", action="store_true", help="real-time mode instead of lockstep")
    parser.add_argument("--controller-in-bridge", action=argparse.BooleanOptionalAction, default=None,
                        help="the controller in the simulator's loop, one process (default: as payload_walk up, "
                             "in real time)")
    parser.add_argument("--settle-s", type=float, default=8.0, help="wall time before sampling starts")
    parser.add_argument("--keep", type=Path, help="copy each node's profile (cProfile .prof / py-spy raw) here")
    parser.add_argument("--top", type=int, default=0, help="cprofile: print each node's N largest own CPU times")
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
        cprofile = args.profiler == "cprofile"
        if cprofile:  # the whole spin (start-up excluded); CPU from /proc from settle-s on, as with py-spy
            (Path(tmp) / "prof").mkdir()
            os.environ[PROFILE_ENV] = str(Path(tmp) / "prof")
        fused = controller_in_bridge.choose(args.controller_in_bridge, args.realtime, False)
        with ProcessGraph(nodes, quiet=True, controller_in_bridge=fused) as graph:
            time.sleep(args.settle_s)
            pids = graph.pids()
            cpu_before = {name: thread_cpu_seconds(pid) or (0.0, 0.0) for name, pid in pids.items()}
            sched_before = {name: main_thread_schedstat_seconds(pid) or (0.0, 0.0) for name, pid in pids.items()}
            started = time.monotonic()
            for name, pid in pids.items():
                profiles[name] = Path(tmp) / ("prof" if cprofile else "") / f"{name}.{'prof' if cprofile else 'txt'}"
                if cprofile:
                    continue
                spies.append(subprocess.Popen(
                    [args.py_spy, "record", "--pid", str(pid), "--rate", str(RATE_HZ), "--format", "raw", "--gil",
                     "--output", str(profiles[name])],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            census = topic_census() if bag is not None else {}
            cpu_now, sched_now = dict(cpu_before), dict(sched_before)
            while "scenario_driver" not in graph.dead():
                for name, pid in pids.items():
                    cpu_now[name] = thread_cpu_seconds(pid) or cpu_now[name]
                    sched_now[name] = main_thread_schedstat_seconds(pid) or sched_now[name]
                time.sleep(0.2)
            sampled_s = time.monotonic() - started
            for spy in spies:
                spy.send_signal(2)
            for spy in spies:
                spy.wait(timeout=60)
        if cprofile:  # a process names its file after its nodes in the order it built them
            written = {frozenset(p.stem.split("+")): p for p in (Path(tmp) / "prof").glob("*.prof")}
            profiles = {name: written.get(frozenset(name.split("+")), path) for name, path in profiles.items()}
        print(f"\nprofile: test-1 {args.mode}, {args.seconds:g} s sim, "
              f"{'real-time' if args.realtime else 'lockstep'}{', recording' if args.record else ''}, "
              f"{os.cpu_count()} cores, {sampled_s:.0f} s wall, "
              f"{'cProfile (main-thread CPU)' if cprofile else f'py-spy at {RATE_HZ} Hz'}")
        summary: dict[str, tuple[float, dict[str, float]]] = {}
        for name, path in profiles.items():
            leaves: Counter[tuple[str, str]] = Counter()
            counts = read_cprofile(path) if cprofile else read_raw(path, leaves)
            if args.keep is not None and path.exists():
                args.keep.mkdir(parents=True, exist_ok=True)
                shutil.copy(path, args.keep / path.name)
            if cprofile and args.top and path.exists():
                print(f"\n{name}: the {args.top} largest own CPU times [s] (cProfile)")
                pstats.Stats(str(path)).sort_stats("tottime").print_stats(args.top)
            if os.environ.get("PROFILE_LEAVES"):
                for (category, leaf), n in leaves.most_common(12):
                    print(f"    {n / RATE_HZ:6.1f} s  {category}: {leaf}")
            idle = counts.pop(IDLE, 0)
            busy = max(sum(counts.values()), 1)
            main_s = cpu_now[name][0] - cpu_before[name][0]
            others_s = cpu_now[name][1] - cpu_before[name][1]
            cpu_s = main_s + others_s
            idle_note = "" if cprofile else f"; main thread idle in {100 * idle / max(idle + busy, 1):.0f} % of samples"
            print(f"\n{name}: {cpu_s:.1f} s CPU in {sampled_s:.0f} s wall ({cpu_s / sampled_s:.2f} of a core)"
                  + idle_note)
            print("| category | CPU [s] | share of the process [%] |")
            print("|---|---:|---:|")
            rows = [(c, main_s * n / busy) for c, n in counts.most_common()]
            rows.append(("other threads (Fast DDS)", others_s))
            for category, seconds in sorted(rows, key=lambda row: -row[1]):
                print(f"| {category} | {seconds:.1f} | {100 * seconds / max(cpu_s, 1e-9):.0f} |")
            summary[name] = (cpu_s, {category: 100 * seconds / max(cpu_s, 1e-9) for category, seconds in rows})
        print("\nwhere each main thread's wall time goes [%] (its /proc schedstat over the sampled span): computing, "
              "runnable but waiting for a core, and idle (waiting for input: in lockstep the bridge's barrier)")
        print("| process | computing | waiting for a core | idle |")
        print("|---|---:|---:|---:|")
        for name in profiles:
            run_s = sched_now[name][0] - sched_before[name][0]
            queued_s = sched_now[name][1] - sched_before[name][1]
            idle_s = max(sampled_s - run_s - queued_s, 0.0)
            print(f"| {name} | {100 * run_s / sampled_s:.0f} | {100 * queued_s / sampled_s:.0f} | "
                  f"{100 * idle_s / sampled_s:.0f} |")
        if bag is not None and (bag / "metadata.yaml").exists():
            print_deliveries(census, bag, list(pids))
        columns = sorted({c for _, shares in summary.values() for c in shares},
                         key=lambda c: -sum(shares.get(c, 0.0) * cpu for cpu, shares in summary.values()))
        print("\nshare of each node's CPU [%]\n| node | CPU [s] | " + " | ".join(columns) + " |")
        print("|---|---:|" + "---:|" * len(columns))
        for name, (cpu_s, shares) in summary.items():
            print(f"| {name} | {cpu_s:.1f} | " + " | ".join(f"{shares.get(c, 0.0):.0f}" for c in columns) + " |")


if __name__ == "__main__":
    main()
