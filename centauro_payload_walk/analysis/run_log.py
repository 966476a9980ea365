"""Builds a RunData sample by sample (ROS-free): the live path to the same judging as the bag analyzer.

The headless runner feeds it from the simulation, the scenario driver from the messages it receives; both then
call analysis.run_analysis.analyse_run, exactly what `payload_walk analyze` does with a recorded bag.

Samples are kept in growing float64 arrays, one per series and row width: a sample costs its numbers (8 bytes
each plus two for the stamp and the arrival order), not a Python list of floats (~1 MB per simulated second in
the scenario driver did that cost, which grew by 540 MB over the 10-minute soak).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from centauro_payload_walk.analysis.run_data import SERIES_KEYS, NodeDiagnostics, PolygonSeries, RunData, Series

_FIRST_ROWS = 256


class _Rows:
    """A growing (n, width) float64 array (capacity doubled when full)."""

    def __init__(self, width: int) -> None:
        self._data = np.empty((_FIRST_ROWS, width))
        self.n = 0

    def _room(self, rows: int) -> np.ndarray:
        if self.n + rows > len(self._data):
            grown = np.empty((max(2 * len(self._data), self.n + rows), self._data.shape[1]))
            grown[:self.n] = self._data[:self.n]
            self._data = grown
        return self._data

    def append(self, order: float, stamp_s: float, values: object) -> None:
        """The row (order, stamp, *values)."""
        data = self._room(1)
        data[self.n, 0] = order
        data[self.n, 1] = stamp_s
        data[self.n, 2:] = values
        self.n += 1

    def extend(self, block: np.ndarray) -> None:
        data = self._room(len(block))
        data[self.n:self.n + len(block)] = block
        self.n += len(block)

    @property
    def rows(self) -> np.ndarray:
        return self._data[:self.n]

    @property
    def nbytes(self) -> int:
        return int(self._data.nbytes)


class RunLog:
    def __init__(self) -> None:
        # key -> row width -> rows of (arrival order, stamp [s], values...)
        self._rows: dict[str, dict[int, _Rows]] = {}
        self._last_stamp_s: dict[str, float] = {}
        self._added = 0
        self._polygon_stamps = _Rows(2)  # (stamp [s], vertex count)
        self._polygon_vertices = _Rows(3)  # (x, y, z) of every polygon, one after the other
        self._diagnostics: dict[str, list[tuple[float, dict[str, float]]]] = {}  # ~1 Hz per node: small

    def add(self, key: str, stamp_s: float, values: Iterable[float]) -> None:
        """One sample of a contract key in analysis.run_data.SERIES_KEYS (same layout as the bag extractors)."""
        if key not in SERIES_KEYS:
            raise KeyError(f"'{key}' is not a series of the analysis; known: {SERIES_KEYS}")
        if not isinstance(values, (np.ndarray, list, tuple)):
            values = list(values)
        width = len(values)
        by_width = self._rows.setdefault(key, {})
        rows = by_width.get(width)
        if rows is None:
            rows = by_width[width] = _Rows(2 + width)
        rows.append(self._added, stamp_s, values)
        self._added += 1
        self._last_stamp_s[key] = float(stamp_s)

    def add_polygon(self, stamp_s: float, vertices: np.ndarray) -> None:
        vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
        self._polygon_stamps.extend(np.array([[stamp_s, len(vertices)]]))
        self._polygon_vertices.extend(vertices)

    def add_diagnostics(self, node: str, stamp_s: float, values: dict[str, float]) -> None:
        self._diagnostics.setdefault(node, []).append((float(stamp_s), dict(values)))

    def latest_stamp_s(self, key: str) -> float | None:
        """The stamp of the sample of `key` added last."""
        return self._last_stamp_s.get(key)

    def stored_bytes(self) -> int:
        """What the samples' arrays hold (allocated capacity) [bytes]."""
        arrays = [r for by_width in self._rows.values() for r in by_width.values()]
        arrays += [self._polygon_stamps, self._polygon_vertices]
        return sum(r.nbytes for r in arrays)

    def run_data(self, label: str, source: str = "live") -> RunData:
        """The samples ordered by stamp (equal stamps in arrival order). A series has the width of its earliest
        sample; samples of another width or with NaN/inf are dropped."""
        series = {}
        for key, by_width in self._rows.items():
            # the earliest sample (stamp, then arrival) sets the width
            width = min(by_width, key=lambda w: _earliest(by_width[w].rows))
            rows = by_width[width].rows
            rows = rows[np.argsort(rows[:, 1], kind="stable")]  # rows are in arrival order already
            kept = rows[np.all(np.isfinite(rows[:, 2:]), axis=1)]
            if len(kept):
                series[key] = Series(stamp_s=kept[:, 1].copy(), values=kept[:, 2:].copy())
        polygons = None
        if self._polygon_stamps.n:
            stamps, counts = self._polygon_stamps.rows[:, 0], self._polygon_stamps.rows[:, 1].astype(int)
            vertices = np.split(self._polygon_vertices.rows, np.cumsum(counts)[:-1])
            order = np.argsort(stamps, kind="stable")
            polygons = PolygonSeries(stamp_s=stamps[order].copy(), vertices=tuple(vertices[i].copy() for i in order))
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


def _earliest(rows: np.ndarray) -> tuple[float, float]:
    """(stamp, arrival) of the earliest row: what sorting all rows by stamp, stably, puts first."""
    first = np.flatnonzero(rows[:, 1] == rows[:, 1].min())
    if len(first) == 0:  # every stamp NaN: sorts after all others
        return (np.inf, float(rows[0, 0]))
    return (float(rows[first[0], 1]), float(rows[first[0], 0]))
