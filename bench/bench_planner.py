"""Benchmark of the planner's MPC QP: proxsuite warm-started vs cold vs OSQP (qpsolvers) on the same QPs.

For each horizon N the planner walks the crawl (0.08 m/s, reactive mode with c_e = (0.10, 0)) and every QP it
builds is kept with the planner's own warm start (the shifted previous solution). The QPs are then replayed:
proxsuite dense with that warm start, proxsuite cold (equality-constrained initial guess; same allocated QP,
updated in place), and OSQP through qpsolvers (setup + solve every time, sparse matrices, polishing on).
Times are wall clock of update + solve [ms]. Run: /work/venv/bin/python bench/bench_planner.py
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import numpy as np
import qpsolvers
from scipy import sparse

from centauro_payload_walk.planner.com_planner import ComPlanner
from centauro_payload_walk.planner.config import default_config
from centauro_payload_walk.planner.mpc_qp import QpData
from centauro_payload_walk.planner.qp_solver import DenseQpSolver, QpGuess
from centauro_payload_walk.planner.velocity_command import VelocityCommand
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.terrain import Terrain


def record_qps(horizon_steps: int, duration_s: float) -> list[tuple[QpData, QpGuess | None]]:
    config = dataclasses.replace(default_config(), horizon_steps=horizon_steps)
    planner = ComPlanner(config, load_robot_model(), Terrain())
    offset = np.array([0.10, 0.0])
    qps = []
    for i in range(round(duration_s / 0.01)):
        t = 0.01 * i
        command = VelocityCommand(t, 0.08, 0.0, 0.0) if t >= 1.0 else None
        planner.step(t, command, offset, None)
        stats = planner.last_solve_stats
        if stats is not None and stats.stamp_s == t:
            assert stats.solved, stats
            record = planner.last_problem
            assert record is not None
            qps.append((record[1], record[2]))
    return qps


def time_proxsuite(qps: list[tuple[QpData, QpGuess | None]], warm: bool) -> tuple[np.ndarray, np.ndarray, int]:
    solver = DenseQpSolver()
    solver.solve(qps[0][0])  # allocation is once per size, not part of a solve
    times, iterations, unsolved = [], [], 0
    for qp, guess in qps:
        result = solver.solve(qp, guess if warm else None)
        times.append(result.solve_time_s)
        iterations.append(result.iterations)
        unsolved += not result.solved
    return 1e3 * np.array(times), np.array(iterations), unsolved


def time_osqp(qps: list[tuple[QpData, QpGuess | None]]) -> tuple[np.ndarray, int]:
    times, unsolved = [], 0
    for qp, _ in qps:
        n_jerks = qp.H.shape[0] - qp.C.shape[0]
        lower = np.r_[np.full(n_jerks, -np.inf), qp.lower]
        upper = np.r_[np.full(n_jerks, np.inf), qp.upper]
        h, a = sparse.csc_matrix(qp.H), sparse.csc_matrix(qp.A)
        started = time.perf_counter()
        x = qpsolvers.solve_qp(h, qp.g, A=a, b=qp.b, lb=lower, ub=upper, solver="osqp", eps_abs=1e-9, eps_rel=0.0,
                               polishing=True, max_iter=100000)
        times.append(time.perf_counter() - started)
        unsolved += x is None
    return 1e3 * np.array(times), unsolved


def _row(label: str, n: int, variables: int, times_ms: np.ndarray, iterations: str, unsolved: int) -> str:
    p50, p99 = np.percentile(times_ms, [50, 99])
    return (f"| {n:>3} | {variables:>4} | {label:<16} | {p50:8.3f} | {p99:8.3f} | {times_ms.max():8.3f} | "
            f"{iterations:>9} | {unsolved:>8} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=14.0, help="walk per horizon [s] (10 QPs per second)")
    parser.add_argument("--horizons", type=int, nargs="+", default=[10, 20, 40, 80])
    args = parser.parse_args()
    warnings.filterwarnings("ignore", category=PendingDeprecationWarning)  # osqp about its own defaults
    print(f"MPC QP solve time, {args.duration:g} s crawl at 0.08 m/s per horizon (T = 0.1 s), update + solve [ms]")
    print("| N   | vars | solver           | p50      | p99      | max      | iter p50  | unsolved |")
    print("|-----|------|------------------|----------|----------|----------|-----------|----------|")
    for n in args.horizons:
        qps = record_qps(n, args.duration)
        variables = qps[0][0].H.shape[0]
        for label, warm in (("proxsuite warm", True), ("proxsuite cold", False)):
            times, iterations, unsolved = time_proxsuite(qps, warm)
            print(_row(label, n, variables, times, f"{np.median(iterations):.0f}", unsolved))
        times, unsolved = time_osqp(qps)
        print(_row("OSQP (qpsolvers)", n, variables, times, "-", unsolved))
    print(f"({len(qps)} QPs per horizon; proxsuite eps_abs 1e-9, OSQP eps_abs 1e-9 + polishing)")


if __name__ == "__main__":
    main()
