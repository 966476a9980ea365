"""Message definitions as rosbag2 embeds them (.msg text with its dependencies) and their RIHS01 type hashes.

Standard interfaces come from rosbags' ROS 2 Jazzy typestore; other types are parsed from the `.msg` files of
the installed interface packages (`<prefix>/share/<pkg>/msg/<Type>.msg`, as rosbag2's local definition source does).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

_MAX_DEPENDENCY_ROUNDS = 50  # a type nests at most this deep; guards against a cycle in broken .msg files


@dataclass(frozen=True)
class MessageDefinition:
    type: str
    encoding: str  # MCAP schema encoding: "ros2msg", or "" with empty text when unknown (as rosbag2 writes it)
    text: str
    rihs01: str  # "" when the type is unknown

    @property
    def known(self) -> bool:
        return bool(self.encoding)


def default_search_dirs() -> list[Path]:
    """`share/` of every ament prefix, then of this Python environment."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [prefix / "share" for prefix in [*prefixes, Path(sys.prefix)]]


class MessageDefinitions:
    """Looks up (and caches) definitions; one instance per writer or reader (the typestore is mutable)."""

    def __init__(self, search_dirs: Sequence[Path] | None = None) -> None:
        self.typestore: Typestore = get_typestore(Stores.ROS2_JAZZY)
        self._search_dirs = list(search_dirs) if search_dirs is not None else default_search_dirs()
        self._cache: dict[str, MessageDefinition] = {}

    def lookup(self, type_name: str) -> MessageDefinition:
        if type_name not in self._cache:
            self._cache[type_name] = self._build(type_name)
        return self._cache[type_name]

    def _build(self, type_name: str) -> MessageDefinition:
        if not self._ensure_registered(type_name):
            return MessageDefinition(type=type_name, encoding="", text="", rihs01="")
        text, _ = self.typestore.generate_msgdef(type_name, ros_version=2)
        return MessageDefinition(
            type=type_name, encoding="ros2msg", text=text, rihs01=self.typestore.hash_rihs01(type_name)
        )

    def _ensure_registered(self, type_name: str) -> bool:
        """Registers `type_name` and its missing dependencies from .msg files; False if any is not found."""
        missing = [type_name]
        for _ in range(_MAX_DEPENDENCY_ROUNDS):
            missing = [name for name in missing if name not in self.typestore.fielddefs]
            if not missing:
                return True
            found = {}
            for name in missing:
                text = self._msg_file_text(name)
                if text is None:
                    return False
                found.update(get_types_from_msg(text, name))
            self.typestore.register(found)
            missing = [dep for fields in found.values() for dep in _referenced_types(fields)]
        return False

    def _msg_file_text(self, type_name: str) -> str | None:
        parts = type_name.split("/")
        if len(parts) != 3:
            return None
        package, kind, name = parts
        for share in self._search_dirs:
            path = share / package / kind / f"{name}.msg"
            if path.is_file():
                return path.read_text(encoding="utf-8")
        return None


def _referenced_types(fielddefs: tuple[Any, Any]) -> list[str]:
    """Names of the message types that rosbags' parsed field definitions (consts, fields) refer to."""
    _, fields = fielddefs
    return [name for _, (kind, detail) in fields for name in _names_in(kind, detail)]


def _names_in(kind: Nodetype, detail: Any) -> list[str]:
    if kind == Nodetype.NAME:
        return [str(detail)]
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        (element_kind, element_detail), _ = detail
        return _names_in(element_kind, element_detail)
    return []
