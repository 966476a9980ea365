"""RunLog's arrays judge exactly as its former Python lists did (kept here as the oracle), on a headless run of
test-1 with out-of-order, malformed and repeated samples mixed in; and it stores a sample as its numbers."""

from __future__ import annotations

import json
import tracemalloc
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from centauro_payload_walk.analysis import run_log
from centauro_payload_walk.analysis.metrics import JudgingCriteria
from centauro_payload_walk.analysis.report import summary_table
from centauro_payload_walk.analysis.run_analysis import analyse_run
from centauro_payload_walk.analysis.run_data import SERIES_KEYS, NodeDiagnostics, PolygonSeries, RunData, Series
from centauro_payload_walk.analysis.run_log import RunLog
from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig


class ListRunLog:
    """RunLog as it was before 2026-12-16: every sample a (stamp, list of floats) tuple."""

    def __init__(self) -> None:
        self._rows: dict[str, list[tuple[float, list[float]]]] = {}
        self._polygons: list[tuple[float, np.ndarray]] = []
        self._diagnostics: dict[str, list[tuple[float, dict[str, float]]]] = {}

    def add(self, key: str, stamp_s: float, values: Iterable[float]) -> None:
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


class Tee:
    """Both logs get every call, as the headless runner makes them."""

    def __init__(self, *logs: Any) -> None:
        self.logs = logs

    def __getattr__(self, name: str) -> Any:
        def call(*args: Any) -> Any:
            results = [getattr(log, name)(*args) for log in self.logs]
            assert all(r == results[0] for r in results), (name, args, results)  # latest_stamp_s
            return results[0]
        return call

    def add(self, key: str, stamp_s: float, values: Iterable[float]) -> None:
        kept = values if isinstance(values, (np.ndarray, list, tuple)) else list(values)
        for log in self.logs:  # a generator to each, if one was given
            log.add(key, stamp_s, kept if kept is values else iter(kept))

    def run_data(self, label: str, source: str = "live") -> RunData:
        return self.logs[0].run_data(label, source)  # type: ignore[no-any-return]


WIDTHS = {"gt_com": 3, "est_com": 3, "gt_payload_mass": 2, "planner_contacts": 4, "est_payload_hands": 2}


def _mess_up(log: Any, rng: np.random.Generator, first_s: float, last_s: float) -> None:
    """What a live run can deliver too: late, repeated, NaN and wrongly sized samples, a generator of values."""
    for key, real_width in WIDTHS.items():
        for _ in range(20):
            stamp = float(rng.choice([first_s, last_s, rng.uniform(first_s, last_s)]))
            width = int(rng.choice([real_width] * 3 + [real_width - 1, real_width + 1]))
            values = rng.normal(size=width)
            if rng.random() < 0.3:
                values[rng.integers(width)] = rng.choice([np.nan, np.inf])
            log.add(key, stamp, (v for v in values) if rng.random() < 0.2 else values)
    for stamp in (first_s, first_s, last_s):
        log.add_polygon(stamp, rng.normal(size=(int(rng.integers(2, 6)), 3)))


def _same_run_data(a: RunData, b: RunData) -> None:
    assert a.series.keys() == b.series.keys()
    for key in a.series:
        np.testing.assert_array_equal(a.series[key].stamp_s, b.series[key].stamp_s, err_msg=key)
        np.testing.assert_array_equal(a.series[key].values, b.series[key].values, err_msg=key)
    assert a.missing == b.missing
    np.testing.assert_array_equal(a.support_polygon.stamp_s, b.support_polygon.stamp_s)
    assert len(a.support_polygon.vertices) == len(b.support_polygon.vertices)
    for va, vb in zip(a.support_polygon.vertices, b.support_polygon.vertices):
        np.testing.assert_array_equal(va, vb)
    assert a.diagnostics.keys() == b.diagnostics.keys()
    for node in a.diagnostics:
        np.testing.assert_array_equal(a.diagnostics[node].stamp_s, b.diagnostics[node].stamp_s, err_msg=node)
        assert a.diagnostics[node].values.keys() == b.diagnostics[node].values.keys()
        for key, values in a.diagnostics[node].values.items():
            np.testing.assert_array_equal(values, b.diagnostics[node].values[key], err_msg=f"{node} {key}")


SMALL_BLOCK_ROWS = 64  # so that 2 s of a 200 Hz series spill several blocks to the temporary file


@pytest.fixture(scope="module")
def logs() -> Iterator[tuple[RunLog, ListRunLog, HeadlessRunner]]:
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(run_log, "_BLOCK_ROWS", SMALL_BLOCK_ROWS)
        new, old = RunLog(), ListRunLog()
        runner = HeadlessRunner(RunConfig(load_scenario("test-1"), duration_s=2.0))
        tee = Tee(new, old)
        runner._log = tee  # type: ignore[assignment]
        _mess_up(tee, np.random.default_rng(3), 0.2, 2.0)  # after the first real samples: they set the widths
        runner.run()
        yield new, old, runner


def test_arrays_judge_as_the_lists_did(logs: tuple[RunLog, ListRunLog, HeadlessRunner]) -> None:
    new, old, runner = logs
    new_data, old_data = new.run_data("test-1", "headless"), old.run_data("test-1", "headless")
    _same_run_data(new_data, old_data)
    criteria, mass = JudgingCriteria(), runner.robot.total_mass_kg
    new_metrics = analyse_run(new_data, criteria, mass).metrics
    old_metrics = analyse_run(old_data, criteria, mass).metrics
    assert json.dumps(new_metrics, default=float, sort_keys=True) == json.dumps(old_metrics, default=float,
                                                                                  sort_keys=True)
    assert new_metrics["duration_s"] > 1.5  # a real run was judged


def test_memory_holds_one_block_per_array(logs: tuple[RunLog, ListRunLog, HeadlessRunner]) -> None:
    """However long the run, each array keeps only its newest block in memory; the rest is in the spill file."""
    new, _, _ = logs
    data = new.run_data("test-1")
    assert max(len(s.stamp_s) for s in data.series.values()) > 3 * SMALL_BLOCK_ROWS  # the run did spill
    numbers = sum(s.values.size + 2 * len(s.stamp_s) for s in data.series.values())
    numbers += 4 * sum(len(v) for v in data.support_polygon.vertices)
    assert new.stored_bytes() < 8 * numbers / 2


def test_spilled_rows_read_back_whole_and_in_order(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(run_log, "_BLOCK_ROWS", 5)
    log, rng = RunLog(), np.random.default_rng(0)
    expected = rng.normal(size=(23, 3))
    for i, values in enumerate(expected[:11]):
        log.add("gt_com", 0.01 * i, values)
    vertices = rng.normal(size=(17, 3))
    log.add_polygon(0.0, vertices[:4])
    in_memory = log.stored_bytes()
    log.add_polygon(0.01, vertices[4:])  # 13 rows at once: spills in the middle of one extend
    for i, values in enumerate(expected[11:], start=11):
        log.add("gt_com", 0.01 * i, values)
    assert log.stored_bytes() == in_memory  # twice the rows, the same memory
    data = log.run_data("synthetic")
    np.testing.assert_array_equal(data.series["gt_com"].values, expected)
    np.testing.assert_array_equal(data.series["gt_com"].stamp_s, 0.01 * np.arange(23))
    np.testing.assert_array_equal(np.concatenate(data.support_polygon.vertices), vertices)
    log.add("gt_com", 0.5, expected[0])  # still appendable after a read-back
    assert len(log.run_data("synthetic").series["gt_com"].stamp_s) == 24


@pytest.mark.parametrize("seed", range(5))
def test_width_and_order_as_the_lists_chose_them(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Pure streams with ties of stamps between widths: the earliest sample (stamp, then arrival) sets a series'
    width; equal stamps keep their arrival order (blocks of 7 rows: most rows come back from the spill file)."""
    monkeypatch.setattr(run_log, "_BLOCK_ROWS", 7)
    rng = np.random.default_rng(seed)
    new, old = RunLog(), ListRunLog()
    tee = Tee(new, old)
    for _ in range(400):
        key = str(rng.choice(list(WIDTHS)))
        width = int(rng.choice([1, 2, 3]))
        values = rng.normal(size=width)
        if rng.random() < 0.2:
            values[0] = np.nan
        tee.add(key, float(rng.integers(0, 20)) * 0.5, values)
        if rng.random() < 0.1:
            tee.add_polygon(float(rng.integers(0, 20)) * 0.5, rng.normal(size=(int(rng.integers(1, 5)), 3)))
        assert tee.latest_stamp_s(key) is not None
    tee.add_polygon(0.0, np.zeros((3, 3)))
    _same_run_data(new.run_data("synthetic"), old.run_data("synthetic"))


@pytest.mark.parametrize("seed", range(3))
def test_statuses_spill_and_read_back_as_the_lists_kept_them(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each node's /diagnostics statuses, their keys changing now and then (a counter that appears, a mode), some
    statuses out of stamp order: read back in arrival order with NaN where a status lacks a key, as the list log
    kept them; the memory they hold stops growing once they spill (blocks of 4 statuses here; ~1 Hz per node for
    the whole run: the driver grew ~3 kB per wall second while it kept them all, docs/faults_history.md, soak)."""
    monkeypatch.setattr(run_log, "_STATUS_BLOCK_ROWS", 4)
    rng = np.random.default_rng(seed)
    new, old = RunLog(), ListRunLog()
    keys = [f"value_{k}" for k in range(12)]
    key_sets = {node: [keys[:6]] for node in ("/a", "/b", "/c")}
    for i in range(300):
        node = str(rng.choice(list(key_sets)))
        if rng.random() < 0.05:  # a new set of keys for that node, or back to one it had
            key_sets[node].append(sorted(rng.choice(keys, size=int(rng.integers(1, 12)), replace=False)))
        chosen = key_sets[node][int(rng.integers(len(key_sets[node])))] if rng.random() < 0.2 else key_sets[node][-1]
        status = {k: float(rng.normal()) for k in chosen}
        stamp = 0.5 * i + (float(rng.uniform(-3.0, 0.0)) if rng.random() < 0.1 else 0.0)
        new.add_diagnostics(node, stamp, status)
        old.add_diagnostics(node, stamp, status)
    held = new.stored_bytes()
    more = [(str(node), 0.5 * i, {k: float(rng.normal()) for k in key_sets[str(node)][-1]})
            for i, node in enumerate(rng.choice(list(key_sets), size=400), start=300)]  # keys seen before
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for status in more:
            new.add_diagnostics(*status)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert grown < 20_000, f"{grown} bytes more in memory after 400 statuses"  # all kept in memory: ~200 kB
    assert new.stored_bytes() == held
    for status in more:
        old.add_diagnostics(*status)
    new_data, old_data = new.run_data("synthetic"), old.run_data("synthetic")
    for data in (new_data, old_data):
        assert set(data.diagnostics) == {"/a", "/b", "/c"}
    for node in new_data.diagnostics:
        np.testing.assert_array_equal(new_data.diagnostics[node].stamp_s, old_data.diagnostics[node].stamp_s)
        assert new_data.diagnostics[node].values.keys() == old_data.diagnostics[node].values.keys()
        for key, values in new_data.diagnostics[node].values.items():
            np.testing.assert_array_equal(values, old_data.diagnostics[node].values[key], err_msg=f"{node} {key}")
    sets = sum(len({tuple(s) for s in sets}) for sets in key_sets.values())
    assert held - RunLog().stored_bytes() <= sets * 4 * (2 + len(keys)) * 8  # one block per set of keys


def test_the_touchdown_knees_are_read_from_the_controllers_last_status() -> None:
    """The controller's /diagnostics carry running counts and bends: the analyzer reports the last (the whole run),
    per leg pair, in the metrics and in the report's table; a pair without touchdowns has no bends."""
    log = RunLog()
    log.add("gt_com", 0.0, [0.0, 0.0, 0.7])
    log.add("gt_com", 2.0, [0.1, 0.0, 0.7])
    empty = {"front_touchdowns": 0, "front_straight_knee_touchdowns": 0, "hind_touchdowns": 0,
             "hind_straight_knee_touchdowns": 0}
    log.add_diagnostics("/whole_body_controller", 1.0, empty)
    log.add_diagnostics("/whole_body_controller", 2.0, {
        **empty, "front_touchdowns": 3, "front_straight_knee_touchdowns": 2, "front_touchdown_knee_min_rad": 0.1,
        "front_touchdown_knee_p10_rad": 0.12, "front_touchdown_knee_median_rad": 0.2})
    metrics = analyse_run(log.run_data("knees"), JudgingCriteria(), 100.0).metrics
    knees = metrics["touchdown_knees"]
    assert knees["front"] == {"touchdowns": 3, "straight": 2, "min_rad": 0.1, "p10_rad": 0.12, "median_rad": 0.2}
    assert knees["hind"]["touchdowns"] == 0 and knees["hind"]["median_rad"] is None
    row = next(line for line in summary_table([metrics]) if "knee bend" in line)
    assert "2 / 3, 0.10, 0.12, 0.20 / 0 / 0, n/a" in row
    assert not analyse_run(RunLog().run_data("none"), JudgingCriteria(), 100.0).metrics["touchdown_knees"]["available"]
