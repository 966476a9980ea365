"""The scenarios in simulation: every scenarios/*.yaml (or a selection) x reactive / nominal, headless.

    .venv/bin/python bench/bench_scenarios.py [--scenarios test-1 test-4] [--modes reactive nominal] [--jobs 2]
                                              [--duration 30] [--set com_planner.w_min_tipping=0.2 ...]

Same cores and judging as the node graph (sim_bridge.headless_runner); prints one Markdown table (rows in order,
each when its run is done; --jobs runs that many scenarios at once, in separate processes).
"""

from __future__ import annotations

import argparse
import functools
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import yaml

from centauro_payload_walk.analysis.progress import StderrProgress
from centauro_payload_walk.controller.whole_body_controller import STRAIGHT_KNEE_RAD
from centauro_payload_walk.scenario import available_scenarios, load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig, RunResult

COLUMNS = (
    "scenario", "mode", "fell", "displacement commanded / achieved [m]", "heading change commanded / achieved [deg]",
    "ZMP outside [%]", "... with 4 / 3 / <3 loaded feet [%]", "ZMP dist. mean / max / max kept 20 ms [cm]",
    "largest ZMP dist.: at [s], samples in a row, loaded feet",
    "<3 loaded feet [%]", "fewer loaded than planned [%]", "offset error after 3 s, median / max [cm]",
    "model vs true pelvis max [cm]", "feet on the step, max",
    "front touchdowns shortened (last [cm])", "early landings held (last, off the foothold [cm])",
    "front touchdowns with the pelvis target raised",
    f"straight-knee touchdowns (bent < {STRAIGHT_KNEE_RAD} rad) / all",
    "knee bend at touchdown, front / hind: min, p10, median [rad]",
    "knee bend at landing (loaded again), front / hind: straight / all, min, p10, median [rad]", "sim / wall [s]",
)


def _cm(value: float | None) -> str:
    """A length in cm or a share in %, from m or a fraction."""
    return "n/a" if value is None else f"{100 * value:.1f}"


def parse_overrides(items: list[str]) -> dict[str, dict[str, object]]:
    """`node.parameter=value` items (values as YAML) -> RunConfig.overrides."""
    result: dict[str, dict[str, object]] = {}
    for item in items:
        key, value = item.split("=", 1)
        node, name = key.split(".", 1)
        result.setdefault(node, {})[name] = yaml.safe_load(value)
    return result


def profile_parser(doc: str | None, scenario: str, duration_s: float, every_s: float,
                   every_help: str) -> argparse.ArgumentParser:
    """The options the per-tick profilers share (profile_tracking.py, profile_gap.py): one headless run."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default=scenario)
    parser.add_argument("--mode", default="reactive", choices=("reactive", "nominal"))
    parser.add_argument("--duration", type=float, default=duration_s)
    parser.add_argument("--set", nargs="*", default=[], help="node.parameter=value overrides")
    parser.add_argument("--every", type=float, default=every_s, help=every_help)
    return parser


def profile_runner(args: argparse.Namespace) -> HeadlessRunner:
    """The headless run `profile_parser`'s options name."""
    return HeadlessRunner(RunConfig(scenario=load_scenario(args.scenario), reactive=args.mode == "reactive",
                                    duration_s=args.duration, overrides=parse_overrides(args.set)))


def row(name: str, mode: str, duration_s: float | None = None, overrides: dict[str, dict[str, object]] | None = None
        ) -> str:
    scenario = load_scenario(name)
    runner = HeadlessRunner(RunConfig(scenario=scenario, reactive=mode == "reactive", duration_s=duration_s,
                                      overrides=overrides or {}))
    progress = StderrProgress(f"{name} {mode}", unit="s of sim", scale=1.0)
    result = runner.run(functools.partial(progress.update, total=duration_s or scenario.duration_s))
    progress.finish()
    return table_row(runner, result)


def table_row(runner: HeadlessRunner, result: RunResult) -> str:
    """The table's row of a finished run."""
    name, mode = runner.config.scenario.name, "reactive" if runner.config.reactive else "nominal"
    m = result.metrics
    zmp, falls, tracking, feet, gap = m["zmp_violation"], m["falls"], m["tracking"], m["loaded_feet"], m["model_gap"]
    trace = result.analysis.traces.get("com_offset_error_m")
    settled = trace.values[trace.t_s >= 3.0] if trace is not None else np.zeros(0)
    error = f"{_cm(float(np.median(settled)))} / {_cm(float(settled.max()))}" if len(settled) else "n/a"
    fell = f"yes ({falls['time_s']:.1f} s: {falls['reason']})" if falls.get("fell") else "no"
    raised = m["raised_ground"]
    first = raised.get("all_four_raised_first_s")
    feet_up = "-"
    if runner.config.scenario.terrain.step_enabled:
        feet_up = str(raised["max_feet_raised"]) + (f" (all four at {first:.1f} s)" if first is not None else "")
    knees = runner.controller.stats
    groups = zmp["by_loaded_feet"]
    by_feet = " / ".join(_cm(groups[k]["violation_share"]) if groups[k]["samples"] else "-"
                         for k in ("4", "3", "fewer than 3"))
    largest = "-"
    if zmp.get("distance_max_at_s") is not None:
        around = "/".join("-" if n is None else str(n) for n in zmp["distance_max_loaded_feet_before_after"])
        largest = (f"{zmp['distance_max_at_s']:.3f}, {zmp['distance_max_samples']}, "
                   f"{zmp['distance_max_loaded_feet']} (around: {around})")
    cells = [
        name, mode, fell,
        f"{tracking['commanded_distance_m']:.2f} / {tracking['achieved_distance_m']:.2f}",
        f"{tracking['commanded_heading_change_deg']:.0f} / {tracking['achieved_heading_change_deg']:.0f}",
        _cm(zmp["share"]), by_feet,
        " / ".join(_cm(zmp[key]) for key in ("distance_mean_m", "distance_max_m", "sustained_distance_max_m")),
        largest,
        _cm(feet.get("fewer_than_three_share")), _cm(feet.get("fewer_than_planned_share")), error,
        _cm(gap.get("max_m")), feet_up,
        f"{knees.touchdowns_shortened} ({_cm(knees.last_shortening_m)})",
        f"{knees.early_landings_held} ({_cm(knees.last_early_landing_m)})",
        str(runner.planner.front_touchdowns_pelvis_raised),
        f"{knees.straight_touchdowns} / {knees.touchdowns}",
        " / ".join(f"{k.min_rad:.2f}, {k.p10_rad:.2f}, {k.median_rad:.2f}" for k in (knees.front_knees,
                                                                                 knees.hind_knees)),
        " / ".join(f"{k.straight} of {k.touchdowns}, {k.min_rad:.2f}, {k.p10_rad:.2f}, {k.median_rad:.2f}"
                   for k in (knees.front_landing_knees, knees.hind_landing_knees)),
        f"{result.sim_time_s:.0f} / {result.wall_time_s:.0f}",
    ]
    return "| " + " | ".join(cells) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenarios", nargs="+", default=available_scenarios())
    parser.add_argument("--modes", nargs="+", default=["reactive", "nominal"])
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--duration", type=float, default=None, help="sim seconds (default: the scenario's)")
    parser.add_argument("--set", nargs="*", default=[], help="node.parameter=value overrides")
    args = parser.parse_args()
    print(f"\nscenarios, headless runner, {os.cpu_count()} cores, {args.jobs} at once, overrides {args.set}")
    print("| " + " | ".join(COLUMNS) + " |")
    print("|---|---|---|" + "---:|" * (len(COLUMNS) - 3))
    runs = [(name, mode) for name in args.scenarios for mode in args.modes]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        overrides = parse_overrides(args.set)
        for line in pool.map(functools.partial(row, duration_s=args.duration, overrides=overrides), *zip(*runs)):
            print(line, flush=True)


if __name__ == "__main__":
    main()
