"""The one check every frozen dataclass crossing a module boundary uses for its arrays (ROS-free)."""

from __future__ import annotations

import math

import numpy as np

from centauro_payload_walk.errors import InputError


def finite_array(name: str, values: object, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """A read-only float copy of `values`; InputError if it has another shape or holds NaN/inf."""
    array = np.array(values, dtype=float)
    if shape is not None and array.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise InputError(f"{name} contains NaN or inf")
    array.setflags(write=False)
    return array


def quaternion_norm(values: np.ndarray) -> float:
    """The norm of a finite quaternion (4,); inf if an entry is beyond 2, which no unit quaternion has: its square
    could overflow (1e308 from a broken publisher: numpy's overflow warning, then inf anyway)."""
    if float(np.abs(values).max()) > 2.0:
        return math.inf
    return float(np.linalg.norm(values))
