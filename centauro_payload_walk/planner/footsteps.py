"""Where the feet touch down: nominal offsets around the commanded body pose at mid-stance (ROS-free).

The footholds are placed around a `GaitFrame`, a planar pose that starts at the initial pelvis pose and moves only
with the velocity command (never with the planned or measured CoM: tying footholds to a CoM that is itself pulled
towards the footholds would let both drift, e.g. backwards under a payload offset).

Touchdown of a leg landing at t_td: its nominal offset (pelvis frame, rotated by the frame's yaw) around the frame
predicted at the middle of that foot's coming stance, t_td + (3 t_s + 4 t_c) / 2. While the body moves at the
commanded speed, the foot then passes under its nominal position at mid-stance, so each leg's stroke is symmetric
about its nominal offset (the legs are stretched as little and as evenly as the speed allows, which is also what
the gamma term asks of the CoM). Height: the terrain under the touchdown point; on a step the point is moved out of
a band around the edge so the wheel neither lands on the edge nor rubs the riser, to the side that does not stretch
the leg further (see on_terrain).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from centauro_payload_walk.planner.config import PlannerConfig
from centauro_payload_walk.terrain import Terrain

EDGE_RISER_CLEARANCE_M = 0.04  # wheel front to the riser when the foot stays below the step
EDGE_SETBACK_M = 0.06  # contact point beyond the edge when the foot is on the step


@dataclass(frozen=True)
class GaitFrame:
    """Planar pose (x, y, yaw) in world."""

    x_m: float
    y_m: float
    yaw_rad: float

    def advanced(self, vx_mps: float, vy_mps: float, yaw_rate_radps: float, duration_s: float) -> GaitFrame:
        """Exact integration of a constant body-frame twist over `duration_s`."""
        yaw0 = self.yaw_rad
        yaw1 = yaw0 + yaw_rate_radps * duration_s
        if abs(yaw_rate_radps * duration_s) < 1e-9:
            c, s = math.cos(yaw0), math.sin(yaw0)
            dx = (c * vx_mps - s * vy_mps) * duration_s
            dy = (s * vx_mps + c * vy_mps) * duration_s
        else:
            dsin = (math.sin(yaw1) - math.sin(yaw0)) / yaw_rate_radps
            dcos = (math.cos(yaw1) - math.cos(yaw0)) / yaw_rate_radps
            dx = dsin * vx_mps + dcos * vy_mps
            dy = -dcos * vx_mps + dsin * vy_mps
        return GaitFrame(self.x_m + dx, self.y_m + dy, yaw1)

    def point(self, offset_xy_m: tuple[float, float]) -> np.ndarray:
        """A frame-fixed planar offset in world (2,)."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        ox, oy = offset_xy_m
        return np.array([self.x_m + c * ox - s * oy, self.y_m + s * ox + c * oy])


def touchdown_point(
    frame_at_mid_stance: GaitFrame,
    leg: str,
    config: PlannerConfig,
    terrain: Terrain,
    wheel_radius_m: float,
    frame_at_touchdown: GaitFrame | None = None,
) -> np.ndarray:
    """Contact point (3,) for `leg` given the frame predicted at the middle of its coming stance (see on_terrain)."""
    xy = frame_at_mid_stance.point(config.nominal_foot_xy_m(leg))
    return on_terrain(xy, leg, config, terrain, wheel_radius_m, frame_at_touchdown or frame_at_mid_stance)


def on_terrain(
    xy_m: np.ndarray,
    leg: str,
    config: PlannerConfig,
    terrain: Terrain,
    wheel_radius_m: float,
    frame_at_touchdown: GaitFrame,
) -> np.ndarray:
    """The contact point (3,) at `xy_m` (2,), out of the band around a step edge, at the terrain's height.

    A point in the band goes to the side nearer the leg's nominal point around `frame_at_touchdown`: walking, a foot
    touches down ahead of that point, at the far end of its reach, so dodging the edge further out would land the real
    wheel on the edge.
    """
    x, y = float(xy_m[0]), float(xy_m[1])
    if terrain.step_enabled:
        below = terrain.step_x_m - wheel_radius_m - EDGE_RISER_CLEARANCE_M
        above = terrain.step_x_m + EDGE_SETBACK_M
        if below < x < above:
            body_x = float(frame_at_touchdown.point(config.nominal_foot_xy_m(leg))[0])
            x = below if abs(body_x - below) < abs(above - body_x) else above
    return np.array([x, y, terrain.height_at(x, y)])
