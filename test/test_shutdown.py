"""Clean shutdown of the whole recorded graph: `payload_walk up --record` stopped by SIGTERM or SIGINT during the
nodes' start-up (imports, model loading) and while walking (joint states at 200 Hz). Every node exits 0 without a
traceback and the recorder's bag is finalised and reads back whole. Real processes, real signals."""

from __future__ import annotations

import ast
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import yaml
from fault_injection import BIN, node_pid, walk_scenario, watch_graph

from centauro_payload_walk.analysis.bag_reader import read_bag

NODES = {"sim_bridge", "com_estimator", "com_planner", "whole_body_controller", "scenario_driver", "bag_recorder"}


def _stop_up(spinner, tmp_path: Path, sig: int, after_start_s: float | None = None,
             after_sim_s: float | None = None) -> tuple[int, str, Path]:
    """Runs the graph and sends `sig` to `payload_walk up` (which stops every node) `after_start_s` of wall time
    after all node processes were started, or once the sim time reached `after_sim_s`."""
    scenario = tmp_path / "walk.yaml"
    scenario.write_text(yaml.safe_dump(walk_scenario(30.0)))
    bag = tmp_path / "bag"
    watch = watch_graph(spinner)
    up = subprocess.Popen([str(BIN / "payload_walk"), "up", "--scenario", str(scenario), "--record", str(bag)],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(up.stdout or ()), daemon=True)
    reader.start()
    started = time.monotonic()
    nodes_started: float | None = None
    try:
        while up.poll() is None:
            if nodes_started is None and all(node_pid(up.pid, name) for name in NODES):
                nodes_started = time.monotonic()
            if after_start_s is not None and nodes_started is not None \
                    and time.monotonic() - nodes_started >= after_start_s:
                break
            if after_sim_s is not None and watch.sim_time_s >= after_sim_s:
                break
            assert time.monotonic() - started < 300, "".join(lines)[-3000:]
            time.sleep(0.02)
        up.send_signal(sig)
        up.wait(timeout=60)
    finally:
        if up.poll() is None:
            up.kill()
        reader.join(timeout=10)
    return up.returncode, "".join(lines), bag


def _assert_clean(code: int, output: str, sig: int, bag: Path, must_have_bag: bool) -> None:
    print(output)  # the whole graph's log in the report of a failure (an assertion shows its last 3000 characters)
    assert code == (130 if sig == signal.SIGINT else 143), output[-3000:]
    assert "Traceback" not in output, output[-5000:]
    match = re.search(r"every node stopped; exit codes (\{.*\})", output)
    assert match, output[-3000:]
    codes = ast.literal_eval(match.group(1))
    assert set(codes) == NODES and all(c == 0 for c in codes.values()), (codes, output[-3000:])
    if must_have_bag or (bag / "metadata.yaml").exists() or list(bag.glob("*.mcap")):
        assert (bag / "metadata.yaml").exists(), "the recorder did not finalise its bag"
        contents = read_bag(bag, topics=())
        assert not contents.warnings, contents.warnings  # read to its end, every CRC right
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert sum(contents.message_counts.values()) == info["message_count"]


@pytest.mark.scenario
@pytest.mark.parametrize(("sig", "after_start_s"), [
    (signal.SIGTERM, 0.0),
    (signal.SIGINT, 2.0),  # the CI of 1ecadeb: it landed in importlib's module-lock callback, test_node_main.py
])
def test_stop_during_start_up(spinner, tmp_path: Path, sig: int, after_start_s: float) -> None:  # type: ignore[no-untyped-def]
    """0 s: the nodes' interpreters are starting; 2 s: they import rclpy, pinocchio, MuJoCo, load the model."""
    code, output, bag = _stop_up(spinner, tmp_path, sig, after_start_s=after_start_s)
    _assert_clean(code, output, sig, bag, must_have_bag=False)


@pytest.mark.scenario
def test_stop_while_walking(spinner, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    code, output, bag = _stop_up(spinner, tmp_path, signal.SIGINT, after_sim_s=3.0)
    _assert_clean(code, output, signal.SIGINT, bag, must_have_bag=True)
    contents = read_bag(bag, topics={"/clock"})
    last_clock = contents.messages["/clock"][-1][1].clock
    # recorded up to the stop: the recorder may lag the test's own /clock watch by a few messages under load (2.96 s
    # at load ~10, 2026-12-17), what it had not taken when the stop came is not in the bag
    assert last_clock.sec + 1e-9 * last_clock.nanosec >= 2.5


def test_nodes_stop_when_their_launcher_is_killed(tmp_path: Path) -> None:
    """SIGKILL of `payload_walk up` (nothing of it runs to stop them): its nodes, in sessions of their own, stop on
    their own (ros/node_entry.py) instead of living on as orphans."""
    scenario = tmp_path / "walk.yaml"
    scenario.write_text(yaml.safe_dump(walk_scenario(30.0)))
    up = subprocess.Popen([str(BIN / "payload_walk"), "up", "--scenario", str(scenario), "--quiet"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    pids: dict[str, int | None] = {}
    try:
        started = time.monotonic()
        while not all(pids.get(name) for name in NODES - {"bag_recorder"}):
            assert time.monotonic() - started < 120 and up.poll() is None
            pids = {name: node_pid(up.pid, name) for name in NODES - {"bag_recorder"}}
            time.sleep(0.1)
        time.sleep(3.0)  # past the imports: the nodes run
        up.kill()
        up.wait(timeout=10)
        deadline = time.monotonic() + 30.0
        alive = set(pids)
        while alive and time.monotonic() < deadline:
            alive = {name for name in alive if _running(pids[name])}
            time.sleep(0.2)
        assert not alive, f"still running after their launcher was killed: {alive}"
    finally:
        for pid in filter(None, pids.values()):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _running(pid: int | None) -> bool:
    try:
        return pid is not None and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()
    except FileNotFoundError:
        return False


def _node_entry_with_launcher(launcher_pid: int) -> subprocess.CompletedProcess[str]:
    """A node entry point whose module does not exist: it gets as far as importing it unless it stops first."""
    code = "import sys; from centauro_payload_walk.ros import node_entry; sys.exit(node_entry._run('no_such_node'))"
    return subprocess.run([str(BIN / "python"), "-c", code], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PAYLOAD_WALK_LAUNCHER_PID": str(launcher_pid)})


def test_a_node_whose_launcher_is_already_gone_stops_at_once() -> None:
    gone = subprocess.Popen(["true"])
    gone.wait()
    stopped = _node_entry_with_launcher(gone.pid)
    assert stopped.returncode == 0 and "no_such_node" not in stopped.stderr, stopped.stderr
    # a launcher alive but not the parent (a launch prefix such as gdb in between) lets the node run
    launcher = subprocess.Popen(["sleep", "60"])
    try:
        ran = _node_entry_with_launcher(launcher.pid)
    finally:
        launcher.kill()
        launcher.wait()
    assert ran.returncode == 1 and "No module named 'no_such_node'" in ran.stderr, ran.stderr
