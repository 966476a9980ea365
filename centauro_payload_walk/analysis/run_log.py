"""Builds a RunData sample by sample (ROS-free): the live path to the same judging as the bag analyzer.

The headless runner feeds it from the simulation, the scenario driver from the messages it receives; both then
call analysis.run_analysis.analyse_run, exactly what `payload_walk analyze` does with a recorded bag.

Samples are kept as float64 rows, one array per series and row width: a sample costs its numbers (8 bytes each
plus two for the stamp and the arrival order), not a Python list of floats (~1 MB per simulated second in the
scenario driver did that cost, which grew by 540 MB over the 10-minute soak). Even so the judged topics are ~250 kB
per simulated second (the 10-minute soak: the driver +45 % resident), so only the newest block of each array stays
in memory and full blocks go to an unlinked temporary file (on disk, in the page cache rather than the process),
read back once, when the run is judged. The nodes' statuses on /diagnostics (~1 Hz per node of wall clock, for the
whole run: ~0.5 kB each kept in memory grew the driver by ~3 kB per wall second, docs/faults_history.md: soak) go
the same way, one row array per node and set of keys.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import IO

import numpy as np

from centauro_payload_walk.analysis.run_data import SERIES_KEYS, NodeDiagnostics, PolygonSeries, RunData, Series

_BLOCK_ROWS = 1024  # rows of an array in memory (5 s of a 200 Hz series); the rows before are spilled
_STATUS_BLOCK_ROWS = 64  # a node's statuses (~1 Hz, ~50 values each): 64 s, 25 kB


class _Rows:
    """Growing (n, width) float64 rows: the newest block in memory, the full blocks before it in a temporary file."""

    def __init__(self, width: int, block_rows: int | None = None) -> None:
        self._block = np.empty((_BLOCK_ROWS if block_rows is None else block_rows, width))
        self._in_block = 0
        self._spill: IO[bytes] | None = None
        self._spilled = 0

    @property
    def n(self) -> int:
        return self._spilled + self._in_block

    def _flush_if_full(self) -> None:
        if self._in_block < len(self._block):
            return
        if self._spill is None:
            self._spill = tempfile.TemporaryFile(prefix="run_log_")
        self._spill.write(self._block.tobytes())
        self._spilled += self._in_block
        self._in_block = 0

    def append(self, order: float, stamp_s: float, values: object) -> None:
        """The row (order, stamp, *values)."""
        self._flush_if_full()
        row = self._block[self._in_block]
        row[0] = order
        row[1] = stamp_s
        row[2:] = values
        self._in_block += 1

    def extend(self, block: np.ndarray) -> None:
        done = 0
        while done < len(block):
            self._flush_if_full()
            count = min(len(block) - done, len(self._block) - self._in_block)
            self._block[self._in_block:self._in_block + count] = block[done:done + count]
            self._in_block += count
            done += count

    @property
    def rows(self) -> np.ndarray:
        """Every row, in arrival order (reads the spilled ones back)."""
        newest = self._block[:self._in_block]
        if self._spill is None:
            return newest
        self._spill.seek(0)
        spilled = np.frombuffer(self._spill.read(), dtype=np.float64).reshape(self._spilled, -1)
        self._spill.seek(0, os.SEEK_END)
        return np.concatenate([spilled, newest])

    @property
    def nbytes(self) -> int:
        """Bytes held in memory."""
        return int(self._block.nbytes)


class RunLog:
    def __init__(self) -> None:
        # key -> row width -> rows of (arrival order, stamp [s], values...)
        self._rows: dict[str, dict[int, _Rows]] = {}
        self._last_stamp_s: dict[str, float] = {}
        self._added = 0
        self._polygon_stamps = _Rows(2)  # (stamp [s], vertex count)
        self._polygon_vertices = _Rows(3)  # (x, y, z) of every polygon, one after the other
        # node -> its statuses' keys -> rows of (arrival order, stamp [s], values...)
        self._diagnostics: dict[str, dict[tuple[str, ...], _Rows]] = {}
        self._statuses = 0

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
        by_keys = self._diagnostics.setdefault(node, {})
        keys = tuple(values)
        rows = by_keys.get(keys)
        if rows is None:
            rows = by_keys[keys] = _Rows(2 + len(keys), _STATUS_BLOCK_ROWS)
        rows.append(self._statuses, stamp_s, list(values.values()))
        self._statuses += 1

    def latest_stamp_s(self, key: str) -> float | None:
        """The stamp of the sample of `key` added last."""
        return self._last_stamp_s.get(key)

    def stored_bytes(self) -> int:
        """What the samples' arrays hold in memory [bytes]."""
        arrays = [r for by_width in self._rows.values() for r in by_width.values()]
        arrays += [self._polygon_stamps, self._polygon_vertices]
        arrays += [r for by_keys in self._diagnostics.values() for r in by_keys.values()]
        return sum(r.nbytes for r in arrays)

    def run_data(self, label: str, source: str = "live") -> RunData:
        """The samples ordered by stamp (equal stamps in arrival order). A series has the width of its earliest
        sample; samples of another width or with NaN/inf are dropped."""
        series = {}
        for key, by_width in self._rows.items():
            # the earliest sample (stamp, then arrival) sets the width
            rows_by_width = {width: rows.rows for width, rows in by_width.items()}
            width = min(rows_by_width, key=lambda w: _earliest(rows_by_width[w]))
            rows = rows_by_width[width]
            rows = rows[np.argsort(rows[:, 1], kind="stable")]  # rows are in arrival order already
            kept = rows[np.all(np.isfinite(rows[:, 2:]), axis=1)]
            if len(kept):
                series[key] = Series(stamp_s=kept[:, 1].copy(), values=kept[:, 2:].copy())
        polygons = None
        if self._polygon_stamps.n:
            stamp_rows = self._polygon_stamps.rows
            stamps, counts = stamp_rows[:, 0], stamp_rows[:, 1].astype(int)
            vertices = np.split(self._polygon_vertices.rows, np.cumsum(counts)[:-1])
            order = np.argsort(stamps, kind="stable")
            polygons = PolygonSeries(stamp_s=stamps[order].copy(), vertices=tuple(vertices[i].copy() for i in order))
        diagnostics = {}
        for node, by_keys in self._diagnostics.items():
            segments = [(keys, rows.rows) for keys, rows in by_keys.items()]
            arrival = np.concatenate([rows[:, 0] for _, rows in segments])
            stamps = np.concatenate([rows[:, 1] for _, rows in segments])
            order = np.argsort(arrival, kind="stable")  # the statuses in arrival order
            position = np.empty_like(order)
            position[order] = np.arange(len(order))
            values: dict[str, np.ndarray] = {k: np.full(len(order), np.nan)
                                             for k in sorted({k for keys, _ in segments for k in keys})}
            start = 0
            for keys, rows in segments:
                where = position[start:start + len(rows)]
                for column, key in enumerate(keys):
                    values[key][where] = rows[:, 2 + column]
                start += len(rows)
            diagnostics[node] = NodeDiagnostics(name=node, stamp_s=stamps[order], values=values)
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
