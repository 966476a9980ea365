"""Where the package's data files (config/, msg_defs/, launch/) live, for every way of installing it.

Order: the source tree when running from a checkout (or an editable install), then the ament index (colcon
install), then `<prefix>/share/centauro_payload_walk` (a plain pip install puts setup.py's data_files there).
"""

from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path
from typing import Any

from centauro_payload_walk.parameter_files import read_parameter_file, resolve

PACKAGE_NAME = "centauro_payload_walk"
_SOURCE_ROOT = Path(__file__).resolve().parent.parent


@lru_cache(maxsize=1)
def share_dir() -> Path:
    """The directory holding config/, msg_defs/ and launch/."""
    candidates: list[Path] = [_SOURCE_ROOT]
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )

        try:
            candidates.append(Path(get_package_share_directory(PACKAGE_NAME)))
        except (PackageNotFoundError, ValueError, OSError):  # OSError: no AMENT_PREFIX_PATH (pip install)
            pass
    except ImportError:
        pass
    candidates.append(Path(sys.prefix) / "share" / PACKAGE_NAME)
    for candidate in candidates:
        if (candidate / "msg_defs" / "topics.yaml").is_file():
            return candidate
    raise FileNotFoundError(
        f"cannot find {PACKAGE_NAME}'s data files (msg_defs/topics.yaml); looked in "
        + ", ".join(str(c) for c in candidates)
    )


def config_file(node_name: str) -> Path:
    """`config/<node_name>.yaml`, the ROS 2 parameter file holding the node's defaults."""
    path = share_dir() / "config" / f"{node_name}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"no parameter file for node '{node_name}': {path}")
    return path


def parameter_defaults(node_name: str) -> dict[str, Any]:
    """`ros__parameters` of config/shared.yaml ('/**') overlaid by those of config/<node_name>.yaml, typed as rcl
    types them (parameter_files), so a node declares each default with the type rcl gives the same file.

    The one source of parameter defaults: nodes declare them, the headless runner builds its configs from them.
    """
    return resolve("/" + node_name, (read_parameter_file(config_file("shared")),
                                     read_parameter_file(config_file(node_name))))
