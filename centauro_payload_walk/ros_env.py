"""Environment defaults every launcher, script and test applies before touching DDS (ROS-free)."""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.resources import share_dir

PROFILES_FILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"  # Fast DDS 2.14 reads this name (XMLParserCommon.cpp)
# udp: user data between processes over UDP on 127.0.0.1 (dds/udp_loopback.xml); shm: Fast DDS's default, shared
# memory, whose port lock a killed node can leave taken, freezing every writer into that port (docs/faults_history.md).
USER_DATA_TRANSPORT_ENV = "PAYLOAD_WALK_DDS_USER_DATA"
USER_DATA_TRANSPORTS = ("udp", "shm")


def udp_loopback_profile() -> Path:
    """The Fast DDS default profile that moves user data off shared memory (see the file's comment)."""
    return share_dir() / "dds" / "udp_loopback.xml"


def apply_local_dds_defaults(environ: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Keep DDS traffic on this machine unless the user chose otherwise; pick Fast DDS if nothing is set; user data
    over loopback UDP unless PAYLOAD_WALK_DDS_USER_DATA=shm or the user set a Fast DDS profile file of their own."""
    env = os.environ if environ is None else environ
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    transport = env.get(USER_DATA_TRANSPORT_ENV, "udp")
    if transport not in USER_DATA_TRANSPORTS:
        raise ConfigError(USER_DATA_TRANSPORT_ENV, f"{transport!r} is not one of {', '.join(USER_DATA_TRANSPORTS)}")
    ours = str(udp_loopback_profile())
    if transport == "udp":
        env.setdefault(PROFILES_FILE_ENV, ours)
    elif env.get(PROFILES_FILE_ENV) == ours:  # set by a launcher above this process; a user's own file stays
        del env[PROFILES_FILE_ENV]
    return env
