"""The operating system's real-time scheduling policy for a node process (ROS-free; `rt_priority` parameter).

On the robot the control loop runs under SCHED_FIFO (`chrt -f 80` or the same call as here), so a runnable loop
thread preempts every normal (SCHED_OTHER) thread at once instead of waiting for its fair share of a core. A node
asks for it with its `rt_priority` parameter (1-99, 0 = off); `payload_walk up --rt-priority N` and the launch
argument `rt_priority:=N` give the loop nodes theirs (`graph_rt_priorities`: rate-monotonic, the 200 Hz simulator
and controller highest), the evaluation nodes (scenario driver, recorder) 1; `--realtime` asks for 80 unless
told otherwise (run_mode.default_rt_priority: measured there).

The policy goes to every thread the process has once its nodes are built (`apply_rt_priority`), not only to the
executor's: the loop's inputs arrive through Fast DDS's receive threads, which would otherwise wait behind normal
threads before the loop thread can run. Model loading and imports before stay at the normal policy. Threads made
later inherit their creator's policy (Linux: a policy is per thread, inherited at creation).

Where the OS refuses (EPERM: no CAP_SYS_NICE and an `ulimit -r` (RLIMIT_RTPRIO) below the priority, as for a normal
user on a robot without /etc/security/limits.conf set up), the process keeps the normal policy, logs one warning and
runs on: a real-time priority is a request, never a reason to fail. What was applied is on the node's /diagnostics
(`scheduling_values`), read from the OS, not from the request.
A SCHED_FIFO thread that never sleeps would take a core from everything else; the kernel's RT throttling
(/proc/sys/kernel/sched_rt_runtime_us, 950000 of 1000000 us by default) leaves the rest 5 % of each second.
"""

from __future__ import annotations

import os
import resource
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from centauro_payload_walk.errors import ConfigError
from centauro_payload_walk.run_mode import EVALUATION_NODES

MAX_RT_PRIORITY = 99  # SCHED_FIFO's range on Linux: 1..99
PARAMETER = "rt_priority"
# Rate-monotonic: the faster loop gets the higher priority. The 200 Hz simulator and controller (one process in
# real time) get N, the 100 Hz estimator N - 1, the 10 Hz MPC planner N - 2 (never below 1).
PRIORITY_BELOW_TOP = {"sim_bridge": 0, "whole_body_controller": 0, "com_estimator": 1, "com_planner": 2}
# The evaluation nodes (the scenario driver sends /cmd_vel and judges, the recorder writes the bag) get the lowest
# real-time priority: below every loop node, above all normal work. At the normal policy the loop and the machine's
# other load starved them: late /cmd_vel (short walks), a third to half of the ZMP samples unjudged, and one
# recorded real-time run fell that walked at 1 (docs/timing_history.md, "Real-time scheduling, under load").
EVALUATION_RT_PRIORITY = 1
POLICY_NAMES = {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_FIFO: "SCHED_FIFO", os.SCHED_RR: "SCHED_RR",
                os.SCHED_BATCH: "SCHED_BATCH", os.SCHED_IDLE: "SCHED_IDLE"}


def validate_rt_priority(value: object, what: str = PARAMETER) -> int:
    """`value` as a priority 0..99 (0 = the normal policy); ConfigError otherwise (bools refused)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_RT_PRIORITY:
        raise ConfigError(what, f"must be an integer in [0, {MAX_RT_PRIORITY}] (0 = off), got {value!r}")
    return value


def graph_rt_priorities(top: int) -> dict[str, int]:
    """Node name -> rt_priority for `--rt-priority top` (empty for 0: every node keeps its configured value)."""
    validate_rt_priority(top, "rt_priority")
    if top == 0:
        return {}
    return {**{name: max(1, top - below) for name, below in PRIORITY_BELOW_TOP.items()},
            **dict.fromkeys(EVALUATION_NODES, EVALUATION_RT_PRIORITY)}


@dataclass(frozen=True)
class SchedulingResult:
    """What `apply_rt_priority` did: the request, the threads it set, and why the OS refused ('' = it did not)."""

    requested: int
    threads_set: int
    refused: str = ""

    def warning(self) -> str:
        """The one log line of a refusal ('' if none)."""
        if not self.refused:
            return ""
        return (f"{PARAMETER} {self.requested} refused by the OS ({self.refused}); running on with the normal "
                f"policy. Allow it with CAP_SYS_NICE or an rtprio limit >= {self.requested} "
                f"(/etc/security/limits.conf, `ulimit -r`; now {_rtprio_limit()})")


def process_thread_ids(task_dir: str = "/proc/self/task") -> list[int]:
    """Every thread of this process (Linux), the calling one among them."""
    return sorted(int(name) for name in os.listdir(task_dir))


def apply_rt_priority(priority: int, thread_ids: Iterable[int] | None = None,
                      set_scheduler: Callable[[int, int, os.sched_param], None] = os.sched_setscheduler,
                      ) -> SchedulingResult:
    """SCHED_FIFO at `priority` for `thread_ids` (default: every thread of this process); 0 does nothing.

    The first EPERM stops it and is reported (`SchedulingResult.refused`), never raised: with the same credentials
    every other thread would be refused too. A thread that ended meanwhile (ESRCH) is skipped.
    """
    validate_rt_priority(priority)
    if priority == 0:
        return SchedulingResult(0, 0)
    threads = process_thread_ids() if thread_ids is None else list(thread_ids)
    done = 0
    for tid in threads:
        try:
            set_scheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except ProcessLookupError:
            continue
        except PermissionError as err:
            return SchedulingResult(priority, done, f"EPERM: {err.strerror or err}")
        done += 1
    return SchedulingResult(priority, done)


def scheduling_values(requested: int, pid: int = 0,
                      get_scheduler: Callable[[int], int] = os.sched_getscheduler,
                      get_param: Callable[[int], os.sched_param] = os.sched_getparam) -> Mapping[str, object]:
    """The /diagnostics key/values: the policy and priority the OS reports for `pid` (0 = the calling thread),
    beside the request (`rt_priority_requested`)."""
    policy = get_scheduler(pid)
    return {"scheduling_policy": POLICY_NAMES.get(policy, str(policy)),
            "rt_priority": int(get_param(pid).sched_priority), "rt_priority_requested": requested}


def _rtprio_limit() -> str:
    soft, hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
    unlimited = resource.RLIM_INFINITY
    return f"soft {'unlimited' if soft == unlimited else soft}, hard {'unlimited' if hard == unlimited else hard}"
