"""What every node of the project shares: the ``main()`` shape, QoS, executors, parameters.

The ``main()`` shape follows ros2/demos ``demo_nodes_py`` (jazzy): init, build and spin inside
``try``, Ctrl-C and external shutdown are normal exits, the node is destroyed and
``try_shutdown()`` is called in ``finally``. A configuration error (bad parameter value, unknown
law name, unwritable output) is one log line and exit status 2 (STYLE.md point 8).

SIGINT and SIGTERM do not shut the context down from rclpy's signal handler (which would leave
the node's last log lines, its ``summary:``, without a valid ``/rosout`` publisher: "Failed to
publish log message to rosout: publisher's context is invalid" on every Ctrl-C): they set an
event (:func:`stop_on_signals`), the spin loop ends within ``SPIN_PERIOD_S``, the node is
destroyed with its context valid, and only then is the context shut down.
"""

from __future__ import annotations

import array
import ctypes
import difflib
import gc
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import rclpy
import yaml
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
    ParameterUninitializedException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from tde_control.compiled import compiling_in_background, wait_for_kernels
from tde_control.control.parameters import (
    DEFAULT_N_JOINTS,
    ParamSpec,
    applying_sections,
    no_section_message,
)
from tde_control.errors import ConfigError

__all__ = [
    "EVENT_QOS",
    "EXECUTORS",
    "LOOP_QOS",
    "PARENT_PID_ENV",
    "LogThrottle",
    "SourceWatch",
    "apply_process_parameters",
    "check_overrides",
    "declare_process_parameters",
    "descriptor",
    "end_with_parent",
    "ns_to_stamp",
    "optional_value",
    "overridden_names",
    "param_value",
    "run_node",
    "spec_descriptor",
    "stamp_to_ns",
    "stop_on_signals",
]

# The control loop's QoS (DESIGN.md 4): reliable, keep last 10 — measured loss-free at 1 kHz.
LOOP_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10
)
EVENT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Event topics (a node's status, the controller's followed trajectories): a late subscriber
gets the last message."""


def _events_executor() -> Any:
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


# Never MultiThreadedExecutor: with this rclpy a 1 kHz loop collapses to ~50 Hz (DESIGN.md 4).
EXECUTORS: dict[str, Callable[[], Any]] = {
    "single": SingleThreadedExecutor,
    "events": _events_executor,
}

_KIND_TYPE = {
    "vector": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "float": ParameterType.PARAMETER_DOUBLE,
    "bool": ParameterType.PARAMETER_BOOL,
    "choice": ParameterType.PARAMETER_STRING,
}


def descriptor(
    description: str,
    type_: int,
    *,
    read_only: bool = False,
    constraints: str = "",
    low: float | None = None,
    high: float | None = None,
    dynamic_typing: bool = False,
) -> ParameterDescriptor:
    """A ParameterDescriptor; ``low``/``high`` give a FloatingPointRange (doubles only);
    ``dynamic_typing`` lets a parameter take values of more than one type (a number or a
    list of numbers)."""
    d = ParameterDescriptor(
        description=description,
        type=type_,
        read_only=read_only,
        additional_constraints=constraints,
        dynamic_typing=dynamic_typing,
    )
    if low is not None and high is not None:
        d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    return d


def spec_descriptor(spec: ParamSpec, n_joints: int = DEFAULT_N_JOINTS) -> ParameterDescriptor:
    """Descriptor of a law parameter, generated from its :class:`ParamSpec` (one schema).

    Open bounds cannot be expressed by FloatingPointRange (it is inclusive), so the range is
    stated in ``additional_constraints`` and enforced by the node's set-parameters callback.
    """
    unit = f" [{spec.unit}]" if spec.unit else ""
    return descriptor(
        spec.description + unit,
        _KIND_TYPE[spec.kind],
        constraints=f"allowed: {spec.allowed(n_joints)}",
    )


def optional_value(node: Node, name: str) -> Any:
    """A parameter's value as plain Python (:func:`param_value`), or None when it was declared
    without a default (``declare_parameter(name, Parameter.Type.X)``) and not set."""
    try:
        return param_value(node.get_parameter(name).value)
    except ParameterUninitializedException:
        return None


def param_value(value: Any) -> Any:
    """A parameter value as plain Python (rclpy gives double arrays as ``array.array``)."""
    if isinstance(value, array.array):
        return list(value)
    return value


class SourceWatch:
    """``exclusive_inputs``: whether more than one live publisher feeds one input topic.

    Two conditions, both needed: the ROS graph lists more than one publisher of the topic, and
    the messages show two streams. The graph alone is not enough: a publisher killed with
    SIGKILL stays in the graph until its DDS participant's lease expires (19.8 s measured with
    these Fast DDS wheels), so a plant restarted after a crash would look like a second source
    for 20 s. Each publisher numbers its messages (``publication_sequence_number`` of the
    message info); one stream only goes back once, when its publisher restarts, while two
    interleaved streams go back again and again. :meth:`note` takes the message info of every
    message; the fault is on while the graph has several publishers and the numbers went back
    at least twice within ``window_s``. Without sequence numbers (the rmw gives none, or the
    node runs the events executor, whose callbacks with message info fail with "null argument
    to internal routine" in these rclpy 7.1.6 wheels) a node whose messages carry their own
    order (the controller: the states' stamps) passes it to :meth:`note_order`, which counts
    the same way (a key that goes back; a repeated key, a re-sent state, does not); otherwise
    the graph decides alone, once messages arrive: then a killed peer's ghost counts as a
    source until its DDS lease expires (2 s with the nodes' shipped Fast DDS profile,
    config/dds/fast_discovery.xml; Fast DDS's default 20 s otherwise).

    rclpy has no graph-change callback, so :meth:`check` is called from a timer; it costs one
    rcl graph query (``count_publishers``). A publisher's node name can be discovered after the
    publisher (rmw reports ``_NODE_NAME_UNKNOWN_`` meanwhile): the names are re-read until they
    are known or ``name_wait_s`` has passed. :meth:`check` returns ``"began"`` when the fault
    begins, ``"named"`` once, when the names are known (the moment to log them), ``"ended"``
    when the topic is down to one stream, else None.
    """

    UNKNOWN = "_NODE_NAME_UNKNOWN_"

    def __init__(
        self, node: Node, topic: str, window_s: float = 1.0, name_wait_s: float = 1.0
    ) -> None:
        self.node, self.topic = node, node.resolve_topic_name(topic)  # in the node's namespace
        self.window_ns = int(window_s * 1e9)
        self.name_wait_ns = int(name_wait_s * 1e9)
        self.sources: list[str] = []  # the publishers' nodes while the fault is on
        self.remaining: list[str] = []  # the publishers left when it ended
        self._named = False
        self._since = 0
        self._last_seq: int | None = None
        self._noted = 0  # messages seen
        self._has_seq = False
        self._last_key: int | None = None
        self._has_order = False
        self._backs: deque[int] = deque(maxlen=2)  # times the sequence number went back

    @property
    def active(self) -> bool:
        return bool(self.sources)

    def note(self, info: Mapping[str, Any] | None) -> None:
        """The message info of one received message (rclpy's ``WithMessageInfo`` callback), or
        None where the executor gives none (:meth:`subscribe`)."""
        self._noted += 1
        seq = None if info is None else info.get("publication_sequence_number")
        if seq is None:
            return
        self._has_seq = True
        if self._last_seq is not None and seq <= self._last_seq:
            self._backs.append(time.monotonic_ns())
        self._last_seq = seq

    def note_order(self, key: int) -> None:
        """The order key of one received message (a state's stamp), used where the executor
        gives no sequence numbers: a key below the last one is a stream going back."""
        if self._has_seq:
            return
        self._has_order = True
        if self._last_key is not None and key < self._last_key:
            self._backs.append(time.monotonic_ns())
        self._last_key = key

    def callback(self, on_message: Callable[[Any], None], executor: str) -> Callable[..., None]:
        """The subscription callback for ``on_message`` that notes each message's info first
        (a callback rclpy calls with the message info, except on the events executor)."""
        if executor == "events":

            def counted(msg: Any) -> None:
                self.note(None)
                on_message(msg)

            return counted

        def with_info(msg: Any, info: Any) -> None:
            self.note(info)
            on_message(msg)

        return with_info

    def _interleaved(self) -> bool:
        if not self._has_seq and not self._has_order:
            return self._noted > 0  # no sequence numbers, no order: the graph decides
        return len(self._backs) == 2 and time.monotonic_ns() - self._backs[0] <= self.window_ns

    def check(self) -> str | None:
        several = self.node.count_publishers(self.topic) > 1 and self._interleaved()
        if not several:
            if not self.sources:
                return None
            self.sources = []
            self.remaining = self._names()
            return "ended"
        event = None
        if not self.sources:
            self._named, self._since, event = False, time.monotonic_ns(), "began"
        if not self._named:
            self.sources = self._names()
            known = not any(self.UNKNOWN in s for s in self.sources)
            if event is None and (known or time.monotonic_ns() - self._since > self.name_wait_ns):
                self._named, event = True, "named"
        return event

    def _names(self) -> list[str]:
        infos = self.node.get_publishers_info_by_topic(self.topic)
        return [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos]


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time to integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_to_stamp(ns: int, stamp: Any) -> Any:
    """Fill builtin_interfaces/Time ``stamp`` from integer nanoseconds; returns it."""
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
    return stamp


class LogThrottle:
    """At most one log line per ``period_s`` and key, decided before the logger is called.

    rclpy's own ``throttle_duration_sec`` finds its caller with ``inspect`` on every call,
    throttled or not: 1.4 ms a call measured here, which a 1 kHz stream of bad messages would
    pay on every message (the loop falls behind exactly when inputs are bad). This costs a
    dictionary lookup.
    """

    def __init__(self, period_s: float = 1.0) -> None:
        self.period_ns = round(period_s * 1e9)
        self._last: dict[str, int] = {}

    def __call__(self, key: str) -> bool:
        """Whether a line for ``key`` may be logged now (and, if so, that one was)."""
        now = time.monotonic_ns()
        last = self._last.get(key)
        if last is not None and now - last < self.period_ns:
            return False
        self._last[key] = now
        return True


def _flatten(params: Any, prefix: str = "") -> Iterator[str]:
    """Parameter names of a ``ros__parameters`` mapping (nested keys joined by dots)."""
    if isinstance(params, dict):
        for key, value in params.items():
            yield from _flatten(value, f"{prefix}{key}.")
    else:
        yield prefix[:-1]


def _file_sections(doc: Any, node: Node) -> Iterator[Any]:
    """The sections of a parameter file that apply to ``node`` (rcl's matching:
    :func:`~tde_control.control.parameters.section_applies`)."""
    for key in applying_sections(doc, node.get_fully_qualified_name()):
        if isinstance(doc[key], dict):
            yield doc[key].get("ros__parameters", {})


def overridden_names(node: Node, args: Sequence[str]) -> list[tuple[str, str]]:
    """(name, source) of every parameter that ``args`` (the process's command line) sets for
    ``node``: ``-p``/``--param`` items and the entries of ``--params-file`` files.
    ConfigError for a parameter file none of whose sections applies to the node."""
    out: list[tuple[str, str]] = []
    in_ros = False
    items = list(args)
    for i, arg in enumerate(items):
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg in ("-p", "--param") and i + 1 < len(items):
            assignment = items[i + 1].split(":=", 1)[0]
            target, _, name = assignment.rpartition(":")
            if not target or target == node.get_name():
                out.append((name, f"-p {items[i + 1]}"))
        elif in_ros and arg == "--params-file" and i + 1 < len(items):
            try:
                doc = yaml.safe_load(Path(items[i + 1]).read_text())
            except (OSError, yaml.YAMLError):
                continue  # rcl reports an unreadable file itself
            full_name = node.get_fully_qualified_name()
            if isinstance(doc, dict) and not applying_sections(doc, full_name):
                raise ConfigError(no_section_message(items[i + 1], doc, [full_name]))
            for section in _file_sections(doc, node):
                out += [(name, f"--params-file {items[i + 1]}") for name in _flatten(section)]
    return out


def check_overrides(node: Node, args: Sequence[str]) -> None:
    """ConfigError naming the first parameter set on the command line (``-p``,
    ``--params-file``) that ``node`` does not declare, with the closest declared name: rclpy
    ignores such an override silently, so a misspelled gain would run with its default."""
    declared = set(node.list_parameters([], 0).names)
    for name, source in overridden_names(node, args):
        if name in declared or name.startswith("qos_overrides."):
            continue
        match = difflib.get_close_matches(name, sorted(declared), n=1)
        hint = f"; did you mean {match[0]!r}?" if match else ""
        raise ConfigError(f"{name!r} ({source}) is not a parameter of {node.get_name()}{hint}")


def declare_process_parameters(node: Node) -> None:
    """``cpu_affinity`` and ``realtime_priority``: where and how the node's process is
    scheduled (every node; docs/deployment.md)."""
    node.declare_parameter("cpu_affinity", Parameter.Type.INTEGER_ARRAY, descriptor(
        "CPUs the process runs on (os.sched_setaffinity, every thread); unset: any",
        ParameterType.PARAMETER_INTEGER_ARRAY, read_only=True,
    ))  # fmt: skip
    node.declare_parameter("realtime_priority", 0, descriptor(
        "SCHED_FIFO priority of every thread of the process (needs root or CAP_SYS_NICE / an "
        "rtprio limit); 0: the normal scheduler", ParameterType.PARAMETER_INTEGER,
        read_only=True, constraints="0 or 1-99",
    ))  # fmt: skip


def apply_process_parameters(node: Node) -> None:
    """Pin and prioritise every thread of this process (the executor's and the middleware's:
    rmw's receive threads deliver the loop's messages) as the node's ``cpu_affinity`` and
    ``realtime_priority`` say, and log what was done. ConfigError for a CPU that does not
    exist, a priority out of range or one the system does not permit."""
    cpus = optional_value(node, "cpu_affinity")
    priority = node.get_parameter("realtime_priority").value
    available = os.sched_getaffinity(0)
    if cpus is not None and (not cpus or not set(cpus) <= available):
        raise ConfigError(
            f"cpu_affinity = {cpus!r}: allowed values are CPUs of {sorted(available)}"
        )
    low, high = (os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO))
    if priority != 0 and not low <= priority <= high:
        raise ConfigError(
            f"realtime_priority = {priority}: allowed values are 0 (normal) or {low}-{high}"
        )
    threads = [int(t) for t in os.listdir("/proc/self/task")]
    try:
        for tid in threads:
            if cpus is not None:
                os.sched_setaffinity(tid, cpus)
            if priority:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError as err:
        raise ConfigError(
            f"realtime_priority = {priority}: SCHED_FIFO not permitted ({err.strerror}; needs "
            "root, CAP_SYS_NICE or an rtprio limit: docs/deployment.md)"
        ) from None
    done = [f"CPUs {sorted(cpus)}" if cpus is not None else "",
            f"SCHED_FIFO priority {priority}" if priority else ""]  # fmt: skip
    if any(done):
        node.get_logger().info(
            f"process scheduling: {', '.join(d for d in done if d)} ({len(threads)} threads)"
        )


PARENT_PID_ENV = "TDE_CONTROL_PARENT_PID"
"""Set by :func:`~tde_control.nodes.demo.start_node` to its own process id: the node then ends
with that process (:func:`end_with_parent`)."""

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def end_with_parent(name: str) -> bool:
    """Ask Linux to send this process SIGTERM when the process that started it ends, if
    :data:`PARENT_PID_ENV` names that process; False (and one stderr line for node ``name``)
    when it has ended already.

    A node started by ``tde demo``, a test or a benchmark then stops as on Ctrl-C (the recorder
    closes its bag) when that parent is killed, instead of running on as an orphan. Linux sends
    the signal when the *thread* that started the node ends, so a caller starts nodes from a
    thread that outlives them. Without the variable (``ros2 run``, a launch file) or off Linux
    nothing changes.
    """
    expected = os.environ.get(PARENT_PID_ENV, "")
    if not expected.isdigit() or not sys.platform.startswith("linux"):
        return True
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        return True  # not granted: the node runs as before
    if os.getppid() == int(expected):
        return True
    print(f"[{name}] the process that started it has ended: not starting", file=sys.stderr)
    return False


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Build the node from ``factory`` and spin it; returns the process exit status.

    The node may define ``finished`` (an rclpy Future) to end the spin by itself,
    ``executor_name`` (a key of :data:`EXECUTORS`), ``start()``: called once every
    parameter is declared (the process's too) and the command line checked, before the first
    spin (the controller's autostart), and ``finish(spin_once)``: called when the spin ended
    (a signal, ``finished``), with a function that spins once for at most its argument in s
    (the controller sends a running goal's result). A node whose starting process
    (:data:`PARENT_PID_ENV`) has already ended exits 0 at once.
    """
    if not end_with_parent(_node_name(factory)):
        return 0
    try:
        rclpy.init(
            args=list(args) if args is not None else None,
            signal_handler_options=SignalHandlerOptions.NO,  # stop_on_signals instead
        )
    except Exception as err:  # rclpy raises RCLError (not public) for malformed --ros-args
        print(f"[{_node_name(factory)}] configuration error: invalid ROS arguments: "
              f"{_one_line(err)}", file=sys.stderr)  # fmt: skip
        return 2
    node = None
    status = 0
    with stop_on_signals() as stop:
        try:
            node = factory()
            declare_process_parameters(node)
            check_overrides(node, sys.argv if args is None else args)
            apply_process_parameters(node)
            if hasattr(node, "start"):
                node.start()
            executor = EXECUTORS[getattr(node, "executor_name", "single")]()
            executor.add_node(node)
            # What start-up allocated (modules, messages, the law's buffers) is never freed:
            # out of the cyclic collector's generations, whose passes over it would otherwise
            # land in the 1 kHz path (issue 22).
            gc.collect()
            gc.freeze()
            _spin(executor, node.context, getattr(node, "finished", None), stop)
            if hasattr(node, "finish") and node.context.ok():
                node.finish(lambda timeout: executor.spin_once(timeout_sec=timeout))
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except (ConfigError, ParameterException, InvalidParameterTypeException,
                InvalidParameterValueException) as err:  # fmt: skip
            print(f"[{_node_name(factory)}] configuration error: {_one_line(err)}",
                  file=sys.stderr)  # fmt: skip
            status = 2
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
            # The interpreter must not be finalised while numba loads in its thread: wait for
            # it a little; if it is still loading (a cold cache under load: seen to outlast
            # 20 s), end the process without finalising (everything is closed and flushed).
            if not wait_for_kernels(KERNEL_WAIT_S) and compiling_in_background():
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(status)
    return status


@contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An event that SIGINT and SIGTERM set (instead of shutting the context down); the
    previous handlers are restored on exit. For nodes initialised with
    ``SignalHandlerOptions.NO``."""
    stop = threading.Event()

    def on_signal(_signum: int, _frame: Any) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


KERNEL_WAIT_S = 3.0  # s a stopping node waits for the background compile before os._exit
SPIN_PERIOD_S = 0.1  # longest wait of one spin_once: bounds the reaction to a shutdown


def _spin(executor: Any, context: Any, finished: Any | None, stop: threading.Event) -> None:
    """Spin until ``stop`` is set, the context shuts down or ``finished`` (an rclpy Future) is
    done.

    A loop of ``spin_once`` for every executor: ``EventsExecutor.spin()`` of these rclpy 7.1.6
    wheels runs no callback at all and ignores SIGINT, and its ``spin_until_future_complete``
    without a timeout does the same, while its ``spin_once`` works (test/ros/test_executors.py).
    For the SingleThreadedExecutor this is what its ``spin()`` does.
    """
    while context.ok() and not stop.is_set() and not (finished is not None and finished.done()):
        executor.spin_once(timeout_sec=SPIN_PERIOD_S)


def _node_name(factory: Callable[[], Node]) -> str:
    return getattr(factory, "node_name", getattr(factory, "__name__", "node"))


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())
