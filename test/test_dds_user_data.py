"""User data between two processes with the launchers' DDS environment (ros_env.apply_local_dds_defaults): over
loopback UDP by default, no process maps another's Fast DDS shared-memory port (a killed node could leave its lock
taken: docs/faults_history.md); PAYLOAD_WALK_DDS_USER_DATA=shm, the control, maps them. Real rclpy processes,
this domain."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

from centauro_payload_walk.ros_env import PROFILES_FILE_ENV, USER_DATA_TRANSPORT_ENV, apply_local_dds_defaults

# A publisher (until SIGINT) or a subscriber (until 20 messages or 60 s); each prints what it received and every
# Fast DDS shared-memory port (/dev/shm/fastrtps_port<N>) it mapped while it ran, its own listening ones included.
# The union over the run, sampled every 50 ms: the publisher unmaps the subscriber's port when the subscriber
# leaves, which it has before the publisher prints.
CHILD = r"""
import json, sys, time
import rclpy
from std_msgs.msg import String

mapped = set()

def sample_ports():
    mapped.update(line.split()[-1] for line in open("/proc/self/maps") if "/dev/shm/fastrtps_port" in line)

role, topic = sys.argv[1], sys.argv[2]
rclpy.init()
node = rclpy.create_node(f"user_data_{role}")
received = []
if role == "pub":
    publisher = node.create_publisher(String, topic, 10)
    node.create_timer(0.01, lambda: publisher.publish(String(data="x" * 2000)))
else:
    node.create_subscription(String, topic, lambda message: received.append(len(message.data)), 10)
node.create_timer(0.05, sample_ports)
end = time.monotonic() + 60.0
try:
    while time.monotonic() < end and (role == "pub" or len(received) < 20):
        rclpy.spin_once(node, timeout_sec=0.05)
except KeyboardInterrupt:
    pass
sample_ports()
print(json.dumps({"received": len(received), "ports": sorted(mapped)}), flush=True)
"""


def _exchange(transport: str) -> tuple[dict, dict]:
    env = dict(os.environ)
    env.pop(PROFILES_FILE_ENV, None)  # as a user's shell: the launchers' default decides
    env = dict(apply_local_dds_defaults({**env, USER_DATA_TRANSPORT_ENV: transport}))
    topic = f"/user_data_{transport}_{os.getpid()}"
    publisher = subprocess.Popen([sys.executable, "-c", CHILD, "pub", topic], env=env, stdout=subprocess.PIPE,
                                 text=True)
    try:
        subscriber = subprocess.run([sys.executable, "-c", CHILD, "sub", topic], env=env, stdout=subprocess.PIPE,
                                    text=True, timeout=120, check=True)
    finally:
        publisher.send_signal(signal.SIGINT)
        published = publisher.communicate(timeout=60)[0]
    return json.loads(published), json.loads(subscriber.stdout)


def test_user_data_goes_over_loopback_udp_and_maps_no_shared_memory_port() -> None:
    published, received = _exchange("udp")
    assert received["received"] == 20, received
    assert published["ports"] == [] and received["ports"] == [], (published, received)


def test_the_shared_memory_control_maps_the_ports() -> None:
    """Fast DDS's default, as before: the subscriber listens on its own port, the publisher maps it to write."""
    published, received = _exchange("shm")
    assert received["received"] == 20, received
    assert received["ports"], received
    assert set(received["ports"]) <= set(published["ports"]), (published, received)
