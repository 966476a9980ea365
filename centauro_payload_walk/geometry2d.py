"""Planar geometry shared by the simulator's ground truth, the planner and the analysis (ROS-free)."""

from __future__ import annotations

import numpy as np


def convex_hull_ccw(points_xy: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (monotone chain) of (n, 2) points; collinear points dropped. Returns (k, 2)."""
    points = np.unique(np.asarray(points_xy, dtype=float).reshape(-1, 2), axis=0)
    if len(points) <= 2:
        return points

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[np.ndarray] = []
    for p in points:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in points[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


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
