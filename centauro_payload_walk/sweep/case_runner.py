"""One campaign case through the headless runner, as one flat result row (runs in a pool or Ray worker).

A case that raises is a row too (status "error", the exception in `error`): it never stops the campaign.
"""

from __future__ import annotations

import datetime
import math
import os
import socket
import time
import traceback
from typing import Any

from centauro_payload_walk.sweep.campaign import Case

# The judged metrics of a row: column -> (metric group, key) of analysis.run_analysis's metrics.
METRIC_COLUMNS: dict[str, tuple[str, str]] = {
    "fell": ("falls", "fell"),
    "fall_time_s": ("falls", "time_s"),
    "forward_m": ("distance_walked", "forward_m"),
    "zmp_violation_share": ("zmp_violation", "share"),
    "zmp_distance_max_m": ("zmp_violation", "distance_max_m"),
    "cop_violation_share": ("cop_violation", "share"),
    "com_offset_error_mean_m": ("com_offset_error", "mean_m"),
    "com_offset_error_p95_m": ("com_offset_error", "p95_m"),
    "payload_mass_settling_max_s": ("payload_identification", "mass_settling_max_s"),
    "payload_mass_error_after_settling_max_kg": ("payload_identification", "mass_error_after_settling_max"),
    "payload_hands_error_after_settling_max_kg": ("payload_identification", "hands_error_after_settling_max"),
    "payload_location_error_after_settling_max_m": ("payload_identification", "location_error_after_settling_max"),
}
RUN_COLUMNS = ("status", "error", *METRIC_COLUMNS, "sim_time_s", "wall_time_s", "host", "pid", "finished_utc")


def run_case(case: Case) -> dict[str, Any]:
    """Runs `case` headless and returns its row (inputs are added by the caller); never raises."""
    started = time.perf_counter()
    row: dict[str, Any] = {column: None for column in RUN_COLUMNS}
    try:
        from centauro_payload_walk.scenario import load_scenario
        from sim_bridge.headless_runner import HeadlessRunner, RunConfig

        scenario = case.build_scenario(load_scenario(case.scenario))
        config = RunConfig(scenario=scenario, reactive=case.reactive, duration_s=case.duration_s, seed=case.seed,
                           overrides=case.overrides())
        result = HeadlessRunner(config).run()
        row.update(metric_values(result.metrics))
        row.update(status="ok", error="", sim_time_s=round(result.sim_time_s, 3))
    except Exception as err:  # a failing case is recorded, not raised: the campaign goes on
        last = traceback.extract_tb(err.__traceback__)[-1] if err.__traceback__ else None
        where = f" at {os.path.basename(last.filename)}:{last.lineno}" if last else ""
        row.update(status="error", error=f"{type(err).__name__}: {err}{where}")
    row.update(wall_time_s=round(time.perf_counter() - started, 2), host=socket.gethostname(), pid=os.getpid(),
               finished_utc=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"))
    return row


def metric_values(metrics: dict[str, Any]) -> dict[str, Any]:
    """The METRIC_COLUMNS of one run's metrics (None where a group is unavailable)."""
    values: dict[str, Any] = {}
    for column, (group, key) in METRIC_COLUMNS.items():
        section = metrics.get(group, {})
        value = section.get(key) if section.get("available") else None
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        values[column] = value
    return values
