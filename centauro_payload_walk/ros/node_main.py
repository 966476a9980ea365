"""The Jazzy node entry-point shape shared by every executable.

The executor is rclpy's EventsExecutor (C++ event queue; rclpy.experimental in 7.1.6): on the node graph it took
the executor's own Python work out of every callback (bench/profile_graph.py). Its `spin()` does not return when
the context shuts down (SIGINT/SIGTERM, rclpy 7.1.6: measured, it hangs), so the loop spins in slices of
`_SPIN_TIMEOUT_S` (`spin_until_future_complete` on a future the context's shutdown completes) and checks the stop
flag and the context between slices. Not `spin_once` per callback: its Python round trip and `rclpy.ok()` cost
11.8 against 6.4 us of main-thread CPU per message (one raw subscription at ~4000 messages/s, 2026-12-16), and the
scenario driver alone takes ~4000 callbacks per sim second. A node's own `try_shutdown` ends the slice with
ExternalShutdownException.

Signals: SIGINT/SIGTERM only set a flag that the loop reads between slices (within `_SPIN_TIMEOUT_S` and the
callback running then), so a shutdown never raises inside a callback (KeyboardInterrupt there is logged by the
EventsExecutor as a fatal callback error with its traceback, and the SingleThreadedExecutor could die in
take_message on a context shut down under it). The handler takes no lock: Python runs it in the main thread
between two bytecodes, wherever that thread is. Completing the slice's future from it (until 2026-12-18)
deadlocked when the signal landed while `spin_until_future_complete` held that future's `threading.Lock` (adding
or removing its done callback, every slice): the node hung until its launcher killed it (docs/faults_history.md,
"Session 22"). The process then destroys its nodes (the recorder finalises its bag) and exits 0. While the node is
still being built, see `run_node`; a node refusing its start-up configuration (a parameter override out of range,
a bad environment value) exits 2 with that reason in one line on stderr instead of a traceback; signals during the
imports before are ros/node_entry.py's. A node ends its own run with `node.context.try_shutdown()`.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
from collections.abc import Callable, Sequence

from centauro_payload_walk.errors import PayloadWalkError
from centauro_payload_walk.ros_env import apply_local_dds_defaults

_SPIN_TIMEOUT_S = 0.1
# "events" (default) or "single" (rclpy's SingleThreadedExecutor): the switch bench/bench_graph.py measures it with
EXECUTOR_ENV = "PAYLOAD_WALK_EXECUTOR"
# A directory: the process profiles its main thread's CPU time while spinning (cProfile on time.thread_time) and
# writes <node name>.prof there when it ends (bench/profile_graph.py)
PROFILE_ENV = "PAYLOAD_WALK_CPROFILE"


def make_executor(context: object | None = None) -> object:
    """The executor every node process spins (see the module docstring)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor

    if os.environ.get(EXECUTOR_ENV, "events") == "single":
        return SingleThreadedExecutor(context=context)  # type: ignore[arg-type]
    return EventsExecutor(context=context)  # type: ignore[arg-type]


def keep_runtime_parameters(node: object) -> None:
    """Every parameter the node accepts from now on goes into its runtime dump (runtime_parameters.py), when the
    launcher gave it one (`parameter_dump_file`)."""
    from rcl_interfaces.msg import ParameterDescriptor

    from centauro_payload_walk.runtime_parameters import DUMP_PARAMETER, read_dump, write_dump

    descriptor = ParameterDescriptor(description="the node's runtime parameter changes are written here, for a "
                                     "restarted node ('' = nowhere); set by the launcher", read_only=True)
    path = str(node.declare_parameter(DUMP_PARAMETER, "", descriptor).value)  # type: ignore[attr-defined]
    if not path:
        return
    fqn = node.get_fully_qualified_name()  # type: ignore[attr-defined]
    changed = read_dump(path, fqn)  # a restarted node keeps what its predecessor had changed

    def record(parameters: list) -> None:  # type: ignore[type-arg]
        changed.update({p.name: p.value if isinstance(p.value, (bool, int, float, str)) else list(p.value)
                        for p in parameters})
        write_dump(path, fqn, changed)

    node.add_post_set_parameters_callback(record)  # type: ignore[attr-defined]


def declare_rt_priority(node: object) -> int:
    """The node's `rt_priority` (read-only, 0-99, default in config/shared.yaml; rt_scheduling.py); a parameter
    file naming the node overrides it as usual."""
    from centauro_payload_walk.parameter_files import read_parameter_file, resolve
    from centauro_payload_walk.resources import config_file
    from centauro_payload_walk.ros.parameters import ParamSpec
    from centauro_payload_walk.rt_scheduling import MAX_RT_PRIORITY, PARAMETER, validate_rt_priority

    spec = ParamSpec(PARAMETER, "SCHED_FIFO priority of this node's process once built (1-99, the highest wins in a "
                     "process of several nodes; 0 = the normal policy); where the OS refuses, a warning and the "
                     "normal policy", 0, MAX_RT_PRIORITY, read_only=True)
    # from config/shared.yaml's `/**`: a node without its own config/<node>.yaml (stand_commander) has it too
    fqn = node.get_fully_qualified_name()  # type: ignore[attr-defined]
    default = resolve(fqn, (read_parameter_file(config_file("shared")),))[PARAMETER]
    return validate_rt_priority(node.declare_parameter(  # type: ignore[attr-defined]
        PARAMETER, default, spec.descriptor(default)).value)


def apply_rt_scheduling(nodes: Sequence[object]) -> None:
    """The process's real-time policy, the highest `rt_priority` of its nodes, for all its threads (the executor's
    alone did not pay: README, Timing); a refusal is one warning (rt_scheduling.apply_rt_priority)."""
    from centauro_payload_walk.rt_scheduling import apply_rt_priority

    priority = max(declare_rt_priority(node) for node in nodes)
    result = apply_rt_priority(priority)
    logger = nodes[0].get_logger()  # type: ignore[attr-defined]
    if result.refused:
        logger.warning(result.warning())
    elif priority:
        logger.info(f"SCHED_FIFO priority {priority} on {result.threads_set} thread(s)")


# A launcher sends this to a node that did not stop within its timeout: every thread's Python stack goes to stderr
# (faulthandler, C level: also while a thread holds the GIL in native code), then the launcher kills it
STACK_DUMP_SIGNAL = signal.SIGUSR1


def _start_profiler() -> object | None:
    if not os.environ.get(PROFILE_ENV):
        return None
    import cProfile
    import time

    profiler = cProfile.Profile(time.thread_time)
    profiler.enable()
    return profiler


class _SpinStop:
    """The future that ends a spin slice after the callback it was completed in: by the context's shutdown (a node's
    own try_shutdown), so no other callback of the slice runs on a shut-down context. Never completed from a signal
    handler (the module docstring). Context.on_shutdown keeps a weak reference to a bound method: run_node holds this
    object."""

    def __init__(self) -> None:
        from rclpy.task import Future

        self.future = Future()

    def stop(self) -> None:
        if not self.future.done():
            self.future.set_result(None)


def run_node(make_node: Callable[[], object], args: Sequence[str] | None = None,
             interrupt_building: bool = True) -> int:
    """One node's process: `run_nodes` with a single node."""
    return run_nodes([make_node], args, interrupt_building)


def run_nodes(make_nodes: Sequence[Callable[[], object]], args: Sequence[str] | None = None,
              interrupt_building: bool = True) -> int:
    """rclpy.init / build the nodes in order / spin them on one executor until SIGINT, SIGTERM or shutdown /
    destroy them in reverse order / try_shutdown. Nodes in one process share its DDS participant (ros/node_group.py),
    and a node ending its own run (`context.try_shutdown`) ends it for all of them.

    A signal while a `make_node` runs interrupts it (KeyboardInterrupt: model loading takes seconds, more under load,
    and a launcher kills what does not stop within 10 s), and whatever the interrupted constructor raises then is
    the stop, not an error; where Python drops the KeyboardInterrupt instead (raised inside a weakref callback, e.g.
    importlib's module lock) the stop still holds: the nodes finish building and are destroyed unspun, and the
    dropped interrupt is not printed. `interrupt_building=False` (the recorder: its constructor opens the bag) keeps the
    signal until the nodes are built and then destroys them, so what they opened is closed properly.
    """
    try:
        apply_local_dds_defaults()
    except PayloadWalkError as err:
        return _refuse_start(err)
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    stop_requested: list[int] = []
    spin_stop = _SpinStop()
    building = True

    def on_signal(signum: int, frame: object) -> None:
        stop_requested.append(signum)  # read between slices; no lock taken here (the module docstring)
        if building and interrupt_building:
            raise KeyboardInterrupt

    default_unraisable_hook = sys.unraisablehook

    def on_unraisable(unraisable: object) -> None:
        # A stop raised where Python cannot propagate it (importlib's module-lock weakref callback, a finaliser) is
        # dropped there and printed with a traceback; it is still in stop_requested, so the nodes are built and
        # destroyed without spinning: nothing to report.
        if not (stop_requested and getattr(unraisable, "exc_type", None) is KeyboardInterrupt):
            default_unraisable_hook(unraisable)  # type: ignore[arg-type]

    sys.unraisablehook = on_unraisable
    faulthandler.register(STACK_DUMP_SIGNAL, all_threads=True)
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[object] = []
    exit_code = 0
    try:
        rclpy.init(args=list(args) if args is not None else sys.argv,
                   signal_handler_options=SignalHandlerOptions.NO)
        rclpy.get_default_context().on_shutdown(spin_stop.stop)  # a node ending its own run ends the slice too
        executor = make_executor()
        for make_node in make_nodes:
            node = make_node()
            nodes.append(node)
            keep_runtime_parameters(node)
            executor.add_node(node)  # type: ignore[attr-defined]
        apply_rt_scheduling(nodes)
        building = False
        profiler = _start_profiler()
        try:
            while not stop_requested and rclpy.ok():
                executor.spin_until_future_complete(spin_stop.future,  # type: ignore[attr-defined]
                                                    timeout_sec=_SPIN_TIMEOUT_S)
        finally:
            if profiler is not None:
                profiler.disable()
                name = "+".join(n.get_name() for n in nodes)  # type: ignore[attr-defined]
                profiler.dump_stats(os.path.join(os.environ[PROFILE_ENV], f"{name}.prof"))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterException, PayloadWalkError) as err:
        if not building:
            raise
        if not stop_requested:
            exit_code = _refuse_start(err)
    except Exception:
        if not (building and stop_requested):  # e.g. a C extension turning the KeyboardInterrupt into its own error
            raise
    finally:
        building = False
        for node in reversed(nodes):
            node.destroy_node()  # type: ignore[attr-defined]
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        sys.unraisablehook = default_unraisable_hook
    return exit_code


def _refuse_start(err: Exception) -> int:
    print(f"{os.path.basename(sys.argv[0])}: {err}", file=sys.stderr)
    return 2
