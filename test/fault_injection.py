"""Real signals to real node processes of `payload_walk up`, at given sim times, and what the graph did about it.

A watcher node in the test process follows /clock, the true pelvis (/sim/ground_truth/odom) and every node's
degraded modes on /diagnostics; the faults go to the processes `payload_walk up` started (found as its children
by executable name, again after a restart). One `Fault` row of the README's fault table per injected fault.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

BIN = Path(sys.executable).parent
# Who notices which dead node first: (node, degraded mode) on /diagnostics.
WATCHED_BY = {
    "com_estimator": ("/com_planner", "no_estimate"),
    "com_planner": ("/whole_body_controller", "no_reference"),
    "whole_body_controller": ("/sim_bridge", "no_command"),
}


# The two multi-fault runs of the tests and bench/bench_faults.py: (faults, duration [s]). The respawn run lasts long
# enough for the controller's restart to end and the robot to walk after it on a loaded machine too: without its
# controller the graph steps on the wall clock (1x), so a restart's imports at load 16-22 took 8.5-13.3 s of sim
# time (the controller killed at 18 s back at 26.6 / 31.3 s, measured 2026-12-16 23:15-23:20 UTC; 32 s left 0.7 s).
RESPAWN_RUN_S = 40.0
PAUSE_RUN_S = 22.0
PAUSE_SIM_S = 1.4  # CI's 2 s wall-clock pauses at ~1x real time (main 0d205e1: the estimator 4.04 -> 5.53 s)
# A pause ends after this much wall time at most, whatever the clock did (a simulator that stopped stepping).
PAUSE_WALL_LIMIT_S = 60.0


def respawn_faults() -> list[Fault]:
    """SIGKILL of the estimator, planner and controller, one after the other, with --respawn."""
    return [Fault(4.0, "com_estimator", "kill"), Fault(11.0, "com_planner", "kill"),
            Fault(18.0, "whole_body_controller", "kill")]


RETUNED_STEP_HEIGHT_M = 0.08  # the respawn run's runtime change, which the restarted planner must have


class PlannerRetune:
    """The respawn run's runtime parameter change (the test's and bench/bench_faults.py's, so both play one run):
    `step_height_m` set on the planner at 8 s, read back from the restarted planner 6 s after its kill."""

    def __init__(self, spinner: Any) -> None:
        from rclpy.node import Node
        from rclpy.parameter_client import AsyncParameterClient

        self._spinner = spinner
        self._client = AsyncParameterClient(spinner.add(Node(f"respawn_prober_{os.getpid()}")), "com_planner")
        self.read_back_m: list[object] = []  # what the restarted planner had

    def actions(self, faults: list[Fault]) -> tuple[tuple[float, Callable[[], None]], ...]:
        planner_kill = next(fault for fault in faults if fault.node == "com_planner")
        return ((8.0, self._retune), (planner_kill.at_s + 6.0, self._read_back))

    def _retune(self) -> None:
        assert self._spinner.set_parameters(self._client, step_height_m=RETUNED_STEP_HEIGHT_M)[0].successful

    def _read_back(self) -> None:
        from rclpy.parameter import parameter_value_to_python

        assert self._client.wait_for_services(timeout_sec=60.0)
        future = self._client.get_parameters(["step_height_m"])
        self._spinner.wait_for(future.done, 30.0, "the restarted planner's parameters")
        self.read_back_m.append(parameter_value_to_python(future.result().values[0]))


def pause_faults() -> list[Fault]:
    """SIGSTOP of the estimator, planner and controller, one after the other, each SIGCONT once the simulator's
    clock went `PAUSE_SIM_S` on: the same fault on a quiet and on a loaded machine (2 s of wall clock were 1.4 s of
    sim time on CI's quiet machine, 0.2-0.8 s on this shared one)."""
    return [Fault(4.0, "com_estimator", "stop"), Fault(9.0, "com_planner", "stop"),
            Fault(14.0, "whole_body_controller", "stop")]


def walk_scenario(duration_s: float, walk_from_s: float = 2.0) -> dict[str, Any]:
    return {
        "description": "test-1 reactive (2 x 10 kg, pose-1), shortened for fault injection",
        "duration_s": duration_s,
        "payload_kg": {"left": 10.0, "right": 10.0},
        "arm_poses": [{"t": 0.0, "pose": "pose-1"}],
        "cmd_vel": [{"t": 0.0, "vx": 0.0}, {"t": walk_from_s, "vx": 0.05}],
    }


@dataclass
class Fault:
    at_s: float  # sim time of the signal
    node: str
    kind: str  # "kill" (SIGKILL) or "stop" (SIGSTOP, SIGCONT after stop_s of sim time)
    stop_s: float = PAUSE_SIM_S
    sent_s: float | None = None  # sim time it was sent
    resumed_s: float | None = None  # sim time of the SIGCONT of a "stop"
    degraded_s: float | None = None  # sim time the watching node entered its degraded mode
    recovered_s: float | None = None  # sim time it left it
    x_at_recovery_m: float | None = None


@dataclass
class Watch:
    """What the watcher saw; filled from the spinner's threads."""

    sim_time_s: float = -1.0
    pelvis_x_m: float = 0.0
    pelvis_z_min_m: float = 10.0
    pelvis_x_history: list[tuple[float, float]] = field(default_factory=list)  # (sim time, x), every 0.1 s
    clock_history: list[tuple[float, float]] = field(default_factory=list)  # (wall time, sim time), every 0.1 s
    modes: dict[tuple[str, str], tuple[bool, float]] = field(default_factory=dict)  # -> (active, since_s)
    lock: threading.Lock = field(default_factory=threading.Lock)


def watch_graph(spinner: Any) -> Watch:
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from centauro_payload_walk.contract import topic_name

    watch = Watch()
    node = spinner.add(Node(f"fault_watcher_{os.getpid()}"))

    def on_clock(msg: Clock) -> None:
        watch.sim_time_s = msg.clock.sec + 1e-9 * msg.clock.nanosec
        if not watch.clock_history or watch.sim_time_s >= watch.clock_history[-1][1] + 0.1:
            watch.clock_history.append((time.monotonic(), watch.sim_time_s))

    def on_odom(msg: Odometry) -> None:
        with watch.lock:
            watch.pelvis_x_m = msg.pose.pose.position.x
            if not watch.pelvis_x_history or watch.sim_time_s >= watch.pelvis_x_history[-1][0] + 0.1:
                watch.pelvis_x_history.append((watch.sim_time_s, watch.pelvis_x_m))
            if watch.sim_time_s > 1.0:
                watch.pelvis_z_min_m = min(watch.pelvis_z_min_m, msg.pose.pose.position.z)

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {pair.key: pair.value for pair in status.values}
            for key, value in values.items():
                if key.startswith("degraded_") and f"{key}_since_s" in values:
                    with watch.lock:
                        watch.modes[(status.name, key.removeprefix("degraded_"))] = (
                            value == "True", float(values[f"{key}_since_s"]))

    node.create_subscription(Clock, topic_name("clock"), on_clock, 10)
    node.create_subscription(Odometry, topic_name("gt_odom"), on_odom, 10)
    node.create_subscription(DiagnosticArray, topic_name("diagnostics"), on_diagnostics, 50)
    return watch


def node_pid(parent_pid: int, executable: str) -> int | None:
    listing = subprocess.run(["ps", "-ww", "-o", "pid=,args=", "--ppid", str(parent_pid)], capture_output=True,
                             text=True)
    for line in listing.stdout.splitlines():
        pid, _, args = line.strip().partition(" ")
        if any(token.endswith("/" + executable) for token in args.split(" ")[:2]):  # python <console script>
            return int(pid)
    return None


@dataclass
class FaultRun:
    returncode: int
    output: str
    metrics: dict[str, Any]
    faults: list[Fault]
    watch: Watch

    def table_rows(self, respawn: bool) -> list[str]:
        """README's fault table: fault | respawn | fell | to degraded [s] | to recover [s] | walked after the
        recovery to the end [m] | real-time factor before the fault / while the fault lasted."""
        rows = []
        end_x = self.watch.pelvis_x_m
        end_s = self.watch.sim_time_s
        for fault in self.faults:
            to_degraded = _delta(fault.degraded_s, fault.sent_s)
            to_recover = _delta(fault.recovered_s, fault.sent_s)
            after = "-" if fault.x_at_recovery_m is None else f"{end_x - fault.x_at_recovery_m:.2f}"
            fell = "yes" if self.metrics.get("falls", {}).get("fell", True) else "no"
            sent = fault.sent_s if fault.sent_s is not None else end_s
            before = real_time_factor(self.watch, max(sent - 2.0, 1.0), sent)
            during = real_time_factor(self.watch, sent, fault.recovered_s if fault.recovered_s is not None else end_s)
            rows.append(f"| {fault.kind} {fault.node} | {'yes' if respawn else 'no'} | {fell} | {to_degraded} | "
                        f"{to_recover} | {after} | {_number(before)} / {_number(during)} |")
        return rows


def real_time_factor(watch: Watch, from_s: float, to_s: float) -> float | None:
    """Sim time over wall time between two sim times (None if the span was not seen)."""
    seen = [(wall, sim) for wall, sim in watch.clock_history if from_s <= sim <= to_s]
    if len(seen) < 2 or seen[-1][0] <= seen[0][0]:
        return None
    return (seen[-1][1] - seen[0][1]) / (seen[-1][0] - seen[0][0])


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def _delta(later: float | None, earlier: float | None) -> str:
    return "-" if later is None or earlier is None else f"{later - earlier:.2f}"


def run_with_faults(spinner: Any, tmp_path: Path, faults: list[Fault], duration_s: float, respawn: bool,
                    extra_args: tuple[str, ...] = (), wall_timeout_s: float = 600.0,
                    actions: tuple[tuple[float, Callable[[], None]], ...] = ()) -> FaultRun:
    """`payload_walk up` of a walk of `duration_s`, the faults injected and the `actions` (sim time, call) run at
    their sim times, each in its own thread: run here, an action waiting for a restarted node's parameter services
    (seconds under load) holds the fault injection (a run at load 16: the controller's kill went out at 24.2 s of
    sim time instead of 18 s, and its restart ended after the run). The first exception of an action is raised
    after the run."""
    scenario = tmp_path / "faults.yaml"
    scenario.write_text(yaml.safe_dump(walk_scenario(duration_s)))
    watch = watch_graph(spinner)
    args = [str(BIN / "payload_walk"), "up", "--scenario", str(scenario), "--results-dir", str(tmp_path / "judged"),
            "--wall-timeout", str(wall_timeout_s), *(["--respawn"] if respawn else []), *extra_args]
    up = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(up.stdout or ()), daemon=True)
    reader.start()
    pending = sorted(faults, key=lambda f: f.at_s)
    calls = sorted(actions, key=lambda a: a[0])
    acting: list[threading.Thread] = []
    failures: list[BaseException] = []

    def act(call: Callable[[], None]) -> None:
        try:
            call()
        except BaseException as err:  # raised in the test's thread after the run
            failures.append(err)

    try:
        while up.poll() is None:
            time.sleep(0.02)
            while calls and watch.sim_time_s >= calls[0][0]:
                acting.append(threading.Thread(target=act, args=(calls.pop(0)[1],), daemon=True))
                acting[-1].start()
            for fault in list(pending):
                if watch.sim_time_s >= fault.at_s:
                    pending.remove(fault)
                    if not _inject(up.pid, fault, watch):
                        listing = subprocess.run(["ps", "-o", "pid=,args=", "--ppid", str(up.pid)], capture_output=True,
                                                 text=True).stdout
                        raise AssertionError(f"no {fault.node} under payload_walk up:\n{listing}\n"
                                             + "".join(lines)[-6000:])
            _note_modes(faults, watch)
        up.wait(timeout=60)
    finally:
        if up.poll() is None:
            up.send_signal(signal.SIGINT)
            up.wait(timeout=60)
        reader.join(timeout=10)
        for thread in acting:
            thread.join(timeout=60)
    if failures:
        raise failures[0]
    _note_modes(faults, watch)
    metrics_file = tmp_path / "judged" / "metrics.json"
    metrics = json.loads(metrics_file.read_text()) if metrics_file.exists() else {}
    return FaultRun(up.returncode, "".join(lines), metrics, faults, watch)


def _inject(up_pid: int, fault: Fault, watch: Watch) -> bool:
    pid = None
    for _ in range(20):  # a node being restarted right now appears within a moment
        pid = node_pid(up_pid, fault.node)
        if pid is not None:
            break
        time.sleep(0.1)
    if pid is None:
        return False
    fault.sent_s = watch.sim_time_s
    if fault.kind == "kill":
        os.kill(pid, signal.SIGKILL)
        return True
    os.kill(pid, signal.SIGSTOP)
    threading.Thread(target=_resume_after_sim_time, args=(pid, fault, watch), daemon=True).start()
    return True


def _resume_after_sim_time(pid: int, fault: Fault, watch: Watch) -> None:
    """SIGCONT once the sim clock went `fault.stop_s` on from the SIGSTOP (the others step on without the paused
    node: lockstep waits for no paused estimator or planner, and for a paused controller only the bridge's
    command_timeout)."""
    assert fault.sent_s is not None
    give_up = time.monotonic() + PAUSE_WALL_LIMIT_S
    try:
        while watch.sim_time_s < fault.sent_s + fault.stop_s and time.monotonic() < give_up:
            time.sleep(0.002)
    finally:
        fault.resumed_s = watch.sim_time_s
        os.kill(pid, signal.SIGCONT)


def _note_modes(faults: list[Fault], watch: Watch) -> None:
    with watch.lock:
        for fault in faults:
            if fault.sent_s is None:
                continue
            active, since_s = watch.modes.get(WATCHED_BY[fault.node], (False, -1.0))
            if active and fault.degraded_s is None and since_s >= fault.sent_s - 0.5:
                fault.degraded_s = since_s
            if not active and fault.degraded_s is not None and fault.recovered_s is None:
                fault.recovered_s = watch.sim_time_s
                fault.x_at_recovery_m = watch.pelvis_x_m


def moved_m(watch: Watch, from_s: float, to_s: float) -> float:
    """How far the true pelvis went forward between two sim times."""
    def x_at(t: float) -> float:
        return min(watch.pelvis_x_history, key=lambda sample: abs(sample[0] - t))[1]
    return x_at(to_s) - x_at(from_s)
