"""What one DDS delivery costs: a publisher process and a subscriber process, CPU per message on each side.

    .venv/bin/python bench/bench_delivery.py [--seconds 5] [--rate 4000] [--rounds 2]
        [--cases reliable best-effort spin-once]

A JointState-sized message (39 joints, 1.7 kB of CDR) is published as raw bytes at about `--rate` per second for
`--seconds` to one raw subscription in another process, spun by rclpy's EventsExecutor as ros/node_main.py spins
it (slices of `spin_until_future_complete`). Per case: the CPU of each whole process (all threads, os.times) per
message, the subscriber's main thread alone, and how many messages arrived. Cases: `reliable` (the contract's
default QoS, depth 10), `best-effort` (the subscription best effort),
`spin-once` (reliable, the subscriber spinning `spin_once` per callback with `rclpy.ok()`, the loop before
2026-12-16's fifth round), `async` (reliable, the publisher's process with RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS:
Fast DDS sends from its own thread, so `publish` returns once the sample is in the writer's history), `shm` and
`udp` (reliable, both processes with user data over Fast DDS's shared memory / over loopback UDP,
PAYLOAD_WALK_DDS_USER_DATA=shm / udp, centauro_payload_walk/ros_env.py; the other cases take this environment's),
`clock` (a rosgraph_msgs/Clock on /clock to the reader rclpy's TimeSource makes for a node with use_sim_time: best
effort, depth 1, deserialised into Python; what each loop node's own /clock reader cost before ros/input_clock.py).
The publisher's main thread is what a publish costs the loop that calls it. The cases alternate round by round; the
table gives each case's median.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import time

TOPIC = "/bench_delivery"


def _cpu_s() -> float:
    t = os.times()
    return t.user + t.system


def _message() -> object:
    from sensor_msgs.msg import JointState

    return JointState(name=[f"joint_{i:02d}_name" for i in range(39)], position=[0.1] * 39, velocity=[0.2] * 39,
                      effort=[0.3] * 39)


def _qos(case: str) -> object:
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    best_effort = case == "best-effort"
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else
                      ReliabilityPolicy.RELIABLE)


def publish(seconds: float, rate: float, case: str) -> None:
    import rclpy
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_delivery_publisher")
    if case == "clock":
        publisher = node.create_publisher(Clock, "/clock", 10)
        data = serialize_message(Clock())
    else:
        publisher = node.create_publisher(JointState, TOPIC, 10)
        data = serialize_message(_message())
    while publisher.get_subscription_count() == 0:
        time.sleep(0.05)
    time.sleep(0.5)
    started_cpu, started_main, count = _cpu_s(), time.thread_time(), 0
    started = time.monotonic()
    while (now := time.monotonic()) < started + seconds:
        publisher.publish(data)
        count += 1
        ahead = started + count / rate - now
        if ahead > 0.001:
            time.sleep(ahead)
    print(_cpu_s() - started_cpu, time.thread_time() - started_main, count)


def subscribe(case: str) -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    overrides = [Parameter("use_sim_time", value=True)] if case == "clock" else []
    node = rclpy.create_node("bench_delivery_subscriber", parameter_overrides=overrides)
    executor = EventsExecutor()
    received = [0]
    first: list[tuple[float, float]] = []

    def on_message(data: bytes) -> None:
        if not first:
            first.append((_cpu_s(), time.thread_time()))
        received[0] += 1

    if case == "clock":  # the TimeSource's own reader, counted
        reader = next(s for s in node.subscriptions if s.topic_name == "/clock")
        time_source = reader.callback
        reader.callback = lambda msg: (on_message(msg), time_source(msg))
    else:
        node.create_subscription(JointState, TOPIC, on_message, _qos(case), raw=True)
    executor.add_node(node)
    stopped = Future()
    signal.signal(signal.SIGINT, lambda signum, frame: stopped.done() or stopped.set_result(signum))
    while not stopped.done():
        if case == "spin-once":
            while rclpy.ok() and not stopped.done():
                executor.spin_once(timeout_sec=0.1)
        else:
            executor.spin_until_future_complete(stopped, timeout_sec=0.1)
    cpu, main = first[0] if first else (_cpu_s(), time.thread_time())
    print(_cpu_s() - cpu, time.thread_time() - main, received[0])


def run_case(case: str, seconds: float, rate: float) -> tuple[float, ...]:
    """(publisher, publisher main thread, subscriber, subscriber main thread) CPU per message [us], share of
    messages received."""
    from centauro_payload_walk.ros_env import USER_DATA_TRANSPORT_ENV, apply_local_dds_defaults

    me = [sys.executable, __file__]
    both = dict(os.environ)
    if case in ("shm", "udp"):
        both = dict(apply_local_dds_defaults({**both, USER_DATA_TRANSPORT_ENV: case}))
    subscriber = subprocess.Popen([*me, "--role", "subscribe", "--case", case], stdout=subprocess.PIPE, text=True,
                                  env=both)
    time.sleep(1.0)
    env = dict(both, **({"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"} if case == "async" else {}))
    publisher = subprocess.run([*me, "--role", "publish", "--case", case, "--seconds", str(seconds), "--rate",
                                str(rate)],
                               stdout=subprocess.PIPE, text=True, check=True, env=env)
    time.sleep(0.5)
    subscriber.send_signal(signal.SIGINT)
    out = subscriber.communicate(timeout=30)[0]
    publisher_cpu, publisher_main, sent = (float(v) for v in publisher.stdout.split())
    subscriber_cpu, subscriber_main, got = (float(v) for v in out.split())
    return (1e6 * publisher_cpu / sent, 1e6 * publisher_main / sent, 1e6 * subscriber_cpu / max(got, 1),
            1e6 * subscriber_main / max(got, 1), got / sent)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--role", choices=("bench", "publish", "subscribe"), default="bench")
    parser.add_argument("--case", default="reliable")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--rate", type=float, default=4000.0, help="messages per second")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--cases", nargs="+", default=["reliable", "best-effort", "spin-once"],
                        choices=("reliable", "best-effort", "spin-once", "async", "shm", "udp", "clock"))
    args = parser.parse_args()
    if args.role == "publish":
        return publish(args.seconds, args.rate, args.case)
    if args.role == "subscribe":
        return subscribe(args.case)
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    from centauro_payload_walk.ros_env import apply_local_dds_defaults

    apply_local_dds_defaults()
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    results: dict[str, list[tuple[float, ...]]] = {case: [] for case in args.cases}
    for _ in range(args.rounds):
        for case in args.cases:
            results[case].append(run_case(case, args.seconds, args.rate))
            print(f"{case}: {results[case][-1]}", flush=True)
    print(f"\nCPU per delivered message [us], median of {args.rounds} alternating rounds, {args.rate:g} messages/s "
          f"for {args.seconds:g} s; load average {os.getloadavg()[0]:.1f}")
    print("| case | publisher process | publisher main thread | subscriber process | subscriber main thread "
          "| received [%] |")
    print("|---|---:|---:|---:|---:|---:|")
    for case, rows in results.items():
        cells = [statistics.median(row[i] for row in rows) for i in range(5)]
        print(f"| {case} | {cells[0]:.1f} | {cells[1]:.1f} | {cells[2]:.1f} | {cells[3]:.1f} | "
              f"{100 * cells[4]:.1f} |")


if __name__ == "__main__":
    main()
