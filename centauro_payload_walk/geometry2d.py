"""Planar geometry shared by the simulator's ground truth, the planner and the analysis (ROS-free)."""

from __future__ import annotations

import math

import numpy as np


def yaw_rad(quaternion_xyzw: np.ndarray) -> float:
    """Heading (rotation about world z, ZYX convention) of an orientation given as a quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in quaternion_xyzw)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def convex_hull_ccw(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (monotone chain) in the xy plane of (n, k >= 2) points; other columns (e.g. z)
    ride along. Collinear and xy-duplicate points are dropped. Returns (h, k)."""
    rows = np.asarray(points, dtype=float)
    if rows.size == 0:
        return np.zeros((0, rows.shape[-1] if rows.ndim == 2 else 2))
    order = np.lexsort((rows[:, 1], rows[:, 0]))
    sorted_rows = rows[order]
    if len(sorted_rows):
        distinct = np.ones(len(sorted_rows), dtype=bool)
        # = np.any(np.diff(xy) != 0.0, axis=1) for finite points (a - b == 0 exactly when a == b), less wrapping
        distinct[1:] = (sorted_rows[1:, :2] != sorted_rows[:-1, :2]).any(axis=1)
        sorted_rows = sorted_rows[distinct]
    if len(sorted_rows) <= 2:
        return sorted_rows

    xy = sorted_rows[:, :2].tolist()  # Python floats: the same IEEE products as numpy's scalars, at a tenth the cost

    def cross(o: int, a: int, b: int) -> float:
        (ox, oy), (ax, ay), (bx, by) = xy[o], xy[a], xy[b]
        return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)

    def chain(sequence: range) -> list[int]:
        hull: list[int] = []
        for p in sequence:
            while len(hull) >= 2 and cross(hull[-2], hull[-1], p) <= 0.0:
                hull.pop()
            hull.append(p)
        return hull

    n = len(sorted_rows)
    lower, upper = chain(range(n)), chain(range(n - 1, -1, -1))
    return sorted_rows[lower[:-1] + upper[:-1]]


def signed_distance_to_polygon(point_xy: np.ndarray, polygon_ccw: np.ndarray) -> float:
    """Distance [m] from a point to a convex CCW polygon: negative inside, positive outside.

    Degenerate polygons (a segment or a point: two or one foot in contact) have no inside; the distance is then
    the (positive) distance to the segment or point.
    """
    p = np.asarray(point_xy, dtype=float)[:2]
    poly = np.asarray(polygon_ccw, dtype=float).reshape(-1, 2)
    if len(poly) == 0:
        return float("inf")
    if len(poly) == 1:
        return float(np.linalg.norm(p - poly[0]))
    edge_distances = []
    inside = len(poly) >= 3
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        edge = b - a
        length_sq = float(edge @ edge)
        t = 0.0 if length_sq == 0.0 else float(np.clip((p - a) @ edge / length_sq, 0.0, 1.0))
        edge_distances.append(float(np.linalg.norm(p - (a + t * edge))))
        if edge[0] * (p[1] - a[1]) - edge[1] * (p[0] - a[0]) < 0.0:
            inside = False
    nearest = min(edge_distances)
    return -nearest if inside else nearest


def closest_point_in_polygon(point_xy: np.ndarray, polygon_ccw: np.ndarray) -> np.ndarray:
    """The point (2,) of a convex CCW polygon (its inside and edges; >= 1 vertex) nearest to `point_xy`."""
    p = np.asarray(point_xy, dtype=float)[:2]
    poly = np.asarray(polygon_ccw, dtype=float).reshape(-1, 2)
    if signed_distance_to_polygon(p, poly) <= 0.0:
        return p.copy()
    best = poly[0]
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        edge = b - a
        length_sq = float(edge @ edge)
        t = 0.0 if length_sq == 0.0 else float(np.clip((p - a) @ edge / length_sq, 0.0, 1.0))
        candidate = a + t * edge
        if np.linalg.norm(p - candidate) < np.linalg.norm(p - best):
            best = candidate
    return np.asarray(best, dtype=float)


def planar_registration(source_xy: np.ndarray, target_xy: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """The rigid planar motion that best maps the points source_xy (n, 2) onto target_xy (n, 2), n >= 2, in the
    least-squares sense: p -> R(yaw) (p - source_centroid) + target_centroid. Returns (yaw [rad], source_centroid (2,),
    target_centroid (2,))."""
    source = np.asarray(source_xy, dtype=float).reshape(-1, 2)
    target = np.asarray(target_xy, dtype=float).reshape(-1, 2)
    if len(source) != len(target) or len(source) < 2:
        raise ValueError(f"need two or more point pairs, got {len(source)} and {len(target)} points")
    # np.mean's own sum and division, without its wrapper (called every control tick)
    source_centroid, target_centroid = np.add.reduce(source) / len(source), np.add.reduce(target) / len(target)
    a, b = source - source_centroid, target - target_centroid
    yaw = math.atan2(float((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()), float((a * b).sum()))
    return yaw, source_centroid, target_centroid


def near_median(points_xy: np.ndarray, tolerance_m: float) -> np.ndarray:
    """(n,) bool: the points (n, 2) within `tolerance_m` of their (per-axis) median. With at most one outlier among
    three or more points the median is that of the others, so the outlier is the one left out."""
    points = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    if not len(points):
        return np.zeros(0, dtype=bool)
    return np.asarray(np.linalg.norm(points - np.median(points, axis=0), axis=1) <= tolerance_m)
