"""Start the payload-walking node graph as separate processes (the pip route of launch/payload_walk.launch.py).

    payload_walk up --scenario test-1 --mode reactive --record bags/test-1-reactive

The same nodes and parameters as the launch file: both take them from graph_parameters.graph_starts. Logs are
prefixed with the node name; Ctrl-C / SIGTERM stop every node; the exit code is non-zero if a node died. Ends when
the scenario driver finishes its scenario.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

from centauro_payload_walk import controller_in_bridge
from centauro_payload_walk.cli.process_graph import ProcessGraph
from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.graph_parameters import MODES, NodeStart, graph_starts
from centauro_payload_walk.runtime_parameters import RESPAWNABLE
from centauro_payload_walk.scenario import available_scenarios, load_scenario

MAX_RESTARTS = 5  # per node and run: one that keeps dying ends the run


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="test-1", help=f"one of {available_scenarios()} or a YAML path")
    parser.add_argument("--mode", choices=MODES, default="reactive")
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="ROS 2 parameter file applied after config/ and the scenario, to every node it names "
                             "(repeatable, a later file wins); precedence: centauro_payload_walk/graph_parameters.py")
    parser.add_argument("--record", type=Path, default=None, help="record an MCAP bag into this new directory")
    parser.add_argument("--results-dir", type=Path, default=None,
                        help="write the judged metrics.json here (default with --record: <bag>-judged/ beside the bag)")
    parser.add_argument("--wall-timeout", type=float, default=1800.0, help="stop after this much wall time [s]")
    parser.add_argument("--quiet", action="store_true", help="do not print the nodes' logs")
    parser.add_argument("--realtime", action="store_true",
                        help="the simulator steps on the wall clock and no node waits for an input (default: lockstep)")
    parser.add_argument("--evaluation-nice", type=int, default=None, metavar="N",
                        help="nice increment (0-19: lower CPU priority) of the scenario driver and the recorder "
                             "(default: 10 with --realtime, else 0; see centauro_payload_walk/run_mode.py)")
    parser.add_argument("--rt-priority", type=int, default=None, metavar="N",
                        help="SCHED_FIFO priority (1-99, 0 = off) of the simulator and controller; the estimator "
                             "gets N-1, the planner N-2, the driver and recorder 1. Where the OS refuses (no "
                             "CAP_SYS_NICE, `ulimit -r` below N) a node warns and runs with the normal policy "
                             "(centauro_payload_walk/rt_scheduling.py; default: 80 with --realtime, else 0)")
    parser.add_argument("--group", action="append", default=[], type=_group, metavar="NODE+NODE",
                        help="run these nodes in one process (ros/node_group.py; repeatable), e.g. "
                             "scenario_driver+bag_recorder or com_estimator+com_planner: one DDS participant, so a "
                             "topic both read costs its publisher one delivery, not two (in real time the planner's "
                             "step waits behind the estimator's and, under load, the driver's /cmd_vel behind the "
                             "recorder: README, Timing)")
    parser.add_argument("--controller-in-bridge", action=argparse.BooleanOptionalAction, default=None,
                        help="the simulator steps the whole-body controller inside its 200 Hz loop, in its process "
                             "(no DDS hop for the sensors and the command; both stay ROS nodes with their "
                             "parameters and topics: centauro_payload_walk/controller_in_bridge.py); not with "
                             "--respawn or a --group holding either. Default: with --realtime unless --respawn or "
                             "such a group; --no-controller-in-bridge: separate processes")
    parser.add_argument("--respawn", action="store_true",
                        help="restart the estimator, planner or controller when it dies, with its parameters and "
                             "every change made to them at runtime (default: a dead node ends the run)")


def _group(text: str) -> tuple[str, ...]:
    from centauro_payload_walk.ros.node_group import group_names

    try:
        names = tuple(group_names(text.split("+")))
    except ConfigError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    if len(names) < 2:
        raise argparse.ArgumentTypeError(f"a group is two nodes or more, joined by '+': {text!r}")
    return names


def run(args: argparse.Namespace) -> int:
    try:
        nodes = graph_starts(args.scenario, args.mode, args.params_file,
                             bag_path=None if args.record is None else str(args.record),
                             results_dir=None if args.results_dir is None else str(args.results_dir),
                             realtime=args.realtime, evaluation_nice=args.evaluation_nice,
                             rt_priority=args.rt_priority)
    except ConfigError as err:
        print(f"payload_walk up: {err}", file=sys.stderr)
        return 2
    try:
        fused = controller_in_bridge.choose(args.controller_in_bridge, args.realtime, args.respawn, args.group)
        return run_graph(nodes, args.wall_timeout, args.quiet, load_scenario(args.scenario).duration_s,
                         args.respawn, groups=args.group, controller_in_bridge=fused)
    except ConfigError as err:  # a layout the process graph refuses, before any node starts
        print(f"payload_walk up: {err}", file=sys.stderr)
        return 2


def run_graph(nodes: Sequence[NodeStart], wall_timeout_s: float, quiet: bool = False,
              total_sim_s: float | None = None, respawn: bool = False, groups: Sequence[Sequence[str]] = (),
              controller_in_bridge: bool = False) -> int:
    """Run until the scenario driver exits; 0 if it finished and no other node died (with `respawn`: no node that
    is not restarted, see runtime_parameters.RESPAWNABLE).

    With `total_sim_s` (the scenario's duration) a terminal shows the sim time reached, rate and ETA. `groups`:
    node names that share one process each (cli/process_graph.py); `controller_in_bridge`: the controller in the
    simulator's loop (centauro_payload_walk/controller_in_bridge.py).
    """
    from centauro_payload_walk.ros.sim_clock_progress import SimClockProgress

    stop_requested = []

    def request_stop(signum: int, frame: FrameType | None) -> None:
        stop_requested.append(signum)

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    started = time.monotonic()
    progress = SimClockProgress("sim time", total_sim_s)
    try:
        with ProcessGraph(nodes, quiet=quiet, respawn=respawn, groups=groups,
                          controller_in_bridge=controller_in_bridge) as graph:
            killed: dict[str, int] = {}  # died by a signal, not restarted: the others go on degraded
            while not stop_requested:
                graph.respawn_dead()
                dead = graph.dead()
                if "scenario_driver" in dead:
                    break
                fatal = {n: c for n, c in dead.items() if c >= 0 or n not in RESPAWNABLE}
                if fatal or any(len(codes) > MAX_RESTARTS for codes in graph.restarts.values()):
                    # exited on its own (refused its parameters, crashed: it would again), is the world, or
                    # keeps dying
                    print(f"payload_walk up: node(s) died: {dead}", file=sys.stderr)
                    return 1
                for name in set(dead) - set(killed):
                    print(f"payload_walk up: {name} was killed ({dead[name]}); the others go on in their degraded "
                          f"modes (--respawn restarts it)", file=sys.stderr)
                killed = dead
                if time.monotonic() - started > wall_timeout_s:
                    print(f"payload_walk up: wall timeout {wall_timeout_s:g} s", file=sys.stderr)
                    return 1
                progress.wait(0.1)
            # a node in the driver's process ended with it
            died = {n: c for n, c in graph.stop().items()
                    if n == "scenario_driver" or not graph.same_process(n, "scenario_driver")}
            print(f"payload_walk up: every node stopped; exit codes {graph.exit_codes}", file=sys.stderr)
            if graph.restarts:
                print(f"payload_walk up: restarted {graph.restarts} (node: exit codes of the dead runs)",
                      file=sys.stderr)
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
