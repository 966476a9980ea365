"""Soak: the node graph walks scenarios/soak.yaml for 10 minutes of sim time (forward at 0.05 m/s, turning round on
the spot, walking back; arm poses cycled, the 2 x 10 kg put down, picked up and half dropped), recorded, once per
timing mode.

    .venv/bin/python bench/bench_soak.py [--modes lockstep realtime] [--scenario soak] [--sample-s 5]
        [--seconds S] [--warm-s 60]

`payload_walk up --scenario soak --record BAG` per mode (lockstep, then `--realtime`), one at a time. While it runs:
the resident memory (VmRSS) of every node process and every node's newest loop-time p99 from /diagnostics (each
node reports the p99 of its last 2000 loops, 10-20 s, once a second), every `--sample-s` s of wall time, at the
simulator's sim time. Judged after it:
- fell: the scenario driver's judged metrics (falls.fell)
- RSS growth: the last sample of the walk (sim time before the scenario's end) against the first one after 60 s of
  sim time (start-up and warm-up done), per node; the largest growth over the nodes is the verdict (< 5 %). The
  peak after the walk is printed beside it: the scenario driver then reads back every judged sample (~70 kB per
  sim second, spilled to disk while it walked: analysis/run_log.py) to judge the run, a one-off, not a leak.
  Beside it each node's RSS slope over the same samples (least squares, kB per sim s): with `--seconds` (the
  scenario cut to S s of sim time) a shorter run shows a linear growth without the 10 minutes.
- loop p99: the median of the p99s a node reported during the first minute of walking (sim 10-70 s) against the
  last minute of the walk (the 60 s of sim time before the scenario's end, not what runs after it: the driver's
  judging); ratio last / first per node, the largest is the verdict (<= 1.2)
- bag intact: metadata.yaml written (the recorder finalised the bag), every .mcap read to its end with CRCs
  checked (analysis.bag_reader) without a warning, and as many messages read as metadata.yaml counts.
Prints one table row per mode and the machine's load average before and after: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_graph import DiagnosticsListener
from graph_run import short_scenario

from centauro_payload_walk.ros_env import apply_local_dds_defaults
from centauro_payload_walk.scenario import load_scenario

BIN = Path(sys.executable).parent
NODES = ("sim_bridge", "com_estimator", "com_planner", "whole_body_controller", "scenario_driver", "bag_recorder",
         "sim_bridge_with_controller")  # the last: both in one process, real time's default (controller_in_bridge.py)
WARM_S = 60.0  # sim time after which RSS counts as warm (default of --warm-s)
FIRST_MINUTE_S = (10.0, 70.0)  # sim time span of "the first minute" of walking (the walk starts at 4 s)
# [s] a sample's sim time is the simulator's newest /diagnostics (1 Hz): up to ~1 s older than the sample. Samples
# stamped this close to the scenario's end count as after the walk (the driver may have begun judging: +9 MB RSS)
DIAGNOSTICS_LAG_S = 2.0


@dataclass
class Samples:
    """Taken every `--sample-s` of wall time."""

    sim_time_s: float = 0.0
    p99_ms: dict[str, list[tuple[float, float]]] = field(default_factory=dict)  # node -> (sim s, p99 ms)
    rss_kb: dict[str, list[tuple[float, int]]] = field(default_factory=dict)  # node -> (sim s, VmRSS kB)

    def take(self, up_pid: int, diagnostics: dict[str, dict[str, float]]) -> None:
        """Each node's RSS and newest loop p99, at the simulator's newest sim time (its /diagnostics)."""
        self.sim_time_s = diagnostics.get("/sim_bridge", {}).get("sim_time_s", self.sim_time_s)
        for name, rss in node_rss_kb(up_pid).items():
            self.rss_kb.setdefault(name, []).append((self.sim_time_s, rss))
        for name, values in diagnostics.items():
            if values.get("loop_time_p99_ms", 0.0) > 0.0:
                self.p99_ms.setdefault(name.lstrip("/"), []).append((self.sim_time_s, values["loop_time_p99_ms"]))


def node_rss_kb(parent_pid: int) -> dict[str, int]:
    """VmRSS of each node process `payload_walk up` started, by executable name."""
    listing = subprocess.run(["ps", "-ww", "-o", "pid=,rss=,args=", "--ppid", str(parent_pid)],
                             capture_output=True, text=True).stdout
    found = {}
    for line in listing.splitlines():
        _, rss, *args = line.split()
        for name in NODES:
            if any(token.endswith("/" + name) for token in args[:2]):
                found[name] = int(rss)
    return found


@dataclass(frozen=True)
class SoakResult:
    mode: str
    exit_code: int
    sim_s: float
    wall_s: float
    fell: bool | None
    rss_growth: dict[str, tuple[int, int, float, float]]  # node -> (warm kB, last kB of the walk, growth %, slope
    # kB per sim s)
    rss_after_walk_kb: dict[str, int]  # node -> peak VmRSS once the scenario's duration was reached (judging)
    p99: dict[str, tuple[float, float, float]]  # node -> (first minute ms, last minute ms, ratio)
    bag: dict[str, object]


def run_soak(scenario: str, realtime: bool, workdir: Path, sample_s: float, warm_s: float = WARM_S) -> SoakResult:
    duration_s = load_scenario(scenario).duration_s
    bag = workdir / "bag"
    samples = Samples()
    listener = DiagnosticsListener()
    args = [str(BIN / "payload_walk"), "up", "--scenario", scenario, "--record", str(bag), "--results-dir",
            str(workdir / "judged"), "--quiet", "--wall-timeout", str(max(4 * duration_s, 3600.0)),
            *(["--realtime"] if realtime else [])]
    started = time.monotonic()
    log = open(workdir / "up.log", "w", encoding="utf-8")
    up = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT)
    try:
        while up.poll() is None:
            time.sleep(sample_s)
            samples.take(up.pid, dict(listener.last))
            print(f"  sim {samples.sim_time_s:6.1f} s / {duration_s:.0f} s, wall {time.monotonic() - started:6.0f} s",
                  end="\r", flush=True, file=sys.stderr)
    finally:
        stop_graph(up)
        log.close()
        listener.close()
    wall_s = time.monotonic() - started
    metrics_file = workdir / "judged" / "metrics.json"
    fell = json.loads(metrics_file.read_text())["falls"]["fell"] if metrics_file.exists() else None
    (workdir / "samples.json").write_text(json.dumps({"p99_ms": samples.p99_ms, "rss_kb": samples.rss_kb}))
    return SoakResult("realtime" if realtime else "lockstep", up.returncode, samples.sim_time_s, wall_s, fell,
                      _rss_growth(samples, duration_s, warm_s), _rss_after_walk(samples, duration_s),
                      _p99(samples, duration_s), check_bag(bag))


def stop_graph(up: subprocess.Popen) -> None:  # type: ignore[type-arg]
    """SIGINT to a `payload_walk up` still running (it stops every node), then wait for it."""
    if up.poll() is None:
        up.send_signal(signal.SIGINT)
        up.wait(timeout=120)


def _rss_growth(samples: Samples, duration_s: float, warm_s: float) -> dict[str, tuple[int, int, float, float]]:
    growth = {}
    for name, series in samples.rss_kb.items():
        warm = [(sim_s, rss) for sim_s, rss in series if warm_s <= sim_s < duration_s - DIAGNOSTICS_LAG_S]
        sim = np.array([s for s, _ in warm])
        if len(warm) >= 2 and np.ptp(sim) > 0.0:
            first, last = warm[0][1], warm[-1][1]
            slope = float(np.polyfit(sim, np.array([r for _, r in warm], dtype=float), 1)[0])
            growth[name] = (first, last, 100.0 * (last - first) / first, slope)
    return growth


def _rss_after_walk(samples: Samples, duration_s: float) -> dict[str, int]:
    return {name: max(after) for name, series in samples.rss_kb.items()
            if (after := [rss for sim_s, rss in series if sim_s >= duration_s - DIAGNOSTICS_LAG_S])}


def _p99(samples: Samples, duration_s: float) -> dict[str, tuple[float, float, float]]:
    """First minute of walking against the walk's last minute (the scenario's `duration_s`)."""
    end_s = duration_s - DIAGNOSTICS_LAG_S
    result = {}
    for name, series in samples.p99_ms.items():
        first = [p for sim_s, p in series if FIRST_MINUTE_S[0] <= sim_s < FIRST_MINUTE_S[1]]
        last = [p for sim_s, p in series if end_s - 60.0 <= sim_s < end_s]
        if first and last:
            a, b = statistics.median(first), statistics.median(last)
            result[name] = (a, b, b / a)
    return result


def check_bag(bag: Path) -> dict[str, object]:
    from centauro_payload_walk.analysis.bag_reader import read_bag
    from centauro_payload_walk.errors import BagError

    metadata_file = bag / "metadata.yaml"
    if not metadata_file.exists():
        return {"intact": False, "problem": "no metadata.yaml (not finalised)"}
    info = yaml.safe_load(metadata_file.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    try:
        contents = read_bag(bag, topics=())
    except BagError as err:
        return {"intact": False, "problem": str(err)}
    read = sum(contents.message_counts.values())
    size_mb = sum(f.stat().st_size for f in contents.files) / 1e6
    intact = not contents.warnings and read == int(info["message_count"])
    return {"intact": intact, "messages": read, "metadata_messages": int(info["message_count"]),
            "duration_s": int(info["duration"]["nanoseconds"]) / 1e9, "size_mb": size_mb,
            "warnings": list(contents.warnings)}


def print_table(results: list[SoakResult], load_before: tuple[float, ...], load_after: tuple[float, ...]) -> None:
    print(f"\nload average (1, 5, 15 min) before: {load_before[0]:.1f} {load_before[1]:.1f} {load_before[2]:.1f}, "
          f"after: {load_after[0]:.1f} {load_after[1]:.1f} {load_after[2]:.1f} ({os.cpu_count()} cores)")
    print("| mode | sim [s] | wall [s] | exit | fell | RSS growth of the walk after 60 s, largest (node) [%] | "
          "loop p99 last / first minute, largest (node) | bag: intact, messages, duration [s], size [MB] |")
    print("|---|---:|---:|---:|---|---|---|---|")
    for r in results:
        rss = max(r.rss_growth.items(), key=lambda kv: kv[1][2], default=None)
        p99 = max(r.p99.items(), key=lambda kv: kv[1][2], default=None)
        rss_text = "-" if rss is None else f"{rss[1][2]:+.1f} ({rss[0]})"
        p99_text = "-" if p99 is None else f"{p99[1][2]:.2f} ({p99[0]}: {p99[1][0]:.2f} -> {p99[1][1]:.2f} ms)"
        bag = r.bag
        bag_text = (f"{'yes' if bag['intact'] else 'NO'}, {bag.get('messages', '-')}, "
                    f"{bag.get('duration_s', 0.0):.0f}, {bag.get('size_mb', 0.0):.0f}" if "messages" in bag
                    else f"NO: {bag['problem']}")
        fell = "-" if r.fell is None else ("yes" if r.fell else "no")
        print(f"| {r.mode} | {r.sim_s:.0f} | {r.wall_s:.0f} | {r.exit_code} | {fell} | {rss_text} | {p99_text} | "
              f"{bag_text} |")
    for r in results:
        print(f"\n{r.mode}: per node RSS warm -> end of the walk [MB] (growth %, slope kB per sim s), peak after "
              "the walk [MB], loop p99 first -> last minute [ms] (ratio)")
        for name in sorted(set(r.rss_growth) | set(r.p99)):
            rss_kb = r.rss_growth.get(name)
            p99 = r.p99.get(name)
            rss_text = ("-" if rss_kb is None else
                        f"{rss_kb[0] / 1e3:.1f} -> {rss_kb[1] / 1e3:.1f} ({rss_kb[2]:+.1f} %, {rss_kb[3]:.1f})")
            after = r.rss_after_walk_kb.get(name)
            rss_text += "" if after is None else f", {after / 1e3:.0f}"
            p99_text = "-" if p99 is None else f"{p99[0]:.2f} -> {p99[1]:.2f} ({p99[2]:.2f})"
            print(f"  {name:26s} {rss_text:42s} {p99_text}")
        if r.bag.get("warnings"):
            print(f"  bag warnings: {r.bag['warnings']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--modes", nargs="+", choices=("lockstep", "realtime"), default=["lockstep", "realtime"])
    parser.add_argument("--scenario", default="soak")
    parser.add_argument("--sample-s", type=float, default=5.0, help="RSS sampling period [s, wall clock]")
    parser.add_argument("--keep", type=Path, default=None, help="keep bags and logs in this directory")
    parser.add_argument("--seconds", type=float, default=None, help="cut the scenario to this much sim time [s]")
    parser.add_argument("--warm-s", type=float, default=WARM_S, help="sim time after which RSS counts [s]")
    args = parser.parse_args()
    apply_local_dds_defaults()
    load_before = os.getloadavg()
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_soak_") as tmp:
        root = args.keep or Path(tmp)
        scenario = args.scenario if args.seconds is None else str(short_scenario(Path(tmp), args.seconds,
                                                                                   args.scenario))
        for mode in args.modes:
            workdir = root / mode
            workdir.mkdir(parents=True, exist_ok=True)
            print(f"== {scenario} in {mode} (ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')})", flush=True)
            results.append(run_soak(scenario, mode == "realtime", workdir, args.sample_s, args.warm_s))
            print_table(results[-1:], load_before, os.getloadavg())
    print_table(results, load_before, os.getloadavg())


if __name__ == "__main__":
    main()
