"""What the planner hands out every 10 ms: the reference, the last plan and the last solve's statistics."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from centauro_payload_walk.contract import FOOT_KEYS as LEG_KEYS  # = robot_model.LEG_KEYS, without pinocchio
from centauro_payload_walk.controller.reference import ControllerReference
from centauro_payload_walk.errors import InputError
from centauro_payload_walk.validation import finite_array


@dataclass(frozen=True)
class Foothold:
    """A planned touchdown: `leg` lands at `position_m` (3,) at `touchdown_s` (already in stance if in the past)."""

    leg: str
    touchdown_s: float
    position_m: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class PlanPreview:
    """The last successful MPC solution: row k is time `times_s[k]` (sim time)."""

    solve_stamp_s: float
    times_s: np.ndarray = field(repr=False)  # (N,)
    com_xy_m: np.ndarray = field(repr=False)  # (N, 2) nominal CoM
    zmp_xy_m: np.ndarray = field(repr=False)  # (N, 2) planned ZMP (with c_e in reactive mode)
    com_height_m: float  # z of the CoM reference at the solve (for drawing the path)
    footholds: tuple[Foothold, ...]  # current stance points and planned touchdowns within the horizon
    vertex_weights: np.ndarray = field(repr=False)  # (N, 4) eq. (5) w_ki s_ki per foot (LEG_KEYS): 0 in swing

    def __post_init__(self) -> None:
        n = np.asarray(self.times_s).shape[0]
        object.__setattr__(self, "times_s", finite_array("times_s", self.times_s, (n,)))
        object.__setattr__(self, "vertex_weights", finite_array("vertex_weights", self.vertex_weights, (n, 4)))
        object.__setattr__(self, "com_xy_m", finite_array("com_xy_m", self.com_xy_m, (n, 2)))
        object.__setattr__(self, "zmp_xy_m", finite_array("zmp_xy_m", self.zmp_xy_m, (n, 2)))


@dataclass(frozen=True)
class SolveStats:
    """One MPC solve (or skipped solve) for /diagnostics."""

    stamp_s: float
    solved: bool
    status: str  # proxsuite's status name, or why the solve was skipped ("nan_input", "invalid_problem")
    iterations: int
    solve_time_s: float  # wall time of the QP update + solve
    total_time_s: float  # wall time of the whole replanning (schedule, footholds, QP build, solve)
    warm_start_used: bool
    failures_total: int  # solves that kept the previous plan since construction


@dataclass(frozen=True)
class PlannerReference:
    """The reference for `stamp_s` (sim time), world frame; legs keyed by robot_model.LEG_KEYS.

    `com_*` is the nominal-model (payload-free) CoM. The pelvis position is com + d with d from the nominal
    kinematics (its z = CoM height + d_z); its orientation is level with the walking yaw.
    """

    stamp_s: float
    com_position_m: np.ndarray = field(repr=False)  # (3,)
    com_velocity_mps: np.ndarray = field(repr=False)  # (3,)
    com_acceleration_mps2: np.ndarray = field(repr=False)  # (3,)
    pelvis_position_m: np.ndarray = field(repr=False)  # (3,)
    pelvis_orientation_xyzw: np.ndarray = field(repr=False)  # (4,) world_R_pelvis
    pelvis_angular_velocity_radps: np.ndarray = field(repr=False)  # (3,) world frame
    foot_position_m: dict[str, np.ndarray] = field(repr=False)  # {leg: (3,)} contact point
    foot_velocity_mps: dict[str, np.ndarray] = field(repr=False)  # {leg: (3,)}
    foot_acceleration_mps2: dict[str, np.ndarray] = field(repr=False)  # {leg: (3,)}
    in_contact: dict[str, bool] = field(repr=False)
    support_polygon_m: np.ndarray = field(repr=False)  # (K, 3) stance feet, counter-clockwise hull
    plan: PlanPreview | None = field(repr=False)

    def __post_init__(self) -> None:
        if not np.isfinite(self.stamp_s):
            raise InputError("stamp_s is NaN or inf")
        for name in ("com_position_m", "com_velocity_mps", "com_acceleration_mps2", "pelvis_position_m",
                     "pelvis_angular_velocity_radps"):
            object.__setattr__(self, name, finite_array(name, getattr(self, name), (3,)))
        object.__setattr__(
            self, "pelvis_orientation_xyzw", finite_array("pelvis_orientation_xyzw", self.pelvis_orientation_xyzw, (4,))
        )
        for name in ("foot_position_m", "foot_velocity_mps", "foot_acceleration_mps2"):
            mapping = getattr(self, name)
            if set(mapping) != set(LEG_KEYS):
                raise InputError(f"{name} must have exactly the legs {LEG_KEYS}, got {sorted(mapping)}")
            vectors = {leg: finite_array(f"{name}[{leg}]", mapping[leg], (3,)) for leg in LEG_KEYS}
            object.__setattr__(self, name, vectors)
        if set(self.in_contact) != set(LEG_KEYS):
            raise InputError(f"in_contact must have exactly the legs {LEG_KEYS}")
        polygon = np.asarray(self.support_polygon_m)
        object.__setattr__(self, "support_polygon_m", finite_array("support_polygon_m", polygon, (polygon.shape[0], 3)))

    def controller_reference(self) -> ControllerReference:
        """What the whole-body controller tracks; the node sends the same fields by message (to_msg/from_msg)."""
        return ControllerReference(
            stamp_s=self.stamp_s,
            com_position_m=self.com_position_m,
            com_velocity_mps=self.com_velocity_mps,
            pelvis_orientation_xyzw=self.pelvis_orientation_xyzw,
            pelvis_angular_velocity_radps=self.pelvis_angular_velocity_radps,
            foot_position_m=self.foot_position_m,
            foot_velocity_mps=self.foot_velocity_mps,
            in_contact=self.in_contact,
        )
