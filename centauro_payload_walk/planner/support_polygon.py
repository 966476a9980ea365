"""Convex hull of contact points in the horizontal plane (the support polygon), counter-clockwise."""

from __future__ import annotations

import numpy as np


def convex_hull(points_m: np.ndarray) -> np.ndarray:
    """Vertices (K, 3) of the xy convex hull of `points_m` (M, 3), counter-clockwise (Andrew's monotone chain)."""
    points = np.asarray(points_m, dtype=float)
    if len(points) < 3:
        return points.copy()
    order = np.lexsort((points[:, 1], points[:, 0]))
    sorted_points = points[order]

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    def chain(sequence: np.ndarray) -> list[np.ndarray]:
        hull: list[np.ndarray] = []
        for p in sequence:
            while len(hull) >= 2 and cross(hull[-2], hull[-1], p) <= 0.0:
                hull.pop()
            hull.append(p)
        return hull

    lower, upper = chain(sorted_points), chain(sorted_points[::-1])
    return np.array(lower[:-1] + upper[:-1])


def contains(vertices_m: np.ndarray, point_xy_m: np.ndarray, tolerance_m: float = 0.0) -> bool:
    """Is the point inside (or within `tolerance_m` outside) the counter-clockwise convex polygon?"""
    v = np.asarray(vertices_m, dtype=float)[:, :2]
    p = np.asarray(point_xy_m, dtype=float)[:2]
    edges = np.roll(v, -1, axis=0) - v
    lengths = np.linalg.norm(edges, axis=1)
    signed = (edges[:, 0] * (p[1] - v[:, 1]) - edges[:, 1] * (p[0] - v[:, 0])) / lengths  # > 0 inside
    return bool(np.all(signed >= -tolerance_m))
