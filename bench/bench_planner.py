"""Benchmark of the planner's MPC QP: proxsuite warm-started vs cold vs OSQP (qpsolvers) on the same QPs.

One crawl (0.08 m/s, reactive mode with c_e = (0.10, 0), T = 0.1 s) is planned with the longest horizon; every
replanning instant's MPC problem is kept. For each N the problems are cut to their first N steps (the same walk,
the same initial states and footholds) and solved in sequence, as the planner does: proxsuite dense allocated once
and updated in place, warm-started from the previous solution shifted by one step; the same without warm start
(proxsuite's equality-constrained initial guess); and OSQP through qpsolvers (setup + solve every call, sparse
matrices, polishing). Times: wall clock of update + solve [ms]. Run: /work/venv/bin/python bench/bench_planner.py
(N = 10 is below the planner's shortest allowed horizon for this gait, 1.75 s; it is timed on the cut problems.)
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
from centauro_payload_walk.planner.mpc_qp import MpcProblem, MpcQp, shift_solution
from centauro_payload_walk.planner.prediction import jerk_prediction
from centauro_payload_walk.planner.velocity_command import VelocityCommand
from centauro_payload_walk.qp_solver import DenseQpSolver, QpData, QpGuess
from centauro_payload_walk.robot_model import load_robot_model
from centauro_payload_walk.terrain import Terrain


def record_problems(horizon_steps: int, duration_s: float) -> list[MpcProblem]:
    config = dataclasses.replace(default_config(), horizon_steps=horizon_steps)
    planner = ComPlanner(config, load_robot_model(), Terrain())
    offset = np.array([0.10, 0.0])
    problems = []
    for i in range(round(duration_s / 0.01)):
        t = 0.01 * i
        planner.step(t, VelocityCommand(t, 0.08, 0.0, 0.0) if t >= 1.0 else None, offset, None)
        stats = planner.last_solve_stats
        if stats is not None and stats.stamp_s == t:
            assert stats.solved and planner.last_problem is not None, stats
            problems.append(planner.last_problem[0])
    return problems


def cut(problem: MpcProblem, n: int) -> MpcProblem:
    return dataclasses.replace(
        problem,
        stance=problem.stance[:n],
        footholds_xy_m=problem.footholds_xy_m[:n],
        all_feet_centre_xy_m=problem.all_feet_centre_xy_m[:n],
        zmp_reference_xy_m=problem.zmp_reference_xy_m[:n],  # set to the stance centre at the recorded length
    )


def time_proxsuite(qps: list[QpData], n: int, warm: bool) -> tuple[np.ndarray, np.ndarray, int]:
    solver = DenseQpSolver()
    solver.solve(qps[0])  # allocation happens once per size, outside the timed solves
    times, iterations, unsolved = [], [], 0
    guess: QpGuess | None = None
    for qp in qps:
        result = solver.solve(qp, guess if warm else None)
        times.append(result.solve_time_s)
        iterations.append(result.iterations)
        unsolved += not result.solved
        guess = QpGuess(*shift_solution(result.x, result.y, result.z, n, 1)) if result.solved else None
    return 1e3 * np.array(times), np.array(iterations), unsolved


def time_osqp(qps: list[QpData], n: int) -> tuple[np.ndarray, int]:
    times, unsolved = [], 0
    for qp in qps:
        lower = np.r_[np.full(2 * n, -np.inf), qp.lower]
        upper = np.r_[np.full(2 * n, np.inf), qp.upper]
        h, a = sparse.csc_matrix(qp.H), sparse.csc_matrix(qp.A)
        started = time.perf_counter()
        x = qpsolvers.solve_qp(h, qp.g, A=a, b=qp.b, lb=lower, ub=upper, solver="osqp", eps_abs=1e-9, eps_rel=0.0,
                               polishing=True, max_iter=100000)
        times.append(time.perf_counter() - started)
        unsolved += x is None
    return 1e3 * np.array(times), unsolved


def _row(n: int, label: str, times_ms: np.ndarray, iterations: str, unsolved: int) -> str:
    p50, p99 = np.percentile(times_ms, [50, 99])
    return (f"| {n:>3} | {6 * n:>4} | {label:<16} | {p50:8.3f} | {p99:8.3f} | {times_ms.max():8.3f} | "
            f"{iterations:>8} | {unsolved:>8} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=14.0, help="length of the walk [s] (10 QPs per second)")
    parser.add_argument("--horizons", type=int, nargs="+", default=[10, 20, 40, 80])
    args = parser.parse_args()
    warnings.filterwarnings("ignore", category=PendingDeprecationWarning)  # osqp about its own defaults
    warnings.filterwarnings("ignore", message="OSQP exited")  # counted in the "unsolved" column
    config = default_config()
    problems = record_problems(max(args.horizons), args.duration)
    print(f"MPC QP, {len(problems)} replanning instants of a {args.duration:g} s crawl at 0.08 m/s, T = 0.1 s; "
          "update + solve [ms]")
    print("| N   | vars | solver           | p50      | p99      | max      | iter p50 | unsolved |")
    print("|-----|------|------------------|----------|----------|----------|----------|----------|")
    for n in args.horizons:
        builder = MpcQp(jerk_prediction(n, config.sample_time_s, config.omega_radps), config.alpha, config.beta,
                        config.gamma, config.w_min, config.w_max)
        qps = [builder.build(cut(problem, n)) for problem in problems]
        for label, warm in (("proxsuite warm", True), ("proxsuite cold", False)):
            times, iterations, unsolved = time_proxsuite(qps, n, warm)
            print(_row(n, label, times, f"{np.median(iterations):.0f}", unsolved))
        times, unsolved = time_osqp(qps, n)
        print(_row(n, "OSQP (qpsolvers)", times, "-", unsolved))
    print("(proxsuite eps_abs 1e-9, eps_rel 0; OSQP eps_abs 1e-9, eps_rel 0, polishing; vars = 2N jerks + 4N weights)")


if __name__ == "__main__":
    main()
