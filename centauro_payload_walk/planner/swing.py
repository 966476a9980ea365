"""Swing-foot trajectories: fifth-order polynomials through lift-off, apex and touchdown (ROS-free).

Every segment is the rest-to-rest quintic p(t) = p0 + (p1 - p0) s(tau), s = 10 tau^3 - 15 tau^4 + 6 tau^5, which has
zero velocity and acceleration at both ends. x, y: one segment from lift-off to touchdown. z: lift-off -> apex over
the first half, apex -> touchdown over the second half (the apex is a rest point of z, so z is C2 there too).

The apex is `clearance` above the higher end point, raised further when the wheel (radius r, contact point at its
bottom) would otherwise touch the known terrain: along the path the contact point must stay `margin` above the
lowest height at which the wheel circle clears the terrain profile under it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.errors import InputError
from centauro_payload_walk.planner.quintic import quintic_blend
from centauro_payload_walk.terrain import Terrain

_TERRAIN_SAMPLES = 31  # points across the wheel's width when testing clearance
_PATH_SAMPLES = 60  # points along a swing when sizing the apex
_MAX_EXTRA_APEX_M = 0.3  # apex raise limit: beyond this the footstep, not the apex, is wrong


@dataclass(frozen=True)
class SwingTrajectory:
    """One swing of one leg between `liftoff_s` and `touchdown_s` (world frame, contact point)."""

    leg: str
    liftoff_s: float
    touchdown_s: float
    start_m: np.ndarray = field(repr=False)  # (3,) contact point at lift-off
    end_m: np.ndarray = field(repr=False)  # (3,) contact point at touchdown
    apex_z_m: float

    def __post_init__(self) -> None:
        if not self.touchdown_s > self.liftoff_s:
            raise InputError(f"swing of {self.leg}: touchdown {self.touchdown_s} not after lift-off {self.liftoff_s}")
        for name in ("start_m", "end_m"):
            array = np.array(getattr(self, name), dtype=float)
            if array.shape != (3,) or not np.all(np.isfinite(array)):
                raise InputError(f"swing of {self.leg}: {name} must be 3 finite numbers")
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if self.apex_z_m < max(self.start_m[2], self.end_m[2]):
            raise InputError(f"swing of {self.leg}: apex {self.apex_z_m} below an end point")

    @property
    def duration_s(self) -> float:
        return self.touchdown_s - self.liftoff_s

    def state(self, time_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (3,), velocity (3,), acceleration (3,) at `time_s` (held at the end points outside the swing)."""
        duration = self.duration_s
        tau = (time_s - self.liftoff_s) / duration
        s, ds, dds = quintic_blend(tau)
        delta = self.end_m - self.start_m
        position = self.start_m + s * delta
        velocity = ds / duration * delta
        acceleration = dds / duration**2 * delta
        half = 0.5 * duration
        if tau < 0.5:
            z0, z1, sz, dsz, ddsz = self.start_m[2], self.apex_z_m, *quintic_blend(tau * 2.0)
        else:
            z0, z1, sz, dsz, ddsz = self.apex_z_m, self.end_m[2], *quintic_blend(tau * 2.0 - 1.0)
        position[2] = z0 + sz * (z1 - z0)
        velocity[2] = dsz / half * (z1 - z0)
        acceleration[2] = ddsz / half**2 * (z1 - z0)
        return position, velocity, acceleration

    def position(self, time_s: float) -> np.ndarray:
        return self.state(time_s)[0]

    def ground_height(self, time_s: float) -> tuple[float, float, float]:
        """Support height the leg moves between (lift-off z -> touchdown z, same quintic): value, rate, accel."""
        duration = self.duration_s
        s, ds, dds = quintic_blend((time_s - self.liftoff_s) / duration)
        dz = float(self.end_m[2] - self.start_m[2])
        return float(self.start_m[2]) + s * dz, ds / duration * dz, dds / duration**2 * dz


def plan_swing(
    leg: str,
    liftoff_s: float,
    touchdown_s: float,
    start_m: np.ndarray,
    end_m: np.ndarray,
    clearance_m: float,
    terrain: Terrain,
    wheel_radius_m: float,
    margin_m: float = 0.03,
) -> SwingTrajectory:
    """A swing whose apex is `clearance_m` above the higher end, raised until the wheel clears `terrain`.

    An end point below the terrain under it (a foothold from the estimated pelvis, whose height is off by a few mm
    to cm) lowers the terrain of its half by as much: the ground it stands on is no obstacle. Before, any such end
    point raised the apex by the whole _MAX_EXTRA_APEX_M (a restarted planner's footholds 2 cm under the ground:
    every swing 0.39 m high, graph, 2026-12-17)."""
    start, end = np.asarray(start_m, dtype=float), np.asarray(end_m, dtype=float)
    apex = max(start[2], end[2]) + clearance_m
    nominal = SwingTrajectory(leg, liftoff_s, touchdown_s, start, end, apex)
    required = apex
    sunk = [min(0.0, float(point[2]) - wheel_floor_height(terrain, float(point[0]), float(point[1]), wheel_radius_m))
            for point in (start, end)]
    for tau in np.linspace(0.0, 1.0, _PATH_SAMPLES + 1)[1:-1]:
        xy = nominal.position(liftoff_s + tau * nominal.duration_s)[:2]
        floor = wheel_floor_height(terrain, float(xy[0]), float(xy[1]), wheel_radius_m)
        # z = z_end + (apex - z_end) * sigma on each half, z_end = that half's end on the ground
        z_end, sigma = (start[2], quintic_blend(2.0 * tau)[0]) if tau < 0.5 else (end[2], 1.0 - quintic_blend(
            2.0 * tau - 1.0)[0])
        floor += sunk[0] if tau < 0.5 else sunk[1]
        if floor > z_end + 1e-6 and sigma > 1e-3:  # terrain above the end point: pass it with the margin
            required = max(required, z_end + (floor + margin_m - z_end) / sigma)
    apex = min(required, max(start[2], end[2]) + clearance_m + _MAX_EXTRA_APEX_M)
    return SwingTrajectory(leg, liftoff_s, touchdown_s, start, end, apex)


def wheel_floor_height(terrain: Terrain, x_m: float, y_m: float, wheel_radius_m: float) -> float:
    """Lowest contact-point height at (x, y) for which a wheel of this radius (in the x-z plane) clears the terrain."""
    r = wheel_radius_m
    lowest = -math.inf
    for u in np.linspace(-r, r, _TERRAIN_SAMPLES):
        height = terrain.height_at(x_m + float(u), y_m)
        # the wheel's bottom arc at horizontal offset u is r - sqrt(r^2 - u^2) above its contact point
        lowest = max(lowest, height - (r - math.sqrt(max(r * r - float(u) ** 2, 0.0))))
    return lowest
