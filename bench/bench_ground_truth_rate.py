"""The judged metrics of one run at the simulator's 200 Hz ground truth and at lower `ground_truth_rate_hz`.

    .venv/bin/python bench/bench_ground_truth_rate.py [--scenarios test-1 test-2] [--modes reactive nominal]
        [--seconds 76] [--rates 200 100 50]

Each scenario and mode runs once in the headless runner (deterministic, the bag analyzer's judging); its ground truth
is then judged as logged (every 5 ms tick) and thinned to each rate the way sim_bridge publishes it (the ticks k
with k % (200 / rate) == 0, i.e. on the estimator's and planner's 10 ms grid at 100 Hz). The ground truth is
evaluation only, nothing in the loop reads it, so the thinned run is exactly what the scenario driver would judge
with the bridge at that rate: the same run, side by side. One more column takes the same rate on the other ticks
(100 Hz: the odd ones), which the bridge never publishes: how much the metrics move by sampling alone; and one
the same rate with the support polygon on every tick (the loaded-feet judging's 20 ms contact-change window).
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
from centauro_payload_walk.analysis.run_data import RunData, Series
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig
from sim_bridge.simulation import GROUND_TRUTH_KEYS

CONTROL_PERIOD_S = 0.005


def thinned(run: RunData, every: int, phase: int = 0, polygon_every: int | None = None) -> RunData:
    """The run with its ground truth kept on the ticks k % every == phase only (the support polygon on those
    k % polygon_every == 0 if given)."""

    def on_grid(stamp_s: np.ndarray, every: int = every, phase: int = phase) -> np.ndarray:
        return np.round(np.asarray(stamp_s) / CONTROL_PERIOD_S).astype(np.int64) % every == phase

    series = {key: (Series(s.stamp_s[keep], s.values[keep]) if key in GROUND_TRUTH_KEYS else s)
              for key, s in run.series.items() for keep in [on_grid(s.stamp_s)]}
    polygons = run.support_polygon
    if polygons is not None:
        keep = on_grid(polygons.stamp_s) if polygon_every is None else on_grid(polygons.stamp_s, polygon_every, 0)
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
    parser.add_argument("--rates", nargs="+", type=float, default=[200.0, 100.0, 50.0])
    parser.add_argument("--other-phase", type=float, default=100.0,
                        help="also this rate on the other ticks (k % n == n / 2): the sampling's own noise")
    args = parser.parse_args()
    columns = [(f"{rate:g} Hz", round(1.0 / (rate * CONTROL_PERIOD_S)), 0, None) for rate in args.rates]
    if args.other_phase:
        every = round(1.0 / (args.other_phase * CONTROL_PERIOD_S))
        columns.append((f"{args.other_phase:g} Hz, other ticks", every, every // 2, None))
        columns.append((f"{args.other_phase:g} Hz, polygon every tick", every, 0, 1))
    nominal_mass_kg = load_robot_model().total_mass_kg
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenarios:
            seconds = args.seconds or load_scenario(name).duration_s
            scenario = load_scenario(str(short_scenario(Path(tmp), seconds, name)))
            for mode in args.modes:
                result = HeadlessRunner(RunConfig(scenario=scenario, reactive=mode == "reactive")).run()
                runs = [analyse_run(thinned(result.analysis.run, every, phase, polygon), JudgingCriteria(),
                                    nominal_mass_kg).metrics for _, every, phase, polygon in columns]
                print(f"\n{name} {mode}, {result.sim_time_s:.1f} s sim, ground truth thinned from the same run")
                print("| metric | " + " | ".join(column[0] for column in columns) + " |")
                print("|---|" + "---:|" * len(columns))
                for label, value, scale in ROWS:
                    print(f"| {label} | " + " | ".join(_cell(value(r), scale) for r in runs) + " |", flush=True)


if __name__ == "__main__":
    main()
