"""The package's exceptions. Each carries the data needed to debug the failure."""

from __future__ import annotations

from typing import Any


class PayloadWalkError(Exception):
    """Base class of every error raised by this package."""


class ConfigError(PayloadWalkError, ValueError):
    """A configuration value is out of range or inconsistent; `field` names the culprit."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


class ModelError(PayloadWalkError):
    """The robot model or the simulation model could not be built or queried."""


class ContractError(PayloadWalkError, KeyError):
    """A topic or service key is not in msg_defs/topics.yaml."""


class SolverError(PayloadWalkError):
    """A QP failed; `problem` holds the matrices/vectors of the failed QP for offline reproduction."""

    def __init__(self, message: str, status: str, problem: dict[str, Any] | None = None) -> None:
        super().__init__(f"{message} (status: {status})")
        self.status = status
        self.problem = problem or {}


class InputError(PayloadWalkError, ValueError):
    """An input sample (message contents) is malformed: wrong length, unknown name, NaN/inf."""


class BagError(PayloadWalkError):
    """A bag cannot be written or read (missing, empty, not MCAP, corrupt before its first message); `path` names it."""

    def __init__(self, path: object, reason: str) -> None:
        super().__init__(f"{path}: {reason}")
        self.path = path
        self.reason = reason


class RenderError(PayloadWalkError):
    """A replay cannot be rendered: no offscreen OpenGL, no video encoder, or an unwritable output."""
