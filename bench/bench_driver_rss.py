"""The scenario driver's memory per simulated second: it keeps every judged sample of the run until the end.

    .venv/bin/python bench/bench_driver_rss.py [--seconds 60] [--scenario soak] [--bin NAME:/other/venv/bin ...]

For each venv (this one, `--bin`s after it, one at a time): `payload_walk up --scenario SCENARIO` cut to
`--seconds` of sim time (lockstep, no recording), the scenario driver's VmRSS sampled every `--sample-s` of wall
time at the simulator's sim time (/diagnostics). Printed per venv: RSS at the first sample after `--warm-s` of sim
time and at the last one before the driver judges, and their slope (least squares over those samples) in kB per
simulated second, with the load average before and after: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_graph import DiagnosticsListener
from bench_soak import node_rss_kb, stop_graph
from graph_run import short_scenario

from centauro_payload_walk.ros_env import apply_local_dds_defaults

DRIVER = "scenario_driver"


def measure(bin_dir: Path, scenario: Path, seconds: float, sample_s: float, workdir: Path) -> list[tuple[float, int]]:
    """(sim time [s], driver VmRSS [kB]) while the driver is still collecting (sim time < `seconds`)."""
    listener = DiagnosticsListener()
    samples: list[tuple[float, int]] = []
    log = open(workdir / "up.log", "w", encoding="utf-8")
    up = subprocess.Popen([str(bin_dir / "payload_walk"), "up", "--scenario", str(scenario), "--quiet",
                           "--wall-timeout", str(max(20 * seconds, 600.0))], stdout=log, stderr=subprocess.STDOUT)
    try:
        while up.poll() is None:
            time.sleep(sample_s)
            sim_s = listener.last.get("/sim_bridge", {}).get("sim_time_s", 0.0)
            rss = node_rss_kb(up.pid).get(DRIVER)
            if rss is not None and 0.0 < sim_s < seconds - 0.5:
                samples.append((sim_s, rss))
            print(f"  sim {sim_s:6.1f} s / {seconds:.0f} s", end="\r", flush=True, file=sys.stderr)
    finally:
        stop_graph(up)
        log.close()
        listener.close()
    return samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="soak")
    parser.add_argument("--seconds", type=float, default=60.0, help="sim time of the cut scenario")
    parser.add_argument("--warm-s", type=float, default=10.0, help="sim time before the slope counts")
    parser.add_argument("--sample-s", type=float, default=2.0, help="RSS sampling period [s, wall clock]")
    parser.add_argument("--bin", action="append", default=[], help="NAME:/path/to/other/venv/bin")
    args = parser.parse_args()
    apply_local_dds_defaults()
    bins = [("this", Path(sys.executable).parent)] + [(b.split(":", 1)[0], Path(b.split(":", 1)[1]))
                                                       for b in args.bin]
    load_before = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_driver_rss_") as tmp:
        scenario = short_scenario(Path(tmp), args.seconds, args.scenario)
        for name, bin_dir in bins:
            workdir = Path(tmp) / name
            workdir.mkdir()
            print(f"== {name}: {bin_dir} (ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')})", flush=True)
            samples = [s for s in measure(bin_dir, scenario, args.seconds, args.sample_s, workdir)
                       if s[0] >= args.warm_s]
            if len(samples) < 2:
                rows.append(f"| {name} | - | - | - | - |")
                continue
            sim = np.array([s[0] for s in samples])
            rss = np.array([s[1] for s in samples], dtype=float)
            slope = float(np.polyfit(sim, rss, 1)[0])
            rows.append(f"| {name} | {sim[0]:.0f} -> {sim[-1]:.0f} | {rss[0] / 1e3:.0f} -> {rss[-1] / 1e3:.0f} | "
                        f"{slope:.0f} | {len(samples)} |")
    load_after = os.getloadavg()
    print(f"\n{args.scenario} cut to {args.seconds:.0f} s, lockstep; load average (1, 5, 15 min) before: "
          f"{' '.join(f'{v:.1f}' for v in load_before)}, after: {' '.join(f'{v:.1f}' for v in load_after)} "
          f"({os.cpu_count()} cores)")
    print("| venv | sim [s] | driver RSS [MB] | slope [kB per sim s] | samples |\n|---|---|---|---:|---:|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
