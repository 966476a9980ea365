"""The one check every frozen dataclass crossing a module boundary uses for its arrays (ROS-free)."""

from __future__ import annotations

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
