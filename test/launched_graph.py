"""Helpers for the launch tests: what launch_ros would run for a Node action, and the running nodes' parameters read
back over their parameter services.

launch_ros is not on PyPI, so `launch_ros_command` reproduces, from its source (launch_ros 0.26.6,
launch_ros/actions/node.py: Node.__init__, _create_params_file_from_dict, _perform_substitutions, execute;
utilities/evaluate_parameters.py), how `Node(...)` becomes a command line:
  `<executable> --ros-args -r __node:=<name>`, then one argument pair per `parameters` item, in list order:
  a path -> `--params-file <path>`; a dict -> its values (strings through yaml.safe_load, as launch_ros evaluates
  substitutions) dumped with `yaml.dump(..., default_flow_style=False)` into a temporary file under the key `/**`
  (the node's name would be used only if a namespace were given too) -> `--params-file <that file>`.
"""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml

from centauro_payload_walk.parameter_files import read_parameter_file
from centauro_payload_walk.resources import share_dir

BIN = Path(sys.executable).parent
ROS_BUILTIN = {"start_type_description_service"}  # every rclpy node has it; no file sets it


def launch_ros_command(node: Mapping[str, Any], tmp_dir: Path) -> list[str]:
    """The command launch_ros runs for `Node(**node)` (only the keyword arguments our launch files use)."""
    unsupported = set(node) - {"package", "executable", "name", "parameters", "output", "condition", "on_exit",
                                "sigterm_timeout", "respawn", "respawn_delay", "prefix",
                                "exec_name"}  # respawn*, exec_name (the log's process label): not on it
    assert not unsupported, f"extend launch_ros_command for {unsupported}"
    command = [_executable(node["package"], node["executable"]), "--ros-args"]
    if node.get("name") is not None:  # launch_ros remaps the node name only when given one
        command += ["-r", f"__node:={node['name']}"]
    command = shlex.split(node.get("prefix", "")) + command  # launch's Executable: the prefix, shlex-split, first
    for index, item in enumerate(node.get("parameters", [])):
        if isinstance(item, Mapping):
            path = tmp_dir / f"launch_params_{node['name']}_{index}.yaml"
            with open(path, "w", encoding="utf-8") as stream:
                yaml.dump({"/**": {"ros__parameters": _evaluated(item)}}, stream, default_flow_style=False)
            item = path
        command += ["--params-file", str(item)]
    return command


def _executable(package: str, name: str) -> str:
    """ExecutableInPackage's `<prefix>/lib/<package>/<name>`, the prefix being the first on AMENT_PREFIX_PATH that
    registers the package (as ament_index_python looks it up), else this venv's console script (the pip route)."""
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        if (Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / package).is_file():
            candidate = Path(prefix) / "lib" / package / name
            if candidate.exists():
                return str(candidate)
            break
    return str(BIN / name)


def _evaluated(parameters: Mapping[str, Any]) -> dict[str, Any]:
    evaluated = {}
    for name, value in parameters.items():
        assert isinstance(value, (bool, int, float, str)), f"extend _evaluated for {name}={value!r}"
        evaluated[name] = yaml.safe_load(value or "''") if isinstance(value, str) else value
    return evaluated


@contextmanager
def running(commands: Mapping[str, Sequence[str]], log_dir: Path) -> Iterator[dict[str, subprocess.Popen[bytes]]]:
    """Start every command as its own process group in `log_dir` (also the working directory, as that of
    `ros2 launch`); SIGINT (then SIGKILL) them all on exit."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    processes: dict[str, subprocess.Popen[bytes]] = {}
    try:
        for name, command in commands.items():
            with open(log_dir / f"{name}.log", "wb") as log:
                processes[name] = subprocess.Popen(list(command), stdout=log, stderr=subprocess.STDOUT, env=env,
                                                   cwd=log_dir, start_new_session=True)
        yield processes
    finally:
        for process in processes.values():
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGINT)
        deadline = time.monotonic() + 15.0
        for process in processes.values():
            try:
                process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


def read_parameters(spinner: Any, processes: Mapping[str, subprocess.Popen[bytes]], log_dir: Path,
                    timeout_s: float = 120.0) -> dict[str, dict[str, Any]]:
    """Every parameter of every running node (name -> {parameter: value}), over its parameter services."""
    from rclpy.node import Node
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    reader = spinner.add(Node("launch_test_parameter_reader"))
    result = {}
    deadline = time.monotonic() + timeout_s
    for name, process in processes.items():
        client = AsyncParameterClient(reader, name)
        while not client.services_are_ready():
            assert process.poll() is None, f"{name} exited with {process.returncode}:\n{_tail(log_dir, name)}"
            assert time.monotonic() < deadline, f"{name}'s parameter services never came up:\n{_tail(log_dir, name)}"
            time.sleep(0.1)
        listed = _wait(spinner, client.list_parameters([], 0), name).result.names
        values = _wait(spinner, client.get_parameters(list(listed)), name).values
        result[name] = {p: _plain(parameter_value_to_python(v)) for p, v in zip(listed, values)}
    return result


def _wait(spinner: Any, future: Any, name: str) -> Any:
    spinner.wait_for(future.done, 30.0, f"a parameter service answer from {name}")
    return future.result()


def _plain(value: Any) -> Any:
    return value.tolist() if hasattr(value, "tolist") else value  # numeric arrays arrive as array.array


def _tail(log_dir: Path, name: str) -> str:
    path = log_dir / f"{name}.log"
    return path.read_text(errors="replace")[-3000:] if path.exists() else "(no log)"


def differences(node: str, expected: Mapping[str, Any], read_back: Mapping[str, Any]) -> list[str]:
    """What `node` reports that differs (value or type) from `expected`, which of its defaults in config/<node>.yaml
    it does not declare, and what it declares beyond `expected`. Keys it does not declare are unused, as with rcl."""
    own_defaults = read_parameter_file(share_dir() / "config" / f"{node}.yaml").for_node("/" + node)
    found = [f"{name}: expected {expected[name]!r}, node has {value!r}" for name, value in read_back.items()
             if name in expected and (type(value) is not type(expected[name]) or value != expected[name])]
    found += [f"{name}: not declared by the node" for name in set(own_defaults) - set(read_back)]
    found += [f"{name}: declared but not in the expected set" for name in set(read_back) - set(expected) - ROS_BUILTIN]
    return sorted(found)
