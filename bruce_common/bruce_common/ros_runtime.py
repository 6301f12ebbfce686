"""Start-up and orderly shutdown of a node process (rclpy imported lazily).

rclpy's own signal handler shuts the context down while callbacks may still
be running (a timer publishing into a dead context, a spin thread inside
``wait`` while its node is destroyed), which was seen here to end a node with
an exception or a segfault under load. Instead, SIGINT/SIGTERM only set an
event; the node's loop sees it, stops spinning, and only then the node is
destroyed and the context shut down.
"""

from __future__ import annotations

import signal
import sys
import threading

from .rosenv import apply_ros_env_defaults

SPIN_PERIOD_S = 0.05  # how often a spinning loop looks at the stop event


def init(argv=None) -> threading.Event:
    """rclpy.init without rclpy's signal handlers; returns the stop event."""
    apply_ros_env_defaults()
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=sys.argv if argv is None else argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def on_signal(_signum, _frame):
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


EXECUTOR_ENV = "BRUCE_EXECUTOR"  # "events" (default) or "single" (rclpy's SingleThreadedExecutor, for comparison)


def make_executor(kind: str | None = None):
    """The executor every node spins on its main thread: rclpy's EventsExecutor by default.

    Measured here (`bruce bench ros`): receiving a 1 kHz JointState costs ~0.1 ms of CPU per message
    with the EventsExecutor against ~0.5 ms with the SingleThreadedExecutor, which caps a node at
    about 2 000 received messages per second on one core. It was seen to hold the GIL when spun on a
    background thread beside a Python loop, so it is always spun on the main thread, and every node's
    periodic work (the sim's physics included) runs in its callbacks. It does not support timers on
    simulated time: the nodes use steady-clock timers and the stamps of their input messages."""
    import os

    kind = kind or os.environ.get(EXECUTOR_ENV, "events")
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    if kind != "events":
        raise ValueError(f"{EXECUTOR_ENV}={kind!r}: expected 'events' or 'single'")
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def wall_stamp():
    """The system clock's time as a builtin_interfaces/Time (diagnostics: the machine's time, not the robot's)."""
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.SYSTEM_TIME).now().to_msg()


def steady_clock():
    """A steady (monotonic wall) clock for timers and watchdogs that must not follow /clock."""
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


MCL_CURRENT, MCL_FUTURE = 1, 2  # mlockall(2) flags (Linux)


def apply_realtime(p: dict, log=None) -> dict:
    """The process's CPU affinity, SCHED_FIFO priority and memory lock from its node's parameters
    (``cpu_affinity``, ``sched_fifo_priority``, ``lock_memory``), applied to every thread the process has
    (rclpy's and the DDS threads are made before the parameters are read). A setting that the system refuses
    is reported, not fatal. Returns what was applied."""
    import os

    done = {}
    tids = [int(t) for t in os.listdir("/proc/self/task")]
    cpus = set(p.get("cpu_affinity") or [])
    if cpus:
        try:
            for tid in tids:
                os.sched_setaffinity(tid, cpus)
            done["cpu_affinity"] = sorted(cpus)
        except OSError as exc:
            done["cpu_affinity_error"] = str(exc)
    prio = int(p.get("sched_fifo_priority") or 0)
    if prio > 0:
        try:
            for tid in tids:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(prio))
            done["sched_fifo_priority"] = prio
        except OSError as exc:
            done["sched_fifo_error"] = (f"{exc}: normal scheduler (grant an rtprio limit or CAP_SYS_NICE, or set "
                                        "sched_fifo_priority: 0)")
    if p.get("lock_memory"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            done["lock_memory"] = True
        else:
            done["lock_memory_error"] = (f"mlockall: {os.strerror(ctypes.get_errno())} (grant a memlock limit or "
                                         "CAP_IPC_LOCK, or set lock_memory: false)")
    if log is not None and done:
        (log.warning if any(k.endswith("error") for k in done) else log.info)(f"real-time settings: {done}")
    return done


def freeze_heap() -> None:
    """Before a node starts its loop: collect once, then move every object made during start-up (rclpy,
    Pinocchio, Numba, the message types: about 150 000 of them) into Python's permanent generation, so the
    collector never scans them again. Measured in bruce-control walking at 500 Hz: a full collection of
    that heap took 37-60 ms, twice in 13 s (30 control periods each); after the freeze the collector only
    sees the objects the loop itself makes."""
    import gc

    gc.collect()
    gc.freeze()


def spin_until_stopped(executor, stop: threading.Event) -> None:
    import rclpy

    while not stop.is_set() and rclpy.ok():
        executor.spin_once(timeout_sec=SPIN_PERIOD_S)


def shutdown(executor, *nodes) -> None:
    """After spinning has stopped: remove and destroy the nodes, then shut rclpy down."""
    import rclpy

    for node in nodes:
        executor.remove_node(node)
    executor.shutdown(timeout_sec=1.0)
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()


def run_node(node, stop: threading.Event, before_shutdown=None) -> int:
    """Spin one node until SIGINT/SIGTERM, then shut down in order (``before_shutdown`` runs
    while the node can still publish: a controller's last damping command)."""
    return run_nodes([node], stop, before_shutdown)


def run_nodes(nodes, stop: threading.Event, before_shutdown=None) -> int:
    """Spin several nodes of one process (a component container) on one executor, then shut down."""
    executor = make_executor()
    for node in nodes:
        executor.add_node(node)
    freeze_heap()
    try:
        spin_until_stopped(executor, stop)
    finally:
        try:
            if before_shutdown is not None:
                before_shutdown()
        finally:
            shutdown(executor, *nodes)
    return 0


def wait_acked(publisher, timeout_s: float) -> bool:
    """Wait until every reliable subscriber acknowledged what ``publisher`` sent (a node about
    to be destroyed would otherwise drop its last messages). False on timeout or error."""
    from rclpy.duration import Duration

    try:
        return bool(publisher.wait_for_all_acked(Duration(seconds=timeout_s)))
    except Exception:  # noqa: BLE001 - best effort while shutting down
        return False


def reliable_qos(depth: int = 100):
    """Reliable, keep-last QoS of the robot's streams (a best-effort subscriber still matches)."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


def sensor_qos(depth: int = 10):
    """Best-effort, keep-last QoS: a sensor stream published from a hardware loop. Its writer never waits for a
    reader (a reliable one blocked the BEAR bus thread's publish for 74 ms once mid-run on the fake-hw graph; best
    effort stayed <= 6 ms); a best-effort reader takes it, and a reliable writer (the sim's) too."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT)


def check_parameters(nodes: dict, argv=None) -> str | None:
    """The parameter files and -p overrides of this process checked against its nodes' schemas
    (name -> schema; bruce_common.params.check_parameter_sources): the one-line error, or None."""
    from .params import ParameterError, check_parameter_sources

    try:
        check_parameter_sources(nodes, sys.argv if argv is None else argv)
    except ParameterError as exc:
        return str(exc)
    return None


def node_main(factory, node_name: str, argv=None, schema=None) -> int:
    """The whole main() of a single-node process: the parameter sources checked against ``schema`` (an
    unknown key or a bad file is a one-line start-up error, exit 2), init, build (a ParameterError is a
    start-up error naming the key, exit 2), spin until SIGINT/SIGTERM, shut down."""
    import rclpy

    from .params import ParameterError

    if schema is not None:
        error = check_parameters({node_name: schema}, argv)
        if error:
            print(f"{node_name}: parameter error: {error}", file=sys.stderr)
            return 2
    stop = init(argv)
    try:
        wrapper = factory()
    except ParameterError as exc:
        print(f"{node_name}: parameter error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    except (RuntimeError, OSError) as exc:  # hardware start-up: a missing motor, no serial port
        print(f"{node_name}: start-up failed: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 3
    apply_realtime(getattr(wrapper, "p", {}), wrapper.node.get_logger())
    try:
        return run_node(wrapper.node, stop, getattr(wrapper, "on_shutdown", None))
    finally:
        destroy = getattr(wrapper, "destroy", None)
        if destroy is not None:
            destroy()
