"""The closed loop with the robot's command latency: headless runs with each command applied L ticks late.

On the robot the command computed from tick k's measurements drives the joints from tick k + 1 (one-tick
latency); the shared parameter `command_latency_ticks` (config/shared.yaml, default 0) models it in the headless
runner, the lockstep graph and real time. Same scenario, same seconds, one headless run per latency
(`RunConfig.command_latency_ticks`, sim_bridge/command_latency.py; the controller tracks the reference
controller.reference.reference_stamp_s chooses for it); prints whether it fell and the judged true-ZMP share.
Deterministic: no timing in it.

    .venv/bin/python bench/bench_command_latency.py [--scenario test-1] [--mode reactive] [--seconds 30]
        [--latencies 0 1 2]
"""

from __future__ import annotations

import argparse

from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import run_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="test-1")
    parser.add_argument("--mode", default="reactive", choices=("reactive", "nominal"))
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--latencies", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    print(f"{args.scenario} {args.mode}, {args.seconds:g} s, headless runner, command applied L ticks late")
    print("| latency [ticks] | fell | at [s] | true ZMP outside [%] | forward [m] |")
    print("|---:|---|---:|---:|---:|")
    for latency in args.latencies:
        result = run_scenario(scenario, args.mode == "reactive", duration_s=args.seconds,
                              command_latency_ticks=latency)
        metrics = result.metrics
        print(f"| {latency} | {result.fell} | {result.sim_time_s:.1f} | "
              f"{100 * metrics['zmp_violation']['share']:.1f} | "
              f"{metrics['distance_walked'].get('forward_m', float('nan')):.2f} |", flush=True)


if __name__ == "__main__":
    main()
