"""The paper's scenarios in simulation: test-1..4 (and the no-payload baseline) x reactive / nominal, headless.

    .venv/bin/python bench/bench_scenarios.py [--scenarios test-1 test-4] [--modes reactive nominal]

Same cores and judging as the node graph (sim_bridge.headless_runner); prints one Markdown table.
"""

from __future__ import annotations

import argparse
import functools
import os

import numpy as np

from centauro_payload_walk.analysis.progress import StderrProgress
from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig


def _cm(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenarios", nargs="+", default=["test-1", "test-2", "test-3", "test-4", "no-payload"])
    parser.add_argument("--modes", nargs="+", default=["reactive", "nominal"])
    args = parser.parse_args()
    print(f"\nscenarios, headless runner, {os.cpu_count()} cores")
    print("| scenario | mode | fell | forward [m] | ZMP outside [%] | ZMP dist. mean / max [cm] | CoP outside [%] "
          "| offset error after 3 s, median / max [cm] | feet on the step, max | pelvis x min [m] "
          "| sim / wall [s] |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in args.scenarios:
        for mode in args.modes:
            scenario = load_scenario(name)
            progress = StderrProgress(f"{name} {mode}", unit="s of sim", scale=1.0)
            runner = HeadlessRunner(RunConfig(scenario=scenario, reactive=mode == "reactive"))
            result = runner.run(functools.partial(progress.update, total=scenario.duration_s))
            progress.finish()
            m = result.metrics
            zmp, cop, falls = m["zmp_violation"], m["cop_violation"], m["falls"]
            trace = result.analysis.traces.get("com_offset_error_m")
            settled = trace.values[trace.t_s >= 3.0] if trace is not None else np.zeros(0)
            error = f"{_cm(float(np.median(settled)))} / {_cm(float(settled.max()))}" if len(settled) else "n/a"
            fell = f"yes ({falls['time_s']:.1f} s: {falls['reason']})" if falls.get("fell") else "no"
            raised = m["raised_ground"]
            first = raised.get("all_four_raised_first_s")
            feet_up = str(raised["max_feet_raised"]) if raised["available"] else "n/a"
            feet_up += f" (all four at {first:.1f} s)" if first is not None else ""
            pelvis_x = result.analysis.run.series["gt_odom"].values[:, 0].min()
            print(f"| {name} | {mode} | {fell} | {m['distance_walked']['forward_m']:.2f} | "
                  f"{100 * zmp['share']:.1f} | {_cm(zmp['distance_mean_m'])} / {_cm(zmp['distance_max_m'])} | "
                  f"{100 * cop['share']:.2f} | {error} | {feet_up} | {pelvis_x:.2f} | "
                  f"{result.sim_time_s:.0f} / {result.wall_time_s:.0f} |", flush=True)


if __name__ == "__main__":
    main()
