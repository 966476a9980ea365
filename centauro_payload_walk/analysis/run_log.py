"""Builds a RunData sample by sample (ROS-free): the live path to the same judging as the bag analyzer.

The headless runner feeds it from the simulation, the scenario driver from the messages it receives; both then
call analysis.run_analysis.analyse_run, exactly what `payload_walk analyze` does with a recorded bag.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from centauro_payload_walk.analysis.run_data import SERIES_KEYS, NodeDiagnostics, PolygonSeries, RunData, Series


class RunLog:
    def __init__(self) -> None:
        self._rows: dict[str, list[tuple[float, list[float]]]] = {}
        self._polygons: list[tuple[float, np.ndarray]] = []
        self._diagnostics: dict[str, list[tuple[float, dict[str, float]]]] = {}

    def add(self, key: str, stamp_s: float, values: Iterable[float]) -> None:
        """One sample of a contract key in analysis.run_data.SERIES_KEYS (same layout as the bag extractors)."""
        if key not in SERIES_KEYS:
            raise KeyError(f"'{key}' is not a series of the analysis; known: {SERIES_KEYS}")
        self._rows.setdefault(key, []).append((float(stamp_s), [float(v) for v in values]))

    def add_polygon(self, stamp_s: float, vertices: np.ndarray) -> None:
        self._polygons.append((float(stamp_s), np.asarray(vertices, dtype=float).reshape(-1, 3)))

    def add_diagnostics(self, node: str, stamp_s: float, values: dict[str, float]) -> None:
        self._diagnostics.setdefault(node, []).append((float(stamp_s), dict(values)))

    def latest_stamp_s(self, key: str) -> float | None:
        rows = self._rows.get(key)
        return rows[-1][0] if rows else None

    def run_data(self, label: str, source: str = "live") -> RunData:
        series = {}
        for key, rows in self._rows.items():
            rows = sorted(rows, key=lambda r: r[0])
            width = len(rows[0][1])
            kept = [r for r in rows if len(r[1]) == width and np.all(np.isfinite(r[1]))]
            if kept:
                series[key] = Series(stamp_s=np.array([r[0] for r in kept]), values=np.array([r[1] for r in kept]))
        polygons = None
        if self._polygons:
            ordered = sorted(self._polygons, key=lambda p: p[0])
            polygons = PolygonSeries(stamp_s=np.array([p[0] for p in ordered]), vertices=tuple(p[1] for p in ordered))
        diagnostics = {}
        for node, statuses in self._diagnostics.items():
            keys = sorted({k for _, values in statuses for k in values})
            diagnostics[node] = NodeDiagnostics(
                name=node,
                stamp_s=np.array([stamp for stamp, _ in statuses]),
                values={k: np.array([values.get(k, np.nan) for _, values in statuses]) for k in keys},
            )
        missing = {key: "no samples" for key in SERIES_KEYS if key not in series}
        if polygons is None:
            missing["gt_support_polygon"] = "no samples"
        return RunData(label=label, source=Path(source), series=series, support_polygon=polygons,
                       diagnostics=diagnostics, missing=missing)
