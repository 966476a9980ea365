"""The judging of a run as pure functions on numpy arrays (ROS-free).

One implementation for the offline analyzer and the live monitor of the scenario driver: CoP/ZMP outside the
support polygon (paper Fig. 8), falls, distance walked, estimation errors, pairing of samples by time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.geometry2d import signed_distance_to_polygon
from centauro_payload_walk.planner.footsteps import GaitFrame
from centauro_payload_walk.robot_model import GRAVITY_MPS2


@dataclass(frozen=True)
class JudgingCriteria:
    """Thresholds of the judging. Defaults: CENTAURO stands with its pelvis ~0.79 m above the ground."""

    min_pelvis_height_m: float = 0.45  # pelvis lower than this above the start ground = fallen
    max_tilt_deg: float = 30.0  # pelvis z axis further than this from vertical = fallen
    max_non_foot_contacts: int = 0  # more ground contacts of non-foot geometry than this = fallen
    polygon_tolerance_m: float = 1e-6  # a CoP/ZMP closer than this outside the polygon counts as inside (round-off)
    small_error_m: float = 0.03  # paper Fig. 3: the CoM-offset error is "often less than 3 cm"
    # Path length from pelvis positions one crawl cycle apart (4 x (t_s 1.0 + t_c 0.5) s): the gait's sway cancels.
    path_sample_period_s: float = 6.0
    max_match_gap_s: float = 0.006  # samples of two topics pair up if their stamps differ by at most this
    raised_foot_m: float = 0.05  # a support-polygon vertex this far above the start ground stands on raised ground
    # Samples this close (in all, centred) to a planned touchdown or lift-off are not judged for loaded feet: the real
    # foot lands or unloads within a few ms of the planned instant.
    contact_change_window_s: float = 0.02
    # The largest CoP/ZMP distance outside is also given kept for at least this long (the smallest distance over the
    # span, 4 samples at 200 Hz): a stance foot unloading for one 5 ms sample collapses the true support polygon for
    # that sample only, and the single-sample maximum is then decided by which foot unloaded
    # (docs/tracking_history.md, "The largest ZMP distance: single samples"). The same 20 ms as the contact-change
    # window.
    sustained_violation_s: float = 0.02
    tracking_tolerance: float = 0.10  # achieved distance / heading change within this share of the commanded
    min_heading_tolerance_deg: float = 3.0  # ... but at least this (a straight walk commands no turn)
    # Payload identification: an estimate within these of the truth is "settled"; confident = confidence >= 0.5
    payload_mass_tolerance_kg: float = 2.0  # 10 % of the paper's 2 x 10 kg
    payload_hand_tolerance_kg: float = 3.0
    payload_location_tolerance_m: float = 0.10
    payload_confident: float = 0.5

    def __post_init__(self) -> None:
        for name in ("min_pelvis_height_m", "max_tilt_deg", "path_sample_period_s", "raised_foot_m",
                     "payload_mass_tolerance_kg", "payload_hand_tolerance_kg", "payload_location_tolerance_m",
                     "payload_confident"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(name, f"must be > 0, got {getattr(self, name)}")
        for name in ("polygon_tolerance_m", "small_error_m", "max_match_gap_s", "max_non_foot_contacts",
                     "contact_change_window_s", "sustained_violation_s", "tracking_tolerance",
                     "min_heading_tolerance_deg"):
            if getattr(self, name) < 0:
                raise ConfigError(name, f"must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class ViolationStats:
    """Share of samples with the CoP outside the support polygon, and how far outside (violated samples only)."""

    samples: int
    violations: int
    distances_m: np.ndarray  # (violations,) distance outside of each violated sample

    @property
    def share(self) -> float:
        return self.violations / self.samples if self.samples else 0.0

    @property
    def mean_distance_m(self) -> float | None:
        return float(self.distances_m.mean()) if self.violations else None

    @property
    def max_distance_m(self) -> float | None:
        return float(self.distances_m.max()) if self.violations else None


@dataclass(frozen=True)
class ErrorStats:
    samples: int
    mean_m: float
    p95_m: float
    max_m: float
    share_below_small: float  # share of samples below JudgingCriteria.small_error_m


@dataclass(frozen=True)
class FallResult:
    fell: bool
    time_s: float | None  # first sample that met a fall criterion
    reason: str  # "" if the robot did not fall


def distance_outside_polygon(point_xy: np.ndarray, polygon_xy: np.ndarray) -> float:
    """0 inside (or on) a convex CCW polygon, else the distance to it [m]; inf for an empty polygon."""
    return max(0.0, signed_distance_to_polygon(point_xy, polygon_xy))


def distances_outside_polygons(points_xy: np.ndarray, polygons_xy: Sequence[np.ndarray]) -> np.ndarray:
    """distance_outside_polygon for each (point (2,), polygon (k, 2)) pair. points_xy (n, 2) -> (n,)."""
    if len(points_xy) != len(polygons_xy):
        raise ValueError(f"{len(points_xy)} points for {len(polygons_xy)} polygons")
    return np.array([distance_outside_polygon(p, poly) for p, poly in zip(points_xy, polygons_xy)], dtype=float)


def violation_stats(distances_outside_m: np.ndarray, tolerance_m: float) -> ViolationStats:
    """distances_outside_m (n,) from distances_outside_polygons; non-finite entries (no polygon) are left out."""
    distances = np.asarray(distances_outside_m, dtype=float)
    distances = distances[np.isfinite(distances)]
    violated = distances[distances > tolerance_m]
    return ViolationStats(samples=len(distances), violations=len(violated), distances_m=violated)


def violation_episodes(stamp_s: np.ndarray, outside: np.ndarray, max_gap_s: float) -> list[tuple[int, int]]:
    """(first, last) indices of the runs of consecutive samples with `outside` (n,) true; a stamp gap above
    max_gap_s ends a run."""
    stamps = np.asarray(stamp_s, dtype=float)
    flags = np.asarray(outside, dtype=bool)
    episodes: list[tuple[int, int]] = []
    first = None
    for i, flag in enumerate(flags):
        if first is not None and (not flag or stamps[i] - stamps[i - 1] > max_gap_s):
            episodes.append((first, i - 1))
            first = None
        if flag and first is None:
            first = i
    if first is not None:
        episodes.append((first, len(flags) - 1))
    return episodes


def samples_per_span(stamp_s: np.ndarray, span_s: float) -> int:
    """How many consecutive samples cover span_s, each covering one sample period (the median stamp step); >= 1."""
    steps = np.diff(np.asarray(stamp_s, dtype=float))
    if not len(steps) or span_s <= 0.0:
        return 1
    return max(1, int(np.ceil(span_s / float(np.median(steps)) - 1e-6)))


def sustained_distance_max_m(stamp_s: np.ndarray, distances_m: np.ndarray, span_s: float, max_gap_s: float,
                             tolerance_m: float) -> float:
    """The largest distance outside that the point kept for at least span_s: over every span of consecutive samples
    (no stamp gap above max_gap_s) covering span_s, the smallest distance in it; the largest of those, 0 if no span
    stays outside. distances (n,) from distances_outside_polygons at the n stamps; inf (no polygon) is not outside."""
    distances = np.nan_to_num(np.asarray(distances_m, dtype=float), nan=0.0, posinf=0.0)
    k = samples_per_span(stamp_s, span_s)
    best = 0.0
    for first, last in violation_episodes(stamp_s, distances > tolerance_m, max_gap_s):
        if last - first + 1 >= k:
            best = max(best, float(np.lib.stride_tricks.sliding_window_view(distances[first:last + 1], k)
                                   .min(axis=1).max()))
    return best


def error_stats(errors_m: np.ndarray, small_error_m: float) -> ErrorStats:
    """Summary of non-negative errors (n,), n >= 1."""
    errors = np.asarray(errors_m, dtype=float)
    if errors.size == 0:
        raise ValueError("no error samples")
    return ErrorStats(
        samples=int(errors.size),
        mean_m=float(errors.mean()),
        p95_m=float(np.percentile(errors, 95)),
        max_m=float(errors.max()),
        share_below_small=float(np.mean(errors < small_error_m)),
    )


def tilt_rad(quaternions_xyzw: np.ndarray) -> np.ndarray:
    """Angle between the body z axis and world z for (n, 4) unit quaternions -> (n,)."""
    q = np.asarray(quaternions_xyzw, dtype=float).reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    cos_tilt = 1.0 - 2.0 * (q[:, 0] ** 2 + q[:, 1] ** 2)  # R[2, 2]
    return np.arccos(np.clip(cos_tilt, -1.0, 1.0))


def fall_mask(
    pelvis_height_m: np.ndarray, tilt: np.ndarray, non_foot_contacts: np.ndarray, criteria: JudgingCriteria
) -> np.ndarray:
    """Per sample (n,): fallen by height above the start ground, by tilt [rad] or by non-foot contacts."""
    return (
        (np.asarray(pelvis_height_m) < criteria.min_pelvis_height_m)
        | (np.asarray(tilt) > np.deg2rad(criteria.max_tilt_deg))
        | (np.asarray(non_foot_contacts) > criteria.max_non_foot_contacts)
    )


def detect_fall(
    pose_stamp_s: np.ndarray | None,
    pelvis_xyz_quat: np.ndarray | None,
    ground_z_m: float,
    contacts_stamp_s: np.ndarray | None,
    non_foot_contacts: np.ndarray | None,
    criteria: JudgingCriteria,
) -> FallResult:
    """First fall in a run from pelvis poses (n, 7) [x y z qx qy qz qw] and/or non-foot contact counts (m,).

    Either source may be None (topic not recorded); the other is then judged alone.
    """
    candidates: list[tuple[float, str]] = []
    if pose_stamp_s is not None and pelvis_xyz_quat is not None and len(pose_stamp_s):
        height = pelvis_xyz_quat[:, 2] - ground_z_m
        tilt = tilt_rad(pelvis_xyz_quat[:, 3:7])
        fallen = fall_mask(height, tilt, np.zeros(len(height)), criteria)
        if fallen.any():
            i = int(np.argmax(fallen))
            if height[i] < criteria.min_pelvis_height_m:
                why = f"pelvis {height[i]:.3f} m above the start ground (< {criteria.min_pelvis_height_m} m)"
            else:
                why = f"pelvis tilted {np.rad2deg(tilt[i]):.1f} deg (> {criteria.max_tilt_deg} deg)"
            candidates.append((float(pose_stamp_s[i]), why))
    if contacts_stamp_s is not None and non_foot_contacts is not None and len(contacts_stamp_s):
        touching = np.asarray(non_foot_contacts) > criteria.max_non_foot_contacts
        if touching.any():
            i = int(np.argmax(touching))
            candidates.append((float(contacts_stamp_s[i]), f"{int(non_foot_contacts[i])} non-foot ground contact(s)"))
    if not candidates:
        return FallResult(fell=False, time_s=None, reason="")
    time_s = min(t for t, _ in candidates)
    return FallResult(fell=True, time_s=time_s, reason="; ".join(why for t, why in sorted(candidates) if t == time_s))


def raised_vertex_counts(polygons: Sequence[np.ndarray], ground_z_m: float, raised_m: float) -> np.ndarray:
    """(n,) per support polygon (k_i, 3): how many of its vertices (feet) are at least raised_m above the ground."""
    return np.array([int(np.sum(vertices[:, 2] >= ground_z_m + raised_m)) for vertices in polygons], dtype=int)


def path_length_m(stamp_s: np.ndarray, xy: np.ndarray, sample_period_s: float) -> float:
    """Length of the xy path (n, 2) sampled every `sample_period_s` (plus the last sample)."""
    if len(stamp_s) < 2:
        return 0.0
    grid = np.arange(stamp_s[0], stamp_s[-1], sample_period_s)
    indices = np.unique(np.append(np.searchsorted(stamp_s, grid), len(stamp_s) - 1))
    return float(np.linalg.norm(np.diff(np.asarray(xy)[indices], axis=0), axis=1).sum())


def net_displacement_m(xy: np.ndarray) -> float:
    """Straight-line distance between the first and the last of (n, 2) positions."""
    return float(np.linalg.norm(np.asarray(xy)[-1] - np.asarray(xy)[0])) if len(xy) else 0.0


def match_nearest(reference_s: np.ndarray, other_s: np.ndarray, max_gap_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j): other_s[j] is the stamp nearest to reference_s[i], at most max_gap_s away.

    Both stamp arrays must be sorted. Returns two int arrays of equal length.
    """
    reference = np.asarray(reference_s, dtype=float)
    other = np.asarray(other_s, dtype=float)
    if not len(reference) or not len(other):
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    right = np.clip(np.searchsorted(other, reference), 0, len(other) - 1)
    left = np.clip(right - 1, 0, len(other) - 1)
    nearest = np.where(np.abs(other[left] - reference) <= np.abs(other[right] - reference), left, right)
    keep = np.abs(other[nearest] - reference) <= max_gap_s
    return np.flatnonzero(keep), nearest[keep]


def sample_and_hold(stamp_s: np.ndarray, values: np.ndarray, query_s: np.ndarray) -> np.ndarray:
    """values (n, ...) at query_s (m,): the latest sample at or before each query (the first one before it)."""
    index = np.clip(np.searchsorted(stamp_s, query_s, side="right") - 1, 0, len(stamp_s) - 1)
    return np.asarray(values)[index]


def robot_weight_n(payload_total_kg: np.ndarray, nominal_mass_kg: float) -> np.ndarray:
    """Weight of robot + payload [N] for payload totals (n,) [kg]."""
    return (nominal_mass_kg + np.asarray(payload_total_kg, dtype=float)) * GRAVITY_MPS2


def integrate_body_twist(
    stamp_s: np.ndarray, twist: np.ndarray, query_s: np.ndarray, start_yaw_rad: float
) -> tuple[np.ndarray, np.ndarray]:
    """Where a body commanded `twist` (n, 3) [vx, vy, yaw rate] (held from each stamp to the next) would be at
    `query_s` (m,), from the origin facing `start_yaw_rad`: displacement (m, 2) and yaw (m,). Before the first
    stamp the body stands."""
    stamps = np.asarray(stamp_s, dtype=float)
    queries = np.asarray(query_s, dtype=float)
    knots = [GaitFrame(0.0, 0.0, start_yaw_rad)]
    twist = np.asarray(twist, dtype=float).reshape(-1, 3)
    for k in range(len(stamps) - 1):
        vx, vy, wz = twist[k]
        knots.append(knots[-1].advanced(float(vx), float(vy), float(wz), float(stamps[k + 1] - stamps[k])))
    displacement = np.zeros((len(queries), 2))
    yaw = np.full(len(queries), start_yaw_rad)
    for i, t in enumerate(queries):
        k = int(np.searchsorted(stamps, t, side="right")) - 1
        if k < 0:
            continue
        vx, vy, wz = twist[k]
        frame = knots[k].advanced(float(vx), float(vy), float(wz), float(t - stamps[k]))
        displacement[i], yaw[i] = (frame.x_m, frame.y_m), frame.yaw_rad
    return displacement, yaw


def near_changes(change_s: np.ndarray, query_s: np.ndarray, window_s: float) -> np.ndarray:
    """(m,) bool: query stamps within window_s / 2 of one of the (sorted) change instants."""
    changes = np.asarray(change_s, dtype=float)
    queries = np.asarray(query_s, dtype=float)
    if not len(changes):
        return np.zeros(len(queries), dtype=bool)
    right = np.clip(np.searchsorted(changes, queries), 0, len(changes) - 1)
    left = np.clip(right - 1, 0, len(changes) - 1)
    nearest = np.minimum(np.abs(changes[right] - queries), np.abs(changes[left] - queries))
    return nearest <= 0.5 * window_s + 1e-9


def contact_changes(stamp_s: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """Instants (k,) at which any of the planned contact flags (n, 4) changed: the stamp of the first sample after."""
    flags = np.asarray(flags) > 0.5
    changed = np.any(flags[1:] != flags[:-1], axis=1)
    return np.asarray(stamp_s, dtype=float)[1:][changed]


@dataclass(frozen=True)
class Settling:
    """When an error (n,) sampled at t (n,) entered its tolerance for good, and how large it was from then on."""

    time_s: float | None  # from the segment start; None = never settled
    error_mean: float | None  # over the samples after settling
    error_max: float | None


def settling(t_s: np.ndarray, errors: np.ndarray, tolerance: float) -> Settling:
    """Settling of errors (n,) at times t_s (n,) relative to the segment start: the first sample after which every
    error stays within `tolerance` to the segment's end."""
    errors = np.asarray(errors, dtype=float)
    if errors.size == 0:
        return Settling(None, None, None)
    outside = np.flatnonzero(errors > tolerance)
    first = 0 if outside.size == 0 else int(outside[-1]) + 1
    if first >= errors.size:
        return Settling(None, None, None)
    after = errors[first:]
    return Settling(float(t_s[first]), float(after.mean()), float(after.max()))


def change_segments(stamp_s: np.ndarray, values: np.ndarray, end_s: float) -> list[tuple[float, float, np.ndarray]]:
    """(start, end, value) spans over which values (n, k) stay the same; the first starts at stamp_s[0]."""
    values = np.asarray(values, dtype=float).reshape(len(stamp_s), -1)
    if not len(stamp_s):
        return []
    changed = np.flatnonzero(np.any(np.abs(np.diff(values, axis=0)) > 1e-9, axis=1)) + 1
    starts = [0, *changed.tolist()]
    stops = [float(stamp_s[i]) for i in changed] + [float(end_s)]
    return [(float(stamp_s[i]), stop, values[i].copy()) for i, stop in zip(starts, stops)]
