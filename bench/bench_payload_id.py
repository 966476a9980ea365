"""Online payload identification against the ground truth, per scenario and per span of constant true payload.

    .venv/bin/python bench/bench_payload_id.py [--scenarios test-1 payload-drop] [--modes reactive nominal]

Headless runner (same cores and judging as the node graph and `payload_walk analyze`); prints one Markdown table.
Settling: from the start of the span, the time after which the error stays within the analyzer's tolerance
(mass 2 kg, per hand 3 kg, location 10 cm in xy) to the span's end; "never" if it does not.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from centauro_payload_walk.scenario import load_scenario
from sim_bridge.headless_runner import HeadlessRunner, RunConfig

SCENARIOS = ["no-payload", "test-1", "test-2", "test-3", "test-4", "payload-pickup", "payload-drop"]


def _settled(result: dict[str, Any] | None, scale: float, unit: str) -> str:
    if result is None:
        return "-"
    if result["settling_s"] is None:
        return "never"
    return (f"{result['settling_s']:.1f} s: {scale * result['error_mean']:.1f} / "
            f"{scale * result['error_max']:.1f} {unit}")


def _within(segment: dict[str, Any]) -> str:
    parts = []
    for quantity, scale, unit in (("mass", 1.0, "kg"), ("hands", 1.0, "kg"), ("location", 100.0, "cm")):
        result = segment.get(quantity)
        if result is None or result["error_median_after_3s"] is None:
            parts.append("-")
            continue
        parts.append(f"{scale * result['error_median_after_3s']:.1f} {unit}, "
                     f"{100 * result['within_share_after_3s']:.0f} %")
    return "; ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenarios", nargs="+", default=SCENARIOS)
    parser.add_argument("--modes", nargs="+", default=["reactive"])
    args = parser.parse_args()
    print(f"\npayload identification, headless runner, {os.cpu_count()} cores")
    print("| scenario | mode | from [s] | true L / R [kg] | mass: settling, then error mean / max "
          "| per hand | location (xy) | from 3 s on: median error, share within (mass; hand; location) "
          "| mass error, last 1 s [kg] | confident (>= 0.5) share, max mass error |")
    print("|---|---|---:|---|---|---|---|---|---:|---|")
    for name in args.scenarios:
        for mode in args.modes:
            result = HeadlessRunner(RunConfig(scenario=load_scenario(name), reactive=mode == "reactive")).run()
            payload = result.metrics["payload_identification"]
            fell = " (fell)" if result.fell else ""
            for segment in payload.get("segments", []):
                left, right = segment["true_hand_kg"]
                error = segment["confident_mass_error_max_kg"]
                print(f"| {name}{fell} | {mode} | {segment['start_s']:.0f} | {left:g} / {right:g} | "
                      f"{_settled(segment['mass'], 1.0, 'kg')} | {_settled(segment['hands'], 1.0, 'kg')} | "
                      f"{_settled(segment.get('location'), 100.0, 'cm')} | {_within(segment)} | "
                      f"{segment['mass_error_last_1s_kg']:.1f} | "
                      f"{100 * segment['confident_share']:.0f} %, "
                      f"{'-' if error is None else f'{error:.1f} kg'} |", flush=True)


if __name__ == "__main__":
    main()
