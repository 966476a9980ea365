"""The node graph against the headless runner, side by side in one run: real-time factors, their ratio, CPU per node.

    .venv/bin/python bench/bench_graph.py [--scenario test-1] [--mode reactive] [--seconds 76]
        [--configs lockstep lockstep+record realtime realtime+record] [--variant NAME:VAR=VALUE,...]
        [--bin NAME:/other/venv/bin[,controller_in_bridge=0|1]]
        [--launch NAME:evaluation_nice=N,params_file=PATH,controller_in_bridge=1,rt_priority=N]
        [--repeat 1] [--keep DIR]

First the headless runner (sim_bridge/headless_runner.py) runs the scenario for `--seconds` in this process; then
`payload_walk up`'s node list runs it once per configuration (lockstep or real-time, with or without the bag
recorder) and per variant (environment variables, e.g. PAYLOAD_WALK_EXECUTOR=single, or the executables of another
venv, e.g. a checkout of main: the before/after of a change in the same run, each with its own launcher; or this
tree's launcher options: the scenario driver's and recorder's nice increment, a parameter file). Per run: the
graph's real-time
factor (sim time over wall time, both counted from 1 s of sim time on, i.e. without the start-up), its ratio to
the headless runner's, each node's CPU time per simulated second over the same span (/proc, all threads), the
controller's missed ticks and each node's loop p99 against its period (/diagnostics), the judged true-ZMP share.
`--keep DIR` keeps each run's bag, judged metrics.json and its nodes' log in DIR/run<k>/ (else they go to a
temporary directory).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TextIO

sys.path.insert(0, str(Path(__file__).resolve().parent))
from graph_run import process_cpu_seconds, process_run_queue_seconds, short_scenario

from centauro_payload_walk import controller_in_bridge
from centauro_payload_walk.cli.process_graph import ProcessGraph
from centauro_payload_walk.graph_parameters import NodeStart, graph_starts
from centauro_payload_walk.ros_env import apply_local_dds_defaults
from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

_SKIP_SIM_S = 1.0  # start-up (imports, model loading, discovery) ends before: CPU and wall are counted from here


@dataclass(frozen=True)
class Variant:
    name: str
    env: dict[str, str] = field(default_factory=dict)
    bin_dir: Path | None = None  # executables of another venv (None = this one)
    evaluation_nice: int | None = None  # this tree's launcher: nice increment of driver and recorder (None: default)
    params_file: str | None = None  # this tree's launcher: a user parameter file
    groups: tuple[tuple[str, ...], ...] = ()  # this tree's launcher: nodes sharing one process (ros/node_group.py)
    nice: tuple[tuple[str, int], ...] = ()  # this tree's launcher: (node, nice increment) replacing the launcher's
    controller_in_bridge: bool | None = None  # this tree's launcher: the controller in the simulator's loop (None:
    # the launcher's default, controller_in_bridge.choose)
    rt_priority: int | None = None  # this tree's launcher: the loop nodes' top SCHED_FIFO priority (None: default)


@dataclass(frozen=True)
class GraphRun:
    label: str
    exit_code: int
    sim_s: float
    rtf: float
    cpu_s: dict[str, float]
    wait_s: dict[str, float]  # node -> time its threads were runnable but waited for a core (/proc schedstat)
    metrics: dict
    status: dict[str, dict[str, float]]  # node -> the last numeric /diagnostics values


class DiagnosticsListener:
    """Keeps the last numeric /diagnostics values of every node (its own rclpy context, spun in a thread)."""

    def __init__(self) -> None:
        import threading

        import rclpy
        import rclpy.signals
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from centauro_payload_walk.analysis.run_data import numeric_values
        from centauro_payload_walk.contract import topic_name

        self.last: dict[str, dict[str, float]] = {}
        self._context = rclpy.Context()
        rclpy.init(context=self._context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self._node = rclpy.create_node("bench_graph_diagnostics", context=self._context)

        def on_status(msg: DiagnosticArray) -> None:
            for status in msg.status:
                self.last[status.name] = numeric_values(status)

        self._node.create_subscription(DiagnosticArray, topic_name("diagnostics"), on_status, 50)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self._context.ok():
                self._executor.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass

    def close(self) -> None:
        self._context.try_shutdown()
        self._thread.join(timeout=2.0)
        self._node.destroy_node()


def _variant(text: str, with_bin: bool) -> Variant:
    name, _, rest = text.partition(":")
    if with_bin:  # NAME:/path/bin[,controller_in_bridge=0|1]
        path, _, option = rest.partition(",")
        fused = option.partition("=")[2] if option.startswith("controller_in_bridge=") else None
        return Variant(name, bin_dir=Path(path), controller_in_bridge=None if fused is None else fused in ("1", "true"))
    if not rest or rest.startswith(("evaluation_nice=", "params_file=", "groups=", "nice=",
                                    "controller_in_bridge=", "rt_priority=")):
        items = dict(item.split("=", 1) for item in rest.split(",") if item)
        options = {k: v for k, v in items.items() if not k.isupper()}
        env = {k: v for k, v in items.items() if k.isupper()}  # an environment variable beside the options
        priority = options.get("rt_priority")
        nice = options.get("evaluation_nice")
        groups = tuple(tuple(g.split("+")) for g in options.get("groups", "").split("/") if g)
        nodes_nice = tuple((n, int(v)) for n, _, v in (item.partition(":") for item in
                                                         options.get("nice", "").split("/") if item))
        return Variant(name, env=env, evaluation_nice=None if nice is None else int(nice),
                       rt_priority=None if priority is None else int(priority),
                       params_file=options.get("params_file"), groups=groups, nice=nodes_nice,
                       controller_in_bridge=None if "controller_in_bridge" not in options
                       else options["controller_in_bridge"] in ("1", "true"))
    env = dict(item.split("=", 1) for item in rest.split(",") if item)
    return Variant(name, env=env)


_STARTS_SCRIPT = """
import dataclasses, json, sys
from centauro_payload_walk.graph_parameters import NodeStart, graph_starts
scenario, mode, bag_path, results_dir, realtime = json.loads(sys.argv[1])
starts = graph_starts(scenario, mode, bag_path=bag_path, results_dir=results_dir, realtime=realtime)
print(json.dumps([dataclasses.asdict(start) for start in starts]))
"""


def _starts_of(bin_dir: Path, arguments: list[object]) -> tuple[NodeStart, ...]:
    """graph_starts as the venv in `bin_dir` computes it, with that venv's executables."""
    output = subprocess.run([str(bin_dir / "python"), "-P", "-c", _STARTS_SCRIPT, json.dumps(arguments)], check=True,
                            capture_output=True, text=True).stdout
    starts = []
    for values in json.loads(output):
        start = NodeStart(**{k: v for k, v in values.items() if k in _NODE_START_FIELDS})
        starts.append(replace(start, executable=str(bin_dir / start.executable)))
    return tuple(starts)


_NODE_START_FIELDS = {f.name for f in fields(NodeStart)}


def run_graph_once(scenario: Path, mode: str, realtime: bool, record: bool, variant: Variant,
                   workdir: Path, log: TextIO | None = None) -> GraphRun:
    """One run of the graph in `workdir` (its bag and judged/metrics.json); its nodes' output to `log` if given."""
    results = workdir / "judged"
    bag = workdir / "bag" if record else None
    bag_path = None if bag is None else str(bag)
    if variant.bin_dir is None:
        nodes = graph_starts(str(scenario), mode, [variant.params_file] if variant.params_file else [],
                             bag_path=bag_path, results_dir=str(results), realtime=realtime,
                             evaluation_nice=variant.evaluation_nice, rt_priority=variant.rt_priority)
        nodes = [replace(n, niceness=dict(variant.nice).get(n.name, n.niceness)) for n in nodes]
    else:  # that venv's own launcher: its parameters, defaults and priorities, not this tree's
        nodes = _starts_of(variant.bin_dir, [str(scenario), mode, bag_path, str(results), realtime])
    saved = {k: os.environ.get(k) for k in variant.env}
    os.environ.update(variant.env)
    cpu: dict[str, float] = {}
    wait: dict[str, float] = {}
    listener = DiagnosticsListener()
    try:
        # --bin (another venv's executables): the same layout choice, its sim_bridge_with_controller
        fused = controller_in_bridge.choose(variant.controller_in_bridge, realtime, False, variant.groups)
        with ProcessGraph(nodes, out=log, quiet=log is None, groups=variant.groups,
                          controller_in_bridge=fused) as graph:
            pids = graph.pids()
            started = time.monotonic()
            base: tuple[float, float, dict[str, float], dict[str, float]] | None = None  # once walking started
            sim_now = wall_now = 0.0
            while "scenario_driver" not in graph.dead() and time.monotonic() - started < 1800:
                for name, pid in pids.items():
                    cpu[name] = process_cpu_seconds(pid) or cpu.get(name, 0.0)
                    wait[name] = process_run_queue_seconds(pid) or wait.get(name, 0.0)
                sim_now = listener.last.get("/sim_bridge", {}).get("sim_time_s", 0.0)
                wall_now = time.monotonic()
                if base is None and sim_now >= _SKIP_SIM_S:
                    base = (sim_now, wall_now, dict(cpu), dict(wait))
                time.sleep(0.25)
            code = graph.dead().get("scenario_driver", 1)
    finally:
        listener.close()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    metrics = json.loads((results / "metrics.json").read_text()) if (results / "metrics.json").exists() else {}
    status = {name.split("/")[-1]: values for name, values in listener.last.items()}
    label = f"{'real-time' if realtime else 'lockstep'}{' + recording' if record else ''}, {variant.name}"
    if base is None or sim_now <= base[0]:
        return GraphRun(label, code, 0.0, 0.0, {}, {}, metrics, status)
    sim_s = sim_now - base[0]
    return GraphRun(label, code, sim_s, sim_s / (wall_now - base[1]),
                    {name: cpu[name] - base[2].get(name, 0.0) for name in cpu},
                    {name: wait[name] - base[3].get(name, 0.0) for name in wait}, metrics, status)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="test-1")
    parser.add_argument("--mode", default="reactive", choices=("reactive", "nominal"))
    parser.add_argument("--seconds", type=float, default=None, help="sim time (default: the scenario's)")
    parser.add_argument("--configs", nargs="+", default=["lockstep", "lockstep+record", "realtime",
                                                         "realtime+record"])
    parser.add_argument("--variant", action="append", default=[], help="NAME:VAR=VALUE,... (environment)")
    parser.add_argument("--bin", action="append", default=[],
                        help="NAME:/path/to/other/venv/bin[,controller_in_bridge=0|1] (default: the launcher's "
                             "layout; a venv without sim_bridge_with_controller needs controller_in_bridge=0 in "
                             "real time)")
    parser.add_argument("--launch", action="append", default=[],
                        help="NAME:evaluation_nice=N,params_file=PATH,groups=A+B/C+D,nice=A:N/B:M,"
                             "controller_in_bridge=0|1,rt_priority=N[,VAR=VALUE] (this tree's launcher options, "
                             "NAME: alone = its defaults; rt_priority: the loop nodes' SCHED_FIFO priorities "
                             "(rt_scheduling.py); an upper-case key is an environment variable of the run; "
                             "groups: nodes sharing one process each, ros/node_group.py; nice: a node's nice "
                             "increment; controller_in_bridge: the controller in the simulator's loop or not, "
                             "default: the launcher's, in it in real time)")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--keep", type=Path, default=None,
                        help="keep each run's bag, metrics.json and graph.log in DIR/run<k>/")
    args = parser.parse_args()
    apply_local_dds_defaults()
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    variants = ([_variant(v, False) for v in args.variant + args.launch] + [_variant(b, True) for b in args.bin])
    variants = variants or [Variant("this branch")]
    seconds = args.seconds or load_scenario(args.scenario).duration_s
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    runs: list[GraphRun] = []
    headless: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        scenario = short_scenario(root, seconds, args.scenario)
        for _ in range(args.repeat):
            result = HeadlessRunner(RunConfig(scenario=load_scenario(str(scenario)),
                                              reactive=args.mode == "reactive")).run()
            headless.append(result.sim_time_s / result.wall_time_s)
            print(f"headless runner: {headless[-1]:.2f}x real time", flush=True)
            for config in args.configs:
                for variant in variants:
                    workdir = root / f"run{len(runs)}"
                    workdir.mkdir()
                    with contextlib.ExitStack() as files:
                        log = files.enter_context(open(workdir / "graph.log", "w")) if args.keep else None
                        run = run_graph_once(scenario, args.mode, config.startswith("realtime"),
                                             config.endswith("+record"), variant, workdir, log)
                    runs.append(run)
                    print(f"{run.label}: exit {run.exit_code}, {run.rtf:.2f}x real time", flush=True)
    headless_rtf = sum(headless) / len(headless)
    print(f"\nnode graph vs headless runner, {args.scenario} {args.mode}, {seconds:g} s sim, {os.cpu_count()} cores, "
          f"started {started}; headless runner {', '.join(f'{h:.2f}' for h in headless)}x real time")
    _print_summary(runs, headless_rtf)
    _print_per_sim_second(runs, "CPU per node [core-seconds per simulated second]", "cpu_s", 2)
    _print_per_sim_second(runs, "run-queue wait per node [s per simulated second]: runnable, waiting for a core "
                          "(/proc schedstat)", "wait_s", 3)
    _print_loops(runs)
    _print_phases(runs)
    _print_misses(runs)


def _zmp_share(metrics: dict) -> float:
    return float(metrics.get("zmp_violation", {}).get("share", float("nan")))


def _print_summary(runs: list[GraphRun], headless_rtf: float) -> None:
    nan = float("nan")
    print("| run | exit | real-time factor | / headless | CPU [core-s per sim s] | controller missed ticks "
          "| command round trip p50 / p99 [ms] | ZMP outside [%] | judged ZMP samples | forward [m] | commanded [m] "
          "| fell |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for run in runs:
        bridge = run.status.get("sim_bridge", {})
        total = sum(run.cpu_s.values()) / max(run.sim_s, 1e-9)
        walked = run.metrics.get("distance_walked", {}).get("forward_m", float("nan"))
        samples = run.metrics.get("zmp_violation", {}).get("samples", "-")
        # a robot that stands (the planner's /cmd_vel stale: a starved driver) walks less than it was told
        commanded = run.metrics.get("tracking", {}).get("commanded_displacement_xy_m", [nan])[0]
        print(f"| {run.label} | {run.exit_code} | {run.rtf:.2f} | {run.rtf / headless_rtf:.2f} | {total:.2f} | "
              f"{bridge.get('missed_ticks', float('nan')):.0f} | {bridge.get('command_round_trip_p50_ms', nan):.1f} "
              f"/ {bridge.get('command_round_trip_p99_ms', nan):.1f} | {100 * _zmp_share(run.metrics):.1f} | "
              f"{samples} | {walked:.2f} | {commanded:.2f} | {run.metrics.get('falls', {}).get('fell', '?')} |")
    for k, run in enumerate(runs):  # what the judge says it could not judge (a bag that began late, ended early)
        for warning in run.metrics.get("warnings", []):
            print(f"run {k + 1} ({run.label}): {warning}")


def _print_per_sim_second(runs: list[GraphRun], title: str, seconds: str, digits: int) -> None:
    """A per-node table of `GraphRun.<seconds>` (node -> s) per simulated second."""
    per_run = [getattr(run, seconds) for run in runs]
    names = sorted({n for values in per_run for n in values})
    print(f"\n{title}")
    print("| run | " + " | ".join(names) + " |")
    print("|---|" + "---:|" * len(names))
    for run, values in zip(runs, per_run):
        cells = [f"{values[n] / max(run.sim_s, 1e-9):.{digits}f}" if n in values else "-" for n in names]
        print(f"| {run.label} | " + " | ".join(cells) + " |")


def _print_loops(runs: list[GraphRun]) -> None:
    print("\nloop time p99 / period [ms] and deadline misses per node, its SCHED_FIFO priority if any (/diagnostics)")
    names = sorted({n for run in runs for n in run.status})
    print("| run | " + " | ".join(names) + " |")
    print("|---|" + "---:|" * len(names))
    for run in runs:
        cells = []
        for name in names:
            v = run.status.get(name)
            # the SCHED_FIFO priority the OS reports for the node's executor thread (rt_scheduling.py), if any
            fifo = f", FIFO {v['rt_priority']:.0f}" if v is not None and v.get("rt_priority", 0) > 0 else ""
            cells.append("-" if v is None else f"{v['loop_time_p99_ms']:.1f} / {v['period_ms']:.0f}, "
                                               f"{v['deadline_misses']:.0f}{fifo}")
        print(f"| {run.label} | " + " | ".join(cells) + " |")


def _print_phases(runs: list[GraphRun]) -> None:
    """The simulator's step, phase by phase (sim_bridge PHASES, LoopPhases), where its /diagnostics has them."""
    from sim_bridge.bridge_node import PHASES

    rows = [(run, run.status.get("sim_bridge", {})) for run in runs]
    names = [p for p in (*PHASES, "total") if any(f"phase_{p}_p99_ms" in bridge for _, bridge in rows)]
    if not names:
        return
    for suffix, what in (("", "wall"), ("_cpu", "thread CPU")):
        print(f"\nsim_bridge step by phase, {what} time p50 / p99 [ms] (last 2000 steps)")
        print("| run | " + " | ".join(names) + " |")
        print("|---|" + "---:|" * len(names))
        for run, bridge in rows:
            cells = [f"{bridge[f'phase_{p}{suffix}_p50_ms']:.2f} / {bridge[f'phase_{p}{suffix}_p99_ms']:.2f}"
                     if f"phase_{p}{suffix}_p99_ms" in bridge else "-" for p in names]
            print(f"| {run.label} | " + " | ".join(cells) + " |")


def _print_misses(runs: list[GraphRun]) -> None:
    """Real time: the simulator's missed ticks by cause (sim_bridge/missed_ticks.py), where the bridge reports it."""
    keys = ("missed_ticks_command_late", "missed_ticks_command_never", "late_command_p50_ms", "late_command_p99_ms",
            "timer_lateness_p50_ms", "timer_lateness_p99_ms", "timer_skipped_periods")
    rows = [(run, run.status.get("sim_bridge", {})) for run in runs if run.label.startswith("real-time")]
    if not any(keys[0] in bridge for _, bridge in rows):
        return
    print("\nreal time: missed controller ticks by cause (sim_bridge)")
    print("| run | command late | never answered | late command p50 / p99 [ms] | timer lateness p50 / p99 [ms] "
          "| timer periods skipped |")
    print("|---|---:|---:|---:|---:|---:|")
    for run, bridge in rows:
        if keys[0] not in bridge:
            print(f"| {run.label} | - | - | - | - | - |")
            continue
        v = [bridge[key] for key in keys]
        print(f"| {run.label} | {v[0]:.0f} | {v[1]:.0f} | {v[2]:.1f} / {v[3]:.1f} | {v[4]:.2f} / {v[5]:.2f} "
              f"| {v[6]:.0f} |")


if __name__ == "__main__":
    main()
