"""Replays the controller's leg odometry over a `profile_gap.py --save` record with other rules (no simulation).

    .venv/bin/python bench/replay_odometry.py record.npz [--full-load 0 200 300] [--slip 0 0.25]
                                                        [--release 0 10000] [--rolling 0 1] [--attribute]

Open loop: the recorded joints, IMU and eq. (9) forces (as the record's kinematic offsets and normal forces) go
through `update_leg_odometry` with each rule; the rule of the recorded run reproduces its odometry (printed). The
model gap is estimated as the recorded one plus the mean change of the stance feet's anchors (what the model is
aligned onto) through the alignment's first-order lag (alignment_gain). The robot's own motion would change with the
rule in closed loop, so this ranks rules, it does not replace running them.

--attribute splits each rule's odometry error exactly (the update is linear in the offsets once the kept feet and
their weights are fixed): the response to each foot's true motion while kept, by leg, planned phase and whether it
really carried load, and to each foot's kinematic offset error (nominal contact point - the simulated sphere's lowest
point). profile_gap.py's split assumes fixed anchors, which load-weighted anchors are not.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from centauro_payload_walk.estimator.base_state import (
    feet_not_slipping,
    load_weights,
    odometry_feet,
    rolled_ground_points_m,
)
from centauro_payload_walk.estimator.leg_odometry import LegOdometryState, update_leg_odometry
from centauro_payload_walk.robot_model import LEG_KEYS


def _feet(record: dict[str, np.ndarray], rolling: bool) -> tuple[np.ndarray, np.ndarray]:
    """(T, 4, 3) the odometry's feet minus the pelvis and (T, 4, 3) how far each stance foot rolled since the step
    before: the wheels' ground points, rolled (`odometry_rolling_wheels`), or the contact frames, standing still."""
    if not rolling:
        return record["offsets"], np.zeros_like(record["offsets"])
    rotation, in_stance = record["wheel_rotation"], record["in_stance"]
    rolled = np.zeros_like(record["ground_offsets"])
    for k in range(1, len(rotation)):
        rolled[k] = rolled_ground_points_m(rotation[k - 1], rotation[k]) * (in_stance[k - 1] & in_stance[k])[:, None]
    return record["ground_offsets"], rolled


def replay(record: dict[str, np.ndarray], full_load_n: float, slip_mps: float, release_n: float,
           rolling: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) the odometry's base positions and (T, 4, 3) its anchors (of the odometry's feet) under the rule."""
    in_stance, fz, swing, stamps = (record[k] for k in ("in_stance", "fz", "swing", "t"))
    offsets, rolled = _feet(record, rolling)
    state = LegOdometryState(record["odometry"][0].copy(), record["odometry"][0] + offsets[0])
    bases, anchors = [state.base_position_m], [state.anchors_m]
    for k in range(1, len(stamps)):
        kept = odometry_feet(in_stance[k - 1] & in_stance[k], swing[k], fz[k], release_n)
        if slip_mps > 0.0:
            kept = feet_not_slipping(offsets[k - 1], offsets[k] - rolled[k], kept, stamps[k] - stamps[k - 1],
                                     slip_mps)
        state = LegOdometryState(state.base_position_m, state.anchors_m + rolled[k])
        state = update_leg_odometry(state, offsets[k], kept, load_weights(fz[k], full_load_n))
        bases.append(state.base_position_m)
        anchors.append(state.anchors_m)
    return np.array(bases), np.array(anchors)


def _rule_inputs(record: dict[str, np.ndarray], full_load_n: float, slip_mps: float, release_n: float,
                 rolling: bool) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """(T, 4) the feet the rule keeps at each step and their load weights, as `replay` has them."""
    in_stance, fz, swing, stamps = (record[k] for k in ("in_stance", "fz", "swing", "t"))
    offsets, rolled = _feet(record, rolling)
    kept = np.zeros_like(in_stance)
    weights: list[np.ndarray | None] = [None]
    for k in range(1, len(stamps)):
        kept[k] = odometry_feet(in_stance[k - 1] & in_stance[k], swing[k], fz[k], release_n)
        if slip_mps > 0.0:
            kept[k] = feet_not_slipping(offsets[k - 1], offsets[k] - rolled[k], kept[k], stamps[k] - stamps[k - 1],
                                        slip_mps)
        weights.append(load_weights(fz[k], full_load_n))
    return kept, weights


def attribute(record: dict[str, np.ndarray], full_load_n: float, slip_mps: float, release_n: float,
              rolling: bool = False) -> list[tuple[str, np.ndarray, float]]:
    """(name, odometry error it causes at the end (2,) [m], largest |x| of it over the run [m]) per source; with
    `rolling` a foot's motion is what it moved beyond its rolling."""
    kept, weights = _rule_inputs(record, full_load_n, slip_mps, release_n, rolling)
    offsets, rolled = _feet(record, rolling)
    feet, real, swing, loaded = record["true_feet"], record["real"], record["swing"], record["loaded"]

    def run(feet_m: np.ndarray, offsets_m: np.ndarray) -> np.ndarray:
        state = LegOdometryState(real[0].copy(), feet_m[0].copy())
        bases = [state.base_position_m]
        for k in range(1, len(kept)):
            state = LegOdometryState(state.base_position_m, state.anchors_m + rolled[k])
            state = update_leg_odometry(state, offsets_m[k], kept[k], weights[k])
            bases.append(state.base_position_m)
        return np.array(bases)

    moved = np.zeros_like(feet)
    moved[1:] = (feet[1:] - feet[:-1] - rolled[1:]) * kept[1:, :, None]  # each foot's motion while kept, unrolled
    still = feet - np.cumsum(moved, axis=0)  # the feet had they only rolled while kept: the odometry is exact on them
    exact = run(still, still - real[:, None, :])
    offset_error = offsets - (feet - real[:, None, :])
    sources = []
    for i, leg in enumerate(LEG_KEYS):
        for swinging, carrying in itertools.product((False, True), (True, False)):
            chosen = (swing[:, i] == swinging) & (loaded[:, i] == carrying)
            shifted = still.copy()
            shifted[:, i] += np.cumsum(moved[:, i] * chosen[:, None], axis=0)
            change = run(shifted, shifted - real[:, None, :]) - exact
            sources.append((f"{leg} in planned {'swing' if swinging else 'stance'}, "
                            f"{'loaded' if carrying else 'unloaded'}: its motion", change[-1, :2],
                            float(np.abs(change[:, 0]).max())))
        erred = np.zeros_like(feet)
        erred[:, i] = offset_error[:, i]
        change = run(still, still - real[:, None, :] + erred) - exact
        sources.append((f"{leg}: its offset error", change[-1, :2], float(np.abs(change[:, 0]).max())))
    return sources


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("record")
    parser.add_argument("--full-load", nargs="+", type=float, default=[0.0])
    parser.add_argument("--slip", nargs="+", type=float, default=[0.0])
    parser.add_argument("--release", nargs="+", type=float, default=[0.0])
    parser.add_argument("--alignment-gain", type=float, default=10.0)
    parser.add_argument("--after", type=float, default=0.0, help="judge from this time on [s]")
    parser.add_argument("--rolling", nargs="+", type=int, default=[0], choices=(0, 1),
                        help="1: the feet as rolling wheels (odometry_rolling_wheels; needs a record of profile_gap.py "
                             "since it saves ground_offsets and wheel_rotation)")
    parser.add_argument("--attribute", action="store_true", help="split each rule's error by source (slow)")
    args = parser.parse_args()
    record = dict(np.load(args.record))
    stamps, real, recorded, model = record["t"], record["real"], record["odometry"], record["model"]
    judged = stamps >= args.after
    same, _ = replay(record, 0.0, 0.0, 0.0)
    print(f"{args.record}: {len(stamps)} ticks, {stamps[0]:.2f}-{stamps[-1]:.2f} s; the plain rule reproduces the "
          f"recorded odometry within {1e3 * np.abs(same - recorded).max():.3f} mm")
    print("| full load [N] | slip [m/s] | release [N] | rolling wheels | odometry - real max [cm] (at [s]) | "
          "estimated model gap max [cm] (at [s]) |")
    print("|---:|---:|---:|---|---:|---:|")
    dt = float(np.median(np.diff(stamps)))
    rules = list(itertools.product(args.full_load, args.slip, args.release, [bool(r) for r in args.rolling]))
    for full_load, slip, release, rolling in rules:
        bases, anchors = replay(record, full_load, slip, release, rolling)
        error = np.linalg.norm(bases[:, :2] - real[:, :2], axis=1)
        # the model is aligned onto the stance feet's anchors (not the base), handed out as contact frames: their
        # mean change moves it
        handed = anchors + record["offsets"] - _feet(record, rolling)[0]
        moved = (handed - record["anchors"])[:, :, :2] * record["in_stance"][:, :, None]
        change = moved.sum(axis=1) / np.maximum(record["in_stance"].sum(axis=1), 1)[:, None]
        lagged = np.zeros_like(change)
        for k in range(1, len(change)):  # the model follows the odometry at alignment_gain
            lagged[k] = lagged[k - 1] + args.alignment_gain * dt * (change[k] - lagged[k - 1])
        gap = np.linalg.norm(model[:, :2] + lagged - real[:, :2], axis=1)
        i, j = np.argmax(np.where(judged, error, -1.0)), np.argmax(np.where(judged, gap, -1.0))
        print(f"| {full_load:g} | {slip:g} | {release:g} | {'yes' if rolling else 'no'} | {100 * error[i]:.1f} "
              f"({stamps[i]:.1f}) | {100 * gap[j]:.1f} ({stamps[j]:.1f}) |")
    if args.attribute:
        for full_load, slip, release, rolling in rules:
            sources = attribute(record, full_load, slip, release, rolling)
            total = sum((change for _, change, _ in sources), np.zeros(2))
            print(f"\nfull load {full_load:g} N, slip {slip:g} m/s, release {release:g} N, rolling wheels "
                  f"{'yes' if rolling else 'no'}: odometry - real at the end {100 * total[0]:.1f}, "
                  f"{100 * total[1]:.1f} cm (x, y), by source (|share| >= 0.3 cm; in brackets the largest |x| over "
                  "the run):")
            for name, change, largest in sources:
                if max(np.abs(change).max(), largest) >= 0.003:
                    print(f"  {name}: {100 * change[0]:+.1f}, {100 * change[1]:+.1f} ({100 * largest:.1f})")

if __name__ == "__main__":
    main()
