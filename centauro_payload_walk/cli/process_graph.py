"""Starts ROS nodes as separate processes, prefixes their logs, stops them all cleanly (ROS-free)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import yaml

from centauro_payload_walk.ros_env import apply_local_dds_defaults
from centauro_payload_walk.runtime_parameters import DUMP_PARAMETER, dump_path, write_dump

# Restarted by --respawn when they die: the nodes whose state the robot can do without for a while. The simulator is
# the world (its death ends the run), the scenario driver's exit ends the run, and a restarted recorder could not
# write into its bag again.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
RESPAWNABLE = ("com_estimator", "com_planner", "whole_body_controller")


@dataclass(frozen=True)
class NodeProcess:
    """One executable of this package with its ROS arguments."""

    executable: str
    name: str
    params_files: tuple[Path, ...] = ()
    parameters: dict[str, object] = field(default_factory=dict)
    use_sim_time: bool = True

    def command(self, overrides_dir: Path) -> list[str]:
        """The command line; `parameters` go into a params file of their own, then the node's runtime dump
        (runtime_parameters.py, created if missing), last.

        Not `-p`: with two or more --params-file arguments, rcl lets the files win over `-p` (seen with Jazzy's
        rcl 9.2), while among files the last one wins.
        """
        args = [_executable_path(self.executable), "--ros-args", "-r", f"__node:={self.name}"]
        for path in self.params_files:
            args += ["--params-file", str(path)]
        dump = dump_path(overrides_dir, self.name)
        overrides = {**self.parameters, "use_sim_time": self.use_sim_time, DUMP_PARAMETER: str(dump)}
        path = overrides_dir / f"{self.name}.overrides.yaml"
        path.write_text(yaml.safe_dump({self.name: {"ros__parameters": overrides}}), encoding="utf-8")
        if not dump.exists():
            write_dump(dump, "/" + self.name, {"use_sim_time": self.use_sim_time})
        return [*args, "--params-file", str(path), "--params-file", str(dump)]


def _executable_path(name: str) -> str:
    """The console script installed next to this interpreter (same venv), else whatever is on PATH."""
    candidate = Path(sys.executable).parent / name
    return str(candidate) if candidate.exists() else name


class ProcessGraph:
    """Context manager: `with ProcessGraph(nodes) as graph: ...`; stops everything on exit."""

    def __init__(self, nodes: list[NodeProcess], out: TextIO | None = None, quiet: bool = False,
                 respawn: bool = False) -> None:
        self.nodes = nodes
        self._out = out or sys.stdout
        self._quiet = quiet
        self._processes: dict[str, subprocess.Popen[str]] = {}
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._overrides = tempfile.TemporaryDirectory(prefix="payload_walk_params_")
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
        self._width = max(len(n.name) for n in self.nodes)
        for node in self.nodes:
            try:
                self._launch(node)
            except OSError:
                self.stop()
                raise

    def _launch(self, node: NodeProcess) -> None:
        # The child inherits this thread's signal mask: it starts with the stop signals blocked, and its entry point
        # (ros/node_entry.py) unblocks them once it handles them, so a stop during its interpreter start-up waits.
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        try:
            process = subprocess.Popen(
                node.command(Path(self._overrides.name)), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                text=True, env=self._env,
                start_new_session=True,  # Ctrl-C reaches the children only through us, so stopping is ordered
            )
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        self._processes[node.name] = process
        thread = threading.Thread(target=self._pump, args=(node.name.ljust(self._width), process), daemon=True)
        thread.start()
        self._threads.append(thread)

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
                self._launch(node)
                restarted[node.name] = code
        return restarted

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
        self.exit_codes = {name: int(p.returncode) for name, p in self._processes.items()}
        self._overrides.cleanup()
        return died_early
