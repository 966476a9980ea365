"""Start the payload-walking node graph as separate processes (the pip route of launch/payload_walk.launch.py).

    payload_walk up --scenario test-1 --mode reactive --record bags/test-1-reactive

Same nodes and parameter files as the launch file; logs are prefixed with the node name; Ctrl-C / SIGTERM stop every
node; the exit code is non-zero if a node died. Ends when the scenario driver finishes its scenario.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path
from types import FrameType

from centauro_payload_walk.cli.process_graph import NodeProcess, ProcessGraph
from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.resources import config_file
from centauro_payload_walk.run_mode import timing_parameters
from centauro_payload_walk.scenario import available_scenarios, load_scenario

CONTROL_NODES = ("sim_bridge", "com_estimator", "com_planner", "whole_body_controller")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="test-1", help=f"one of {available_scenarios()} or a YAML path")
    parser.add_argument("--mode", choices=("reactive", "nominal"), default="reactive")
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="extra ROS 2 parameter file applied last to every node (repeatable)")
    parser.add_argument("--record", type=Path, default=None, help="record an MCAP bag into this new directory")
    parser.add_argument("--results-dir", type=Path, default=None,
                        help="write the judged metrics.json here (default with --record: <bag>-judged/ beside the bag)")
    parser.add_argument("--wall-timeout", type=float, default=1800.0, help="stop after this much wall time [s]")
    parser.add_argument("--quiet", action="store_true", help="do not print the nodes' logs")
    parser.add_argument("--realtime", action="store_true",
                        help="the simulator steps on the wall clock and no node waits for an input (default: lockstep)")


def graph_nodes(scenario_name: str, mode: str, extra_params: list[Path], record: Path | None,
                results_dir: Path | None, realtime: bool = False) -> list[NodeProcess]:
    """The node processes of one run (validated scenario; raises ConfigError)."""
    start = load_scenario(scenario_name).node_parameters(reactive=mode == "reactive")
    timing = timing_parameters(realtime)
    overrides: dict[str, dict[str, object]] = {
        "sim_bridge": start["sim_bridge"],
        "com_estimator": {},
        "com_planner": start["com_planner"],
        "whole_body_controller": {},
        "scenario_driver": {"scenario": scenario_name,
                            "results_dir": str(results_dir) if results_dir is not None else ""},
    }
    nodes = [
        NodeProcess(name, name, (config_file("shared"), config_file(name), *extra_params),
                    {**values, **timing.get(name, {})}, use_sim_time=name != "sim_bridge")
        for name, values in overrides.items()
    ]
    if record is not None:
        nodes.append(NodeProcess("bag_recorder", "bag_recorder", (config_file("bag_recorder"),),
                                 {"bag_path": str(record)}, use_sim_time=True))
    return nodes


def run(args: argparse.Namespace) -> int:
    results_dir = args.results_dir
    if results_dir is None and args.record is not None:
        results_dir = args.record.parent / f"{args.record.name}-judged"
    try:
        nodes = graph_nodes(args.scenario, args.mode, args.params_file, args.record, results_dir, args.realtime)
    except ConfigError as err:
        print(f"payload_walk up: {err}", file=sys.stderr)
        return 2
    return run_graph(nodes, args.wall_timeout, args.quiet, load_scenario(args.scenario).duration_s)


def run_graph(nodes: list[NodeProcess], wall_timeout_s: float, quiet: bool = False,
              total_sim_s: float | None = None) -> int:
    """Run until the scenario driver exits; 0 if it finished and no other node died.

    With `total_sim_s` (the scenario's duration) a terminal shows the sim time reached, rate and ETA.
    """
    from centauro_payload_walk.ros.sim_clock_progress import SimClockProgress

    stop_requested = []

    def request_stop(signum: int, frame: FrameType | None) -> None:
        stop_requested.append(signum)

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    started = time.monotonic()
    progress = SimClockProgress("sim time", total_sim_s)
    try:
        with ProcessGraph(nodes, quiet=quiet) as graph:
            while not stop_requested:
                dead = graph.dead()
                if "scenario_driver" in dead:
                    break
                if dead:
                    print(f"payload_walk up: node(s) died: {dead}", file=sys.stderr)
                    return 1
                if time.monotonic() - started > wall_timeout_s:
                    print(f"payload_walk up: wall timeout {wall_timeout_s:g} s", file=sys.stderr)
                    return 1
                progress.wait(0.1)
            died = graph.stop()
    finally:
        progress.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if stop_requested:
        return 130 if stop_requested[0] == signal.SIGINT else 143
    driver_code = died.get("scenario_driver", 0)
    others = {n: c for n, c in died.items() if n != "scenario_driver"}
    if driver_code != 0 or others:
        print(f"payload_walk up: exit codes {died}", file=sys.stderr)
        return 1
    return 0
