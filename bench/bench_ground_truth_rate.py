"""The judged metrics of one run with the simulator's ground truth at 200 Hz and thinned as sim_bridge thins it.

    .venv/bin/python bench/bench_ground_truth_rate.py [--scenarios test-1 test-2] [--modes reactive nominal]
        [--seconds 76] [--rate 100]

Each scenario and mode runs once in the headless runner (deterministic, the bag analyzer's judging), which logs the
ground truth every 5 ms tick. The same run is then judged four ways: as logged; as sim_bridge publishes it at
`ground_truth_rate_hz` = `--rate` (simulation.THINNED_GROUND_TRUTH_KEYS on the ticks k % (200 / rate) == 0, the
estimator's and planner's 10 ms grid at 100 Hz; the ZMP, CoP, support polygon and contact count every tick); with
all the ground truth at that rate; and all of it on the other ticks (the odd ones at 100 Hz), which shows how much
the metrics move by the sampling alone. The ground truth is evaluation only, nothing in the loop reads it, so a
thinned run is exactly what the scenario driver would judge with the bridge at that rate: the same run, side by side.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from graph_run import short_scenario

from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.analysis.run_analysis import analyse_run
from centauro_payload_walk.analysis.run_data import POLYGON_KEY, RunData, Series
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig
from sim_bridge.simulation import THINNED_GROUND_TRUTH_KEYS

CONTROL_PERIOD_S = 0.005
ALL_GROUND_TRUTH = frozenset({*THINNED_GROUND_TRUTH_KEYS, "gt_cop", "gt_zmp", POLYGON_KEY, "gt_non_foot_contacts"})


def thinned(run: RunData, every: int, phase: int = 0, keys: frozenset[str] = ALL_GROUND_TRUTH) -> RunData:
    """The run with the ground truth of `keys` kept on the ticks k % every == phase only."""

    def on_grid(stamp_s: np.ndarray) -> np.ndarray:
        return np.round(np.asarray(stamp_s) / CONTROL_PERIOD_S).astype(np.int64) % every == phase

    series = {key: (Series(s.stamp_s[keep], s.values[keep]) if key in keys else s)
              for key, s in run.series.items() for keep in [on_grid(s.stamp_s)]}
    polygons = run.support_polygon
    if polygons is not None and POLYGON_KEY in keys:
        keep = on_grid(polygons.stamp_s)
        polygons = dataclasses.replace(polygons, stamp_s=polygons.stamp_s[keep],
                                       vertices=tuple(v for v, k in zip(polygons.vertices, keep) if k))
    return dataclasses.replace(run, series=series, support_polygon=polygons)


def _get(metrics: dict[str, Any], *path: str) -> Any:
    value: Any = metrics
    for key in path:
        value = value.get(key) if isinstance(value, dict) else None
    return value


ROWS: tuple[tuple[str, Callable[[dict[str, Any]], Any], float], ...] = (
    ("true ZMP outside [%]", lambda r: _get(r, "zmp_violation", "share"), 100.0),
    ("ZMP distance outside, mean [cm]", lambda r: _get(r, "zmp_violation", "distance_mean_m"), 100.0),
    ("ZMP distance outside, max [cm]", lambda r: _get(r, "zmp_violation", "distance_max_m"), 100.0),
    ("ZMP outside with < 3 loaded feet [%]",
     lambda r: _get(r, "zmp_violation", "by_loaded_feet", "fewer than 3", "violation_share"), 100.0),
    ("< 3 loaded feet, outside contact changes [%]", lambda r: _get(r, "loaded_feet", "fewer_than_three_share"),
     100.0),
    ("fewer loaded feet than planned [%]", lambda r: _get(r, "loaded_feet", "fewer_than_planned_share"), 100.0),
    ("true CoP outside [%]", lambda r: _get(r, "cop_violation", "share"), 100.0),
    ("CoP distance outside, max [cm]", lambda r: _get(r, "cop_violation", "distance_max_m"), 100.0),
    ("CoM-offset error mean [cm]", lambda r: _get(r, "com_offset_error", "mean_m"), 100.0),
    ("CoM-offset error p95 [cm]", lambda r: _get(r, "com_offset_error", "p95_m"), 100.0),
    ("CoM-offset error max [cm]", lambda r: _get(r, "com_offset_error", "max_m"), 100.0),
    ("CoM-offset error samples", lambda r: _get(r, "com_offset_error", "samples"), 1.0),
    ("CoM error mean / max [cm]", lambda r: (_get(r, "com_error", "mean_m"), _get(r, "com_error", "max_m")), 100.0),
    ("estimated force sum vs weight [%]", lambda r: _get(r, "vertical_force", "estimated_relative_error_mean"),
     100.0),
    ("model vs true pelvis max [cm]", lambda r: _get(r, "model_gap", "max_m"), 100.0),
    ("forward [m]", lambda r: _get(r, "distance_walked", "forward_m"), 1.0),
    ("payload mass settling max [s]", lambda r: _get(r, "payload_identification", "mass_settling_max_s"), 1.0),
    ("payload mass error after settling max [kg]",
     lambda r: _get(r, "payload_identification", "mass_error_after_settling_max"), 1.0),
    ("judged ZMP samples", lambda r: _get(r, "zmp_violation", "samples"), 1.0),
    ("fell", lambda r: _get(r, "falls", "fell"), 1.0),
    ("fall time [s]", lambda r: _get(r, "falls", "time_s"), 1.0),
)


def _cell(value: Any, scale: float) -> str:
    if isinstance(value, tuple):
        return " / ".join(_cell(v, scale) for v in value)
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{scale * float(value):.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=["test-1", "test-2"])
    parser.add_argument("--modes", nargs="+", default=["reactive", "nominal"], choices=("reactive", "nominal"))
    parser.add_argument("--seconds", type=float, default=None, help="sim time (default: each scenario's)")
    parser.add_argument("--rate", type=float, default=100.0)
    args = parser.parse_args()
    every = round(1.0 / (args.rate * CONTROL_PERIOD_S))
    rate = f"{args.rate:g} Hz"
    thinned_keys = frozenset(THINNED_GROUND_TRUTH_KEYS)
    columns = [("200 Hz (every tick)", 1, 0, ALL_GROUND_TRUTH),
               (f"sim_bridge: {rate} thinned, the rest 200 Hz", every, 0, thinned_keys),
               (f"all at {rate}", every, 0, ALL_GROUND_TRUTH),
               (f"all at {rate}, the other ticks", every, every // 2, ALL_GROUND_TRUTH)]
    nominal_mass_kg = load_robot_model().total_mass_kg
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenarios:
            seconds = args.seconds or load_scenario(name).duration_s
            scenario = load_scenario(str(short_scenario(Path(tmp), seconds, name)))
            for mode in args.modes:
                result = HeadlessRunner(RunConfig(scenario=scenario, reactive=mode == "reactive")).run()
                runs = [analyse_run(thinned(result.analysis.run, n, phase, keys), JudgingCriteria(),
                                    nominal_mass_kg).metrics for _, n, phase, keys in columns]
                print(f"\n{name} {mode}, {result.sim_time_s:.1f} s sim, ground truth thinned from the same run")
                print("| metric | " + " | ".join(column[0] for column in columns) + " |")
                print("|---|" + "---:|" * len(columns))
                for label, value, scale in ROWS:
                    print(f"| {label} | " + " | ".join(_cell(value(r), scale) for r in runs) + " |", flush=True)


if __name__ == "__main__":
    main()
