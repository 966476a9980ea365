"""All metrics of one run (JSON-ready) plus the derived traces the plots draw, computed once.

A metric group whose topics are missing is {"available": false, "reason": ...}; the other groups are unaffected.
Times in the metrics are relative to the run's first stamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from centauro_payload_walk.analysis import metrics as m
from centauro_payload_walk.analysis.run_data import POLYGON_KEY, RunData
from centauro_payload_walk.contract import FOOT_KEYS
from centauro_payload_walk.geometry2d import yaw_rad

LOOP_KEYS = ("loop_time_p50_ms", "loop_time_p99_ms", "loop_time_max_ms", "deadline_misses", "rejected_inputs")


@dataclass(frozen=True)
class Trace:
    """A derived signal for plotting: time relative to the run start [s] and values (n,) or (n, k)."""

    t_s: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class RunAnalysis:
    run: RunData
    metrics: dict[str, Any]
    traces: dict[str, Trace]  # "cop_outside_m", "zmp_outside_m", "com_offset_error_m", "force_sum_estimated_n", ...
    violations: dict[str, m.ViolationStats]  # "cop" / "zmp" -> outside-the-support-polygon statistics


def analyse_run(run: RunData, criteria: m.JudgingCriteria, nominal_mass_kg: float) -> RunAnalysis:
    analysis = _Analysis(run, criteria, nominal_mass_kg)
    metrics = {
        "label": run.label,
        "source": str(run.source),
        "duration_s": analysis.duration_s(),
        "warnings": list(run.warnings),
        "missing_topics": dict(sorted(run.missing.items())),
        # The CoP of the contact forces cannot leave the contacts' hull (unilateral forces); the true ZMP of the
        # motion can, which is the paper's stability measure (Fig. 8). Both are judged the same way.
        "cop_violation": analysis.polygon_violation("cop", "gt_cop"),
        "zmp_violation": analysis.polygon_violation("zmp", "gt_zmp"),
        "com_offset": analysis.com_offset(),
        "com_offset_error": analysis.pair_error("est_com_offset", "gt_com_offset", "com_offset_error_m"),
        "com_error": analysis.pair_error("est_com", "gt_com", "com_error_m"),
        "vertical_force": analysis.vertical_force(),
        "distance_walked": analysis.distance_walked(),
        "tracking": analysis.tracking(),
        "model_gap": analysis.model_gap(),
        "loaded_feet": analysis.loaded_feet(),
        "falls": analysis.falls(),
        "raised_ground": analysis.raised_ground(),
        "payload_identification": analysis.payload_identification(),
        "loop_times": analysis.loop_times(),
        "touchdown_knees": analysis.touchdown_knees(),
        "degraded_modes": analysis.degraded_modes(),
    }
    return RunAnalysis(run=run, metrics=metrics, traces=analysis.traces, violations=analysis.violations)


def _restarted_total(counter: np.ndarray) -> float:
    """The sum of a running total over restarts of its node: the last value before each drop, plus the last."""
    values = counter[np.isfinite(counter)]
    if values.size == 0:
        return 0.0
    drops = np.flatnonzero(np.diff(values) < 0.0)
    return float(values[drops].sum() + values[-1])


def _unavailable(reason: str) -> dict[str, Any]:
    return {"available": False, "reason": reason}


_SETTLED_AFTER_S = 3.0  # the identification's window: "within" counts from then on


def _settling(result: m.Settling, errors: np.ndarray, since_s: np.ndarray, tolerance: float) -> dict[str, Any]:
    """Settling, plus the median error and the share of samples within tolerance from 3 s into the span on."""
    later = errors[since_s >= _SETTLED_AFTER_S]
    return {"settling_s": result.time_s, "error_mean": result.error_mean, "error_max": result.error_max,
            "error_median_after_3s": float(np.median(later)) if later.size else None,
            "within_share_after_3s": float(np.mean(later <= tolerance)) if later.size else None}


def _worst_settling(segments: list[dict[str, Any]]) -> dict[str, Any]:
    """Per quantity over the segments: the longest settling (None if one never settled) and the largest error after."""
    worst: dict[str, Any] = {}
    for quantity in ("mass", "hands", "location"):
        results = [s[quantity] for s in segments if quantity in s]
        if not results:
            continue
        never = any(r["settling_s"] is None for r in results)
        settled = [r for r in results if r["settling_s"] is not None]
        worst[f"{quantity}_settling_max_s"] = None if never else max(r["settling_s"] for r in settled)
        worst[f"{quantity}_never_settled"] = sum(r["settling_s"] is None for r in results)
        worst[f"{quantity}_error_after_settling_max"] = max((r["error_max"] for r in settled), default=None)
    return worst


def _xy(values: np.ndarray) -> list[float]:
    return [float(values[0]), float(values[1])]


class _Analysis:
    def __init__(self, run: RunData, criteria: m.JudgingCriteria, nominal_mass_kg: float) -> None:
        self.run = run
        self.criteria = criteria
        self.nominal_mass_kg = nominal_mass_kg
        self.t0 = run.start_s
        self.traces: dict[str, Trace] = {}
        self.violations: dict[str, m.ViolationStats] = {}

    def _trace(self, name: str, stamp_s: np.ndarray, values: np.ndarray) -> None:
        self.traces[name] = Trace(t_s=np.asarray(stamp_s) - self.t0, values=np.asarray(values))

    def duration_s(self) -> float:
        ends = [float(s.stamp_s[-1]) for s in self.run.series.values()]
        return max(ends) - self.t0 if ends else 0.0

    def polygon_violation(self, name: str, key: str) -> dict[str, Any]:
        """How often and how far the point series `key` is outside the true support polygon."""
        reason = self.run.unavailable(key, POLYGON_KEY)
        polygons = self.run.support_polygon
        if reason or polygons is None:
            return _unavailable(reason or "no support polygons")
        points = self.run.series[key]
        i, j = m.match_nearest(points.stamp_s, polygons.stamp_s, self.criteria.max_match_gap_s)
        if not len(i):
            return _unavailable(f"no {key} sample has a support polygon within max_match_gap_s")
        distances = m.distances_outside_polygons(points.values[i, :2], [polygons.vertices[k][:, :2] for k in j])
        stats = m.violation_stats(distances, self.criteria.polygon_tolerance_m)
        self.violations[name] = stats
        self._trace(f"{name}_outside_m", points.stamp_s[i], distances)
        loaded = np.array([len(polygons.vertices[k]) for k in j])  # a vertex per loaded foot
        by_feet = {}
        for label, group in (("4", loaded == 4), ("3", loaded == 3), ("fewer than 3", loaded < 3)):
            part = m.violation_stats(distances[group], self.criteria.polygon_tolerance_m)
            by_feet[label] = {"samples": part.samples, "share_of_samples": part.samples / max(stats.samples, 1),
                              "violation_share": part.share, "share_of_all_violations":
                              part.violations / stats.violations if stats.violations else 0.0}
        return {
            "available": True,
            "samples": stats.samples,
            "violations": stats.violations,
            "share": stats.share,
            "distance_mean_m": stats.mean_distance_m,
            "distance_max_m": stats.max_distance_m,
            **self._largest_violation(points.stamp_s[i], distances, loaded),
            "samples_without_polygon": int(len(points) - len(i)),
            "by_loaded_feet": by_feet,  # loaded feet = vertices of the true support polygon
        }

    def _largest_violation(self, stamp_s: np.ndarray, distances: np.ndarray, loaded: np.ndarray) -> dict[str, Any]:
        """Where the largest distance outside was, how long that violation lasted, and the largest distance kept
        for at least sustained_violation_s; the share of violated samples in violations shorter than that."""
        criteria = self.criteria
        outside = np.isfinite(distances) & (distances > criteria.polygon_tolerance_m)
        span = criteria.sustained_violation_s
        result: dict[str, Any] = {
            "sustained_violation_s": span,
            "sustained_distance_max_m": m.sustained_distance_max_m(
                stamp_s, distances, span, criteria.max_match_gap_s, criteria.polygon_tolerance_m),
        }
        if not outside.any():
            return result
        worst = int(np.argmax(np.where(outside, distances, -np.inf)))
        episodes = m.violation_episodes(stamp_s, outside, criteria.max_match_gap_s)
        first, last = next(e for e in episodes if e[0] <= worst <= e[1])
        short = m.samples_per_span(stamp_s, span)
        period = float(np.median(np.diff(stamp_s))) if len(stamp_s) > 1 else 0.0
        result.update({
            "distance_max_at_s": float(stamp_s[worst] - self.t0),
            "distance_max_samples": last - first + 1,  # consecutive samples outside in the violation of the max
            "distance_max_lasted_s": (last - first + 1) * period,
            "distance_max_loaded_feet": int(loaded[worst]),
            # at the samples just before and after that violation (None at the run's ends)
            "distance_max_loaded_feet_before_after": [int(loaded[first - 1]) if first > 0 else None,
                                                      int(loaded[last + 1]) if last + 1 < len(loaded) else None],
            "short_violations_share": sum(b - a + 1 for a, b in episodes if b - a + 1 < short) / int(outside.sum()),
        })
        return result

    def com_offset(self) -> dict[str, Any]:
        reason = self.run.unavailable("est_com_offset")
        if reason:
            return _unavailable(reason)
        estimated = self.run.series["est_com_offset"]
        result: dict[str, Any] = {
            "available": True,
            "estimated_mean_xy_m": _xy(estimated.values.mean(axis=0)),
            "estimated_final_xy_m": _xy(estimated.values[-1]),
        }
        true = self.run.series.get("gt_com_offset")
        if true is not None:
            result["true_mean_xy_m"] = _xy(true.values.mean(axis=0))
            result["true_final_xy_m"] = _xy(true.values[-1])
        return result

    def pair_error(self, estimate_key: str, truth_key: str, trace: str) -> dict[str, Any]:
        reason = self.run.unavailable(estimate_key, truth_key)
        if reason:
            return _unavailable(reason)
        estimate, truth = self.run.series[estimate_key], self.run.series[truth_key]
        i, j = m.match_nearest(estimate.stamp_s, truth.stamp_s, self.criteria.max_match_gap_s)
        if not len(i):
            return _unavailable(f"no {estimate_key} sample has a {truth_key} sample within max_match_gap_s")
        errors = np.linalg.norm(estimate.values[i, :2] - truth.values[j, :2], axis=1)
        self._trace(trace, estimate.stamp_s[i], errors)
        stats = m.error_stats(errors, self.criteria.small_error_m)
        return {
            "available": True,
            "samples": stats.samples,
            "mean_m": stats.mean_m,
            "p95_m": stats.p95_m,
            "max_m": stats.max_m,
            "share_below_small": stats.share_below_small,
            "small_error_m": self.criteria.small_error_m,
        }

    def _force_sum(self, prefix: str) -> tuple[np.ndarray, np.ndarray] | None:
        """Sum of the four feet's vertical forces at the stamps where all four have a sample."""
        keys = [f"{prefix}_contact_force_{foot}" for foot in FOOT_KEYS]
        if self.run.unavailable(*keys):
            return None
        reference = self.run.series[keys[0]]
        rows = np.arange(len(reference))
        total = reference.values[:, 2].copy()
        for key in keys[1:]:
            other = self.run.series[key]
            i, j = m.match_nearest(reference.stamp_s[rows], other.stamp_s, self.criteria.max_match_gap_s)
            rows, total = rows[i], total[i] + other.values[j, 2]
        return reference.stamp_s[rows], total

    def vertical_force(self) -> dict[str, Any]:
        estimated, true = self._force_sum("est"), self._force_sum("gt")
        if estimated is None and true is None:
            return _unavailable(self.run.unavailable(*(f"est_contact_force_{f}" for f in FOOT_KEYS)) or "")
        result: dict[str, Any] = {"available": True}
        payload = self.run.series.get("gt_payload_mass")
        if payload is None:
            result["weight_unavailable"] = self.run.unavailable("gt_payload_mass")
        for name, summed in (("estimated", estimated), ("true", true)):
            if summed is None:
                result[f"{name}_unavailable"] = "not all four feet recorded"
                continue
            stamps, total = summed
            self._trace(f"force_sum_{name}_n", stamps, total)
            result[f"{name}_sum_mean_n"] = float(total.mean())
            result[f"{name}_sum_max_n"] = float(total.max())
            if payload is not None:
                weight = m.robot_weight_n(m.sample_and_hold(payload.stamp_s, payload.values.sum(axis=1), stamps),
                                          self.nominal_mass_kg)
                self._trace(f"weight_{name}_n", stamps, weight)
                result["weight_mean_n"] = float(weight.mean())
                result[f"{name}_relative_error_mean"] = float(np.mean(np.abs(total - weight) / weight))
        return result

    def distance_walked(self) -> dict[str, Any]:
        reason = self.run.unavailable("gt_odom")
        if reason:
            return _unavailable(reason)
        odom = self.run.series["gt_odom"]
        xy = odom.values[:, :2]
        return {
            "available": True,
            "forward_m": float(xy[-1, 0] - xy[0, 0]),
            "net_displacement_m": m.net_displacement_m(xy),
            "path_length_m": m.path_length_m(odom.stamp_s, xy, self.criteria.path_sample_period_s),
        }

    def tracking(self) -> dict[str, Any]:
        """Commanded vs achieved displacement and heading change over the run: the commanded twist (body frame)
        integrated from the true start pose, against the true pelvis."""
        reason = self.run.unavailable("gt_odom", "cmd_vel")
        if reason:
            return _unavailable(reason)
        odom, command = self.run.series["gt_odom"], self.run.series["cmd_vel"]
        start_yaw = yaw_rad(odom.values[0, 3:7])
        end_s = float(odom.stamp_s[-1])
        commanded_xy, commanded_yaw = m.integrate_body_twist(command.stamp_s, command.values, np.array([end_s]),
                                                             start_yaw)
        achieved_xy = odom.values[-1, :2] - odom.values[0, :2]
        yaws = np.unwrap([yaw_rad(q) for q in odom.values[:, 3:7]])
        commanded_turn = float(commanded_yaw[0] - start_yaw)
        achieved_turn = float(yaws[-1] - yaws[0])
        commanded_distance = float(np.linalg.norm(commanded_xy[0]))
        position_error = float(np.linalg.norm(achieved_xy - commanded_xy[0]))
        heading_error = abs(achieved_turn - commanded_turn)
        tolerance = self.criteria.tracking_tolerance
        heading_tolerance = max(tolerance * abs(commanded_turn), math.radians(self.criteria.min_heading_tolerance_deg))
        return {
            "available": True,
            "commanded_displacement_xy_m": _xy(commanded_xy[0]),
            "achieved_displacement_xy_m": _xy(achieved_xy),
            "commanded_distance_m": commanded_distance,
            "achieved_distance_m": float(np.linalg.norm(achieved_xy)),
            "position_error_m": position_error,  # |achieved - commanded displacement|
            "position_error_share": position_error / commanded_distance if commanded_distance > 0.0 else None,
            "commanded_heading_change_deg": math.degrees(commanded_turn),
            "achieved_heading_change_deg": math.degrees(achieved_turn),
            "heading_error_deg": math.degrees(heading_error),
            "within_tolerance": bool(position_error <= tolerance * commanded_distance + 1e-9
                                     and heading_error <= heading_tolerance),
            "tolerance": tolerance,
        }

    def model_gap(self) -> dict[str, Any]:
        """How far the controller's model pelvis is from the true one (x, y): the IK's idea of where the robot is."""
        reason = self.run.unavailable("wbc_model_odom", "gt_odom")
        if reason:
            return _unavailable(reason)
        model, truth = self.run.series["wbc_model_odom"], self.run.series["gt_odom"]
        i, j = m.match_nearest(model.stamp_s, truth.stamp_s, self.criteria.max_match_gap_s)
        if not len(i):
            return _unavailable("no wbc_model_odom sample has a gt_odom sample within max_match_gap_s")
        gap = np.linalg.norm(model.values[i, :2] - truth.values[j, :2], axis=1)
        self._trace("model_gap_m", model.stamp_s[i], gap)
        worst = int(np.argmax(gap))
        return {"available": True, "samples": int(len(gap)), "max_m": float(gap[worst]),
                "max_at_s": float(model.stamp_s[i][worst] - self.t0), "mean_m": float(gap.mean()),
                "final_m": float(gap[-1])}

    def loaded_feet(self) -> dict[str, Any]:
        """How many feet carry load (vertices of the true support polygon) against how many the plan has in stance,
        leaving out samples within contact_change_window_s of a planned touchdown or lift-off."""
        polygons = self.run.support_polygon
        if polygons is None or not len(polygons):
            return _unavailable(self.run.unavailable(POLYGON_KEY) or "no support polygons")
        loaded = np.array([len(vertices) for vertices in polygons.vertices])
        counts = {str(k): float(np.mean(loaded == k)) for k in range(5)}
        result: dict[str, Any] = {"available": True, "samples": int(len(loaded)), "share_by_count": counts}
        plan = self.run.series.get("planner_contacts")
        if plan is None:
            result["planned_unavailable"] = self.run.unavailable("planner_contacts")
            return result
        window = self.criteria.contact_change_window_s
        judged = ~m.near_changes(m.contact_changes(plan.stamp_s, plan.values), polygons.stamp_s, window)
        judged &= polygons.stamp_s >= plan.stamp_s[0]
        planned = m.sample_and_hold(plan.stamp_s, (plan.values > 0.5).sum(axis=1), polygons.stamp_s)
        judged_count = int(judged.sum())
        result.update({
            "judged_samples": judged_count,
            "contact_change_window_s": window,
            "fewer_than_three_share": float(np.mean(loaded[judged] < 3)) if judged_count else None,
            "fewer_than_planned_share": float(np.mean(loaded[judged] < planned[judged])) if judged_count else None,
        })
        return result

    def _start_ground_z(self) -> float:
        """The ground under the start pose: the first support polygon's contact height (flat ground: 0)."""
        polygons = self.run.support_polygon
        has_ground = polygons is not None and len(polygons.vertices[0]) > 0
        return float(polygons.vertices[0][:, 2].mean()) if polygons is not None and has_ground else 0.0

    def falls(self) -> dict[str, Any]:
        odom, contacts = self.run.series.get("gt_odom"), self.run.series.get("gt_non_foot_contacts")
        if odom is None and contacts is None:
            return _unavailable(self.run.unavailable("gt_odom", "gt_non_foot_contacts") or "")
        ground_z = self._start_ground_z()
        result = m.detect_fall(
            odom.stamp_s if odom is not None else None,
            odom.values if odom is not None else None,
            ground_z,
            contacts.stamp_s if contacts is not None else None,
            contacts.values[:, 0] if contacts is not None else None,
            self.criteria,
        )
        return {
            "available": True,
            "fell": result.fell,
            "time_s": result.time_s - self.t0 if result.time_s is not None else None,
            "reason": result.reason,
            "start_ground_z_m": ground_z,
            "criteria_checked": [
                name for name, s in (("pelvis pose", odom), ("non-foot contacts", contacts)) if s is not None
            ],
        }

    def raised_ground(self) -> dict[str, Any]:
        """Loaded feet on ground higher than the start (test-3: the step), from the true support polygon's vertices."""
        polygons = self.run.support_polygon
        if polygons is None or not len(polygons):
            return _unavailable(self.run.unavailable(POLYGON_KEY) or "no support polygons")
        threshold = self.criteria.raised_foot_m
        counts = m.raised_vertex_counts(polygons.vertices, self._start_ground_z(), threshold)
        total = np.array([len(vertices) for vertices in polygons.vertices])
        all_up = np.flatnonzero((counts == 4) & (total == 4))
        return {
            "available": True,
            "max_feet_raised": int(counts.max()),
            "all_four_raised_first_s": float(polygons.stamp_s[all_up[0]] - self.t0) if len(all_up) else None,
            "raised_foot_m": threshold,
        }

    def payload_identification(self) -> dict[str, Any]:
        """The identified payload against the truth, per span of constant true payload (start, pick-up, drop)."""
        keys = ("est_payload_mass", "est_payload_hands", "est_payload_confidence", "gt_payload_mass")
        reason = self.run.unavailable(*keys)
        if reason:
            return _unavailable(reason)
        series = {key: self.run.series[key] for key in (*keys, "gt_payload_location") if key in self.run.series}
        estimate = series["est_payload_mass"]
        t = estimate.stamp_s

        def at(key: str) -> np.ndarray:  # (n, k) series `key` at the estimate stamps
            return m.sample_and_hold(series[key].stamp_s, series[key].values, t)

        hands, confidence = at("est_payload_hands"), at("est_payload_confidence")
        truth = series["gt_payload_mass"]
        true_hands = m.sample_and_hold(truth.stamp_s, truth.values, t)
        mass_error = np.abs(estimate.values[:, 0] - true_hands.sum(axis=1))
        hand_error = np.max(np.abs(hands - true_hands), axis=1)
        location = series.get("gt_payload_location")
        location_error = (np.linalg.norm(estimate.values[:, 1:3] - at("gt_payload_location")[:, :2], axis=1)
                          if location is not None else None)
        self._trace("payload_mass_estimated_kg", t, estimate.values[:, 0])
        self._trace("payload_mass_true_kg", t, true_hands.sum(axis=1))
        self._trace("payload_mass_confidence", t, confidence[:, 0])
        c = self.criteria
        segments = []
        for start, stop, true in m.change_segments(truth.stamp_s, truth.values, float(t[-1]) + 1e-9):
            rows = (t >= start) & (t < stop)
            if not rows.any():
                continue
            since = t[rows] - start
            confident = confidence[rows, 0] >= c.payload_confident
            # a causal estimate cannot know of a change before the data shows it: judged from 0.5 s after the start
            judged = confident & (since >= 0.5)
            segment: dict[str, Any] = {
                "start_s": start - self.t0,
                "duration_s": stop - start,
                "true_hand_kg": [float(v) for v in true],
                "mass": _settling(m.settling(since, mass_error[rows], c.payload_mass_tolerance_kg),
                                  mass_error[rows], since, c.payload_mass_tolerance_kg),
                "mass_error_last_1s_kg": float(mass_error[rows][since >= since[-1] - 1.0].mean()),
                "hands": _settling(m.settling(since, hand_error[rows], c.payload_hand_tolerance_kg),
                                   hand_error[rows], since, c.payload_hand_tolerance_kg),
                "confident_share": float(confident.mean()),
                "first_confident_s": float(since[confident][0]) if confident.any() else None,
                "confident_mass_error_max_kg": float(mass_error[rows][judged].max()) if judged.any() else None,
            }
            if location_error is not None and float(np.sum(true)) > c.payload_mass_tolerance_kg:
                segment["location"] = _settling(m.settling(since, location_error[rows], c.payload_location_tolerance_m),
                                                location_error[rows], since, c.payload_location_tolerance_m)
            segments.append(segment)
        return {"available": True, "segments": segments, **_worst_settling(segments),
                "tolerances": {"mass_kg": c.payload_mass_tolerance_kg, "hands_kg": c.payload_hand_tolerance_kg,
                               "location_m": c.payload_location_tolerance_m, "confident": c.payload_confident}}

    def degraded_modes(self) -> dict[str, Any]:
        """Per node and degraded mode: time spent in it [s] and how often it was entered (degraded_modes.py).

        The nodes publish running totals; a node that restarted starts them again from 0, so the totals of each
        run of a node (between two drops of the counter) are added up."""
        if not self.run.diagnostics:
            return _unavailable(self.run.unavailable("diagnostics") or "no node status in /diagnostics")
        nodes: dict[str, dict[str, Any]] = {}
        for name, node in sorted(self.run.diagnostics.items()):
            modes = sorted(key.removeprefix("degraded_").removesuffix("_time_s") for key in node.values
                           if key.startswith("degraded_") and key.endswith("_time_s"))
            for mode in modes:
                time_s = _restarted_total(node.values[f"degraded_{mode}_time_s"])
                entries = _restarted_total(node.values.get(f"degraded_{mode}_entries", np.zeros(0)))
                if entries > 0 or time_s > 0.0:
                    nodes.setdefault(name, {})[mode] = {"time_s": time_s, "entries": int(round(entries))}
        total = sum(mode["time_s"] for modes in nodes.values() for mode in modes.values())
        return {"available": True, "degraded": bool(nodes), "time_s_total": total, "nodes": nodes}

    def touchdown_knees(self) -> dict[str, Any]:
        """The measured knee bend at the planned touchdowns, per leg pair (the controller's /diagnostics: running
        counts and min / p10 / median over its run so far, so the last values hold for the whole run), and at the
        landings (the foot loaded again after its swing, per the controller's base state)."""
        nodes = [node for name, node in self.run.diagnostics.items() if name.endswith("whole_body_controller")]
        if not nodes or "front_touchdowns" not in nodes[0].values:
            return _unavailable(self.run.unavailable("diagnostics") or "no touchdown knees in the controller's status")
        values = nodes[0].values

        def last(key: str) -> float | None:
            finite = values.get(key, np.zeros(0))
            finite = finite[np.isfinite(finite)]
            return float(finite[-1]) if finite.size else None

        result: dict[str, Any] = {"available": True}
        for pair in ("front", "hind"):
            result[pair] = {"touchdowns": int(last(f"{pair}_touchdowns") or 0),
                            "straight": int(last(f"{pair}_straight_knee_touchdowns") or 0),
                            **{f"{name}_rad": last(f"{pair}_touchdown_knee_{name}_rad")
                               for name in ("min", "p10", "median")}}
            if f"{pair}_landings" in values:  # when the base state first has the foot loaded again (newer runs)
                result[pair]["landing"] = {"landings": int(last(f"{pair}_landings") or 0),
                                           "straight": int(last(f"{pair}_straight_knee_landings") or 0),
                                           **{f"{name}_rad": last(f"{pair}_landing_knee_{name}_rad")
                                              for name in ("min", "p10", "median")}}
        return result

    def loop_times(self) -> dict[str, Any]:
        if not self.run.diagnostics:
            return _unavailable(self.run.unavailable("diagnostics") or "no node status in /diagnostics")
        nodes = {}
        for name, node in sorted(self.run.diagnostics.items()):
            summary: dict[str, Any] = {"samples": len(node.stamp_s)}
            for key in LOOP_KEYS:
                values = node.values.get(key)
                if values is None or not np.isfinite(values).any():
                    continue
                finite = values[np.isfinite(values)]
                # p50/p99 and the counters are cumulative over each node's window: report the last value;
                # the maximum is the worst over the whole run.
                summary[key] = float(finite.max() if key == "loop_time_max_ms" else finite[-1])
            nodes[name] = summary
        return {"available": True, "nodes": nodes}
