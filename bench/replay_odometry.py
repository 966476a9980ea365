"""Replays the controller's leg odometry over a `profile_gap.py --save` record with other rules (no simulation).

    .venv/bin/python bench/replay_odometry.py record.npz [--full-load 0 200 300] [--attribute]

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

from centauro_payload_walk.estimator.base_state import load_weights
from centauro_payload_walk.estimator.leg_odometry import LegOdometryState, update_leg_odometry
from centauro_payload_walk.robot_model import LEG_KEYS


def replay(record: dict[str, np.ndarray], full_load_n: float) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) the odometry's base positions and (T, 4, 3) its anchors under the rule."""
    in_stance, fz, stamps, offsets = (record[k] for k in ("in_stance", "fz", "t", "offsets"))
    state = LegOdometryState(record["odometry"][0].copy(), record["odometry"][0] + offsets[0])
    bases, anchors = [state.base_position_m], [state.anchors_m]
    for k in range(1, len(stamps)):
        kept = in_stance[k - 1] & in_stance[k]
        state = update_leg_odometry(state, offsets[k], kept, load_weights(fz[k], full_load_n))
        bases.append(state.base_position_m)
        anchors.append(state.anchors_m)
    return np.array(bases), np.array(anchors)


def attribute(record: dict[str, np.ndarray], full_load_n: float) -> list[tuple[str, np.ndarray, float]]:
    """(name, odometry error it causes at the end (2,) [m], largest |x| of it over the run [m]) per source."""
    in_stance, fz, offsets = record["in_stance"], record["fz"], record["offsets"]
    kept = np.zeros_like(in_stance)
    kept[1:] = in_stance[:-1] & in_stance[1:]
    weights = [load_weights(f, full_load_n) for f in fz]
    feet, real, swing, loaded = record["true_feet"], record["real"], record["swing"], record["loaded"]

    def run(feet_m: np.ndarray, offsets_m: np.ndarray) -> np.ndarray:
        state = LegOdometryState(real[0].copy(), feet_m[0].copy())
        bases = [state.base_position_m]
        for k in range(1, len(kept)):
            state = update_leg_odometry(state, offsets_m[k], kept[k], weights[k])
            bases.append(state.base_position_m)
        return np.array(bases)

    moved = np.zeros_like(feet)
    moved[1:] = (feet[1:] - feet[:-1]) * kept[1:, :, None]  # each foot's motion while kept
    still = feet - np.cumsum(moved, axis=0)  # the feet had they stood still while kept: the odometry is exact on them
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
    parser.add_argument("--alignment-gain", type=float, default=10.0)
    parser.add_argument("--after", type=float, default=0.0, help="judge from this time on [s]")
    parser.add_argument("--attribute", action="store_true", help="split each rule's error by source (slow)")
    args = parser.parse_args()
    record = dict(np.load(args.record))
    stamps, real, recorded, model = record["t"], record["real"], record["odometry"], record["model"]
    judged = stamps >= args.after
    same, _ = replay(record, 0.0)
    print(f"{args.record}: {len(stamps)} ticks, {stamps[0]:.2f}-{stamps[-1]:.2f} s; the plain rule reproduces the "
          f"recorded odometry within {1e3 * np.abs(same - recorded).max():.3f} mm")
    print("| full load [N] | odometry - real max [cm] (at [s]) | estimated model gap max [cm] (at [s]) |")
    print("|---:|---:|---:|")
    dt = float(np.median(np.diff(stamps)))
    for full_load in args.full_load:
        bases, anchors = replay(record, full_load)
        error = np.linalg.norm(bases[:, :2] - real[:, :2], axis=1)
        # the model is aligned onto the stance feet's anchors (not the base): their mean change moves it
        moved = (anchors - record["anchors"])[:, :, :2] * record["in_stance"][:, :, None]
        change = moved.sum(axis=1) / np.maximum(record["in_stance"].sum(axis=1), 1)[:, None]
        lagged = np.zeros_like(change)
        for k in range(1, len(change)):  # the model follows the odometry at alignment_gain
            lagged[k] = lagged[k - 1] + args.alignment_gain * dt * (change[k] - lagged[k - 1])
        gap = np.linalg.norm(model[:, :2] + lagged - real[:, :2], axis=1)
        i, j = np.argmax(np.where(judged, error, -1.0)), np.argmax(np.where(judged, gap, -1.0))
        print(f"| {full_load:g} | {100 * error[i]:.1f} ({stamps[i]:.1f}) | {100 * gap[j]:.1f} ({stamps[j]:.1f}) |")
    if args.attribute:
        for full_load in args.full_load:
            sources = attribute(record, full_load)
            total = sum((change for _, change, _ in sources), np.zeros(2))
            print(f"\nfull load {full_load:g} N: odometry - real at the end {100 * total[0]:.1f}, "
                  f"{100 * total[1]:.1f} cm (x, y), by source (|share| >= 0.3 cm; in brackets the largest |x| over "
                  "the run):")
            for name, change, largest in sources:
                if max(np.abs(change).max(), largest) >= 0.003:
                    print(f"  {name}: {100 * change[0]:+.1f}, {100 * change[1]:+.1f} ({100 * largest:.1f})")


if __name__ == "__main__":
    main()
