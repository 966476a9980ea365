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

from centauro_payload_walk.graph_parameters import NodeStart
from centauro_payload_walk.ros_env import apply_local_dds_defaults


def node_command(node: NodeStart, params_dir: Path) -> list[str]:
    """The command line: the node name and its one resolved parameter file (graph_parameters says why one)."""
    args = [_executable_path(node.executable), "--ros-args", "-r", f"__node:={node.name}"]
    if node.parameters:
        args += ["--params-file", str(node.write_parameter_file(params_dir))]
    return args


def _executable_path(name: str) -> str:
    """The console script installed next to this interpreter (same venv), else whatever is on PATH."""
    candidate = Path(sys.executable).parent / name
    return str(candidate) if candidate.exists() else name


class ProcessGraph:
    """Context manager: `with ProcessGraph(nodes) as graph: ...`; stops everything on exit."""

    def __init__(self, nodes: Sequence[NodeStart], out: TextIO | None = None, quiet: bool = False) -> None:
        self.nodes = nodes
        self._out = out or sys.stdout
        self._quiet = quiet
        self._processes: dict[str, subprocess.Popen[str]] = {}
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._params_dir = tempfile.TemporaryDirectory(prefix="payload_walk_params_")
        self.stopping = False

    def __enter__(self) -> ProcessGraph:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self) -> None:
        env = dict(apply_local_dds_defaults(dict(os.environ)))
        env["PYTHONUNBUFFERED"] = "1"
        width = max(len(n.name) for n in self.nodes)
        for node in self.nodes:
            try:
                process = subprocess.Popen(
                    node_command(node, Path(self._params_dir.name)), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                    text=True, env=env,
                    start_new_session=True,  # Ctrl-C reaches the children only through us, so stopping is ordered
                )
            except OSError:
                self.stop()
                raise
            self._processes[node.name] = process
            thread = threading.Thread(target=self._pump, args=(node.name.ljust(width), process), daemon=True)
            thread.start()
            self._threads.append(thread)

    def _pump(self, prefix: str, process: subprocess.Popen[str]) -> None:
        assert process.stdout is not None
        for line in process.stdout:
            if not self._quiet:
                with self._lock:
                    self._out.write(f"[{prefix}] {line}")
                    self._out.flush()

    def pids(self) -> dict[str, int]:
        """Process id of each node (for CPU accounting and profilers)."""
        return {n: p.pid for n, p in self._processes.items()}

    def dead(self) -> dict[str, int]:
        """Processes that exited on their own (name -> exit code)."""
        return {n: p.returncode for n, p in self._processes.items() if p.poll() is not None}

    def stop(self, timeout_s: float = 10.0) -> dict[str, int]:
        """SIGINT every node, wait, SIGKILL stragglers. Returns exit codes of nodes that died before the stop."""
        died_early = {} if self.stopping else self.dead()
        self.stopping = True
        for process in self._processes.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for process in self._processes.values():
            try:
                process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for thread in self._threads:
            thread.join(timeout=1.0)
        self._params_dir.cleanup()
        return died_early
