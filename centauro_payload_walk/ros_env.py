"""Environment defaults every launcher, script and test applies before touching DDS (ROS-free)."""

from __future__ import annotations

import os
from collections.abc import MutableMapping


def apply_local_dds_defaults(environ: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Keep DDS traffic on this machine unless the user chose otherwise; pick Fast DDS if nothing is set."""
    env = os.environ if environ is None else environ
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return env
