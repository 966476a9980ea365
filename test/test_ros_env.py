"""The DDS environment every launcher applies (ros_env.apply_local_dds_defaults), ROS-free."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import pytest

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.ros_env import (
    PROFILES_FILE_ENV,
    USER_DATA_TRANSPORT_ENV,
    apply_local_dds_defaults,
    udp_loopback_profile,
)

NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_an_empty_environment_gets_localhost_fast_dds_and_the_udp_profile() -> None:
    env = apply_local_dds_defaults({})
    assert env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
                   PROFILES_FILE_ENV: str(udp_loopback_profile())}


def test_a_users_own_values_are_kept() -> None:
    mine = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp",
            PROFILES_FILE_ENV: "/home/me/fastdds.xml"}
    assert apply_local_dds_defaults(dict(mine)) == mine
    assert apply_local_dds_defaults({**mine, USER_DATA_TRANSPORT_ENV: "shm"})[PROFILES_FILE_ENV] == mine[
        PROFILES_FILE_ENV]


def test_shared_memory_on_request_also_below_a_launcher_that_set_the_profile() -> None:
    assert PROFILES_FILE_ENV not in apply_local_dds_defaults({USER_DATA_TRANSPORT_ENV: "shm"})
    launched = apply_local_dds_defaults({})  # what a launcher passed down
    assert PROFILES_FILE_ENV not in apply_local_dds_defaults({**launched, USER_DATA_TRANSPORT_ENV: "shm"})
    assert apply_local_dds_defaults(dict(launched)) == launched  # applied twice (launcher, then node): the same


def test_an_unknown_transport_is_refused() -> None:
    with pytest.raises(ConfigError, match=USER_DATA_TRANSPORT_ENV):
        apply_local_dds_defaults({USER_DATA_TRANSPORT_ENV: "tcp"})


def test_the_profile_is_the_default_participant_with_udp_loopback_listening_locators_only() -> None:
    root = ElementTree.parse(udp_loopback_profile()).getroot()
    participants = root.findall("p:participant", NS)
    assert len(participants) == 1 and participants[0].get("is_default_profile") == "true"
    locators = participants[0].findall("p:rtps/p:defaultUnicastLocatorList/p:locator/*", NS)
    assert [(locator.tag.split("}")[1], locator.findtext("p:address", namespaces=NS)) for locator in locators] == [
        ("udpv4", "127.0.0.1")]
