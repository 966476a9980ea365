"""Starts ROS nodes as separate processes, prefixes their logs, stops them all cleanly (ROS-free)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from centauro_payload_walk import controller_in_bridge as in_bridge
from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.graph_parameters import NodeStart
from centauro_payload_walk.ros.node_entry import LAUNCHER_PID_ENV
from centauro_payload_walk.ros.node_main import STACK_DUMP_SIGNAL
from centauro_payload_walk.ros_env import apply_local_dds_defaults
from centauro_payload_walk.runtime_parameters import RESPAWNABLE, node_parameter_files

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
STACK_DUMP_WAIT_S = 1.0  # [s] for a straggler's stack dump to reach the log before it is killed


def node_command(node: NodeStart, params_dir: Path) -> list[str]:
    """The command line: the node name and its parameter files (runtime_parameters.node_parameter_files: the one
    resolved file of graph_parameters, for the controller the simulator's servo gains, then a respawnable node's
    runtime dump)."""
    return [*_nice_prefix(node.niceness), _executable_path(node.executable), "--ros-args", "-r",
            f"__node:={node.name}", *_params_file_args(node, params_dir)]


def group_command(nodes: Sequence[NodeStart], params_dir: Path) -> list[str]:
    """Several nodes in one process (ros/node_group.py): each under its own (default) name, each parameter file
    keyed by its node's name, at the lowest priority any of them asks for."""
    return [*_nice_prefix(max(n.niceness for n in nodes)), _executable_path("node_group"),
            *(n.name for n in nodes), "--ros-args", *(arg for n in nodes for arg in _params_file_args(n, params_dir))]


def in_bridge_command(nodes: Sequence[NodeStart], params_dir: Path) -> list[str]:
    """The simulator with the controller in its loop, one process (sim_bridge/bridge_with_controller.py): each
    node's parameter file, keyed by its name; no name remap (it would rename both). Next to the nodes' own
    executables when they are paths (bench_graph.py --bin: another venv's)."""
    first = Path(nodes[0].executable)
    executable = str(first.with_name(in_bridge.EXECUTABLE)) if first.is_absolute() else in_bridge.EXECUTABLE
    return [*_nice_prefix(max(n.niceness for n in nodes)), _executable_path(executable),
            "--ros-args", *(arg for n in nodes for arg in _params_file_args(n, params_dir))]


def _params_file_args(node: NodeStart, params_dir: Path) -> list[str]:
    if not node.parameters:
        return []
    return [arg for path in node_parameter_files(node, params_dir) for arg in ("--params-file", str(path))]


def _nice_prefix(niceness: int) -> list[str]:
    # nice(1) lowers the priority before the interpreter starts, so every thread the node makes inherits it
    return ["nice", "-n", str(niceness)] if niceness else []


def _executable_path(name: str) -> str:
    """The console script installed next to this interpreter (same venv), else whatever is on PATH."""
    candidate = Path(sys.executable).parent / name
    return str(candidate) if candidate.exists() else name


def _label(nodes: Sequence[NodeStart]) -> str:
    return "+".join(n.name for n in nodes)


class ProcessGraph:
    """Context manager: `with ProcessGraph(nodes) as graph: ...`; stops everything on exit."""

    def __init__(self, nodes: Sequence[NodeStart], out: TextIO | None = None, quiet: bool = False,
                 respawn: bool = False, groups: Sequence[Sequence[str]] = (),
                 controller_in_bridge: bool = False) -> None:
        """`groups`: node names that run together in one process each (ros/node_group.py); a group with a node
        not in `nodes` is left out (e.g. the recorder without a recording); a node in two groups, and with
        `respawn` a group with a respawnable node, are refused (ConfigError). `controller_in_bridge`: the
        simulator steps the controller in its process (centauro_payload_walk/controller_in_bridge.py; refused with
        `respawn` or a group holding either)."""
        self.nodes = nodes
        names = {n.name for n in nodes}
        self._groups = [tuple(g) for g in groups if set(g) <= names]
        self._in_bridge = controller_in_bridge
        if controller_in_bridge:
            in_bridge.check_layout(respawn, self._groups)
        grouped = [name for group in self._groups for name in group]
        if len(grouped) != len(set(grouped)):
            raise ConfigError("groups", f"a node in two processes: {[tuple(g) for g in groups]}")
        for group in self._groups:
            if respawn and set(group) & set(RESPAWNABLE):
                raise ConfigError("groups", f"with respawn {sorted(set(group) & set(RESPAWNABLE))} restart alone: "
                                            f"not in a process with other nodes")
        self._out = out or sys.stdout
        self._quiet = quiet
        self._processes: dict[str, subprocess.Popen[str]] = {}
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._params_dir = tempfile.TemporaryDirectory(prefix="payload_walk_params_")
        self.stopping = False
        self.exit_codes: dict[str, int] = {}  # every node's (last run's) exit code, once stopped
        self.respawn = respawn
        self.restarts: dict[str, list[int]] = {}  # node -> exit codes of the runs that died and were restarted
        self._env: dict[str, str] = {}
        self._width = 0

    def __enter__(self) -> ProcessGraph:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        self._env = dict(apply_local_dds_defaults(dict(os.environ)))
        self._env["PYTHONUNBUFFERED"] = "1"
        self._env[LAUNCHER_PID_ENV] = str(os.getpid())  # the nodes stop if this process dies (ros/node_entry.py)
        by_name = {n.name: n for n in self.nodes}
        process_groups = [*self._groups, *([in_bridge.NODES] if self._in_bridge else [])]
        grouped = {name for group in process_groups for name in group}
        processes = [[by_name[name] for name in group] for group in process_groups]
        processes += [[node] for node in self.nodes if node.name not in grouped]
        self._width = max(len(_label(p)) for p in processes)
        for process_nodes in processes:
            try:
                self._launch(process_nodes)
            except OSError:
                self.stop()
                raise

    def _launch(self, nodes: Sequence[NodeStart]) -> None:
        params_dir = Path(self._params_dir.name)
        if len(nodes) == 1:
            command = node_command(nodes[0], params_dir)
        elif tuple(n.name for n in nodes) == in_bridge.NODES:
            command = in_bridge_command(nodes, params_dir)
        else:
            command = group_command(nodes, params_dir)
        # The child inherits this thread's signal mask: it starts with the stop signals blocked, and its entry point
        # (ros/node_entry.py) unblocks them once it handles them, so a stop during its interpreter start-up waits.
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        try:
            process = subprocess.Popen(
                command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=self._env,
                start_new_session=True,  # Ctrl-C reaches the children only through us, so stopping is ordered
            )
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        for node in nodes:
            self._processes[node.name] = process  # a node's process, shared by the nodes of a group
        thread = threading.Thread(target=self._pump, args=(_label(nodes).ljust(self._width), process), daemon=True)
        thread.start()
        self._threads.append(thread)

    def _unique_processes(self) -> dict[str, subprocess.Popen[str]]:
        """Process label ("a+b" for a group) -> its process."""
        labels: dict[int, list[str]] = {}
        for name, process in self._processes.items():
            labels.setdefault(id(process), []).append(name)
        return {"+".join(names): self._processes[names[0]] for names in labels.values()}

    def respawn_dead(self) -> dict[str, int]:
        """With `respawn`: start again every RESPAWNABLE node that died (same command: its resolved parameters,
        then its runtime dump). Returns the nodes restarted now with the exit code of their dead run."""
        if not self.respawn or self.stopping:
            return {}
        restarted = {}
        for node in self.nodes:
            code = self._processes[node.name].poll()
            if node.name in RESPAWNABLE and code is not None:
                self.restarts.setdefault(node.name, []).append(code)
                self._note(f"payload_walk up: {node.name} died ({code}): restarting it "
                           f"(restart {len(self.restarts[node.name])}) with its parameters and runtime changes")
                self._launch([node])
                restarted[node.name] = code
        return restarted

    def _dump_stacks(self, label: str, process: subprocess.Popen[str], timeout_s: float) -> None:
        """A node that ignored SIGINT for `timeout_s` prints where each of its threads is (faulthandler on
        STACK_DUMP_SIGNAL, ros/node_main.py) before it is killed, so the log says why it did not stop."""
        self._note(f"payload_walk up: {label} did not stop within {timeout_s:.0f} s of SIGINT; its threads' stacks "
                   f"follow, then it is killed")
        process.send_signal(STACK_DUMP_SIGNAL)
        try:
            process.wait(timeout=STACK_DUMP_WAIT_S)
        except subprocess.TimeoutExpired:
            pass

    def _note(self, text: str) -> None:
        with self._lock:
            self._out.write(text + "\n")
            self._out.flush()

    def _pump(self, prefix: str, process: subprocess.Popen[str]) -> None:
        assert process.stdout is not None
        for line in process.stdout:
            if not self._quiet:
                with self._lock:
                    self._out.write(f"[{prefix}] {line}")
                    self._out.flush()

    def pids(self) -> dict[str, int]:
        """Process id of each process, by its node's name ("a+b" for a group; for CPU accounting and profilers)."""
        return {label: p.pid for label, p in self._unique_processes().items()}

    def same_process(self, a: str, b: str) -> bool:
        """Whether nodes `a` and `b` run in one process (a group)."""
        return self._processes[a] is self._processes[b]

    def dead(self) -> dict[str, int]:
        """Processes that exited on their own (name -> exit code)."""
        return {n: p.returncode for n, p in self._processes.items() if p.poll() is not None}

    def stop(self, timeout_s: float = 10.0) -> dict[str, int]:
        """SIGINT every node, wait, SIGKILL stragglers. Returns exit codes of nodes that died before the stop."""
        died_early = {} if self.stopping else self.dead()
        self.stopping = True
        processes = self._unique_processes()
        for process in processes.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for label, process in processes.items():
            try:
                process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self._dump_stacks(label, process, timeout_s)
                process.kill()
                process.wait()
        for thread in self._threads:
            thread.join(timeout=1.0)
        self.exit_codes = {name: int(p.returncode) for name, p in self._processes.items()}
        self._params_dir.cleanup()
        return died_early
