"""The ``recorder`` node: records the loop's topics into a rosbag2-compatible MCAP bag.

``ros2 run tde_control recorder --ros-args -p output:=runs/my_run``
(here: ``python -m tde_control.nodes.recorder --ros-args -p output:=runs/my_run``)

The bag has the layout of Jazzy's ``ros2 bag record -s mcap`` (:mod:`tde_control.bags`,
``docs/recording.md``). For every topic of the ``topics`` parameter the node waits until a
publisher appears (discovery timer, every 0.5 s), takes the type, the offered QoS profiles and
the type hash from ``get_publishers_info_by_topic``, adds the topic to the bag and subscribes
with ``raw=True``: the serialized CDR bytes go to the file untouched (no deserialization). The
subscription QoS is adapted to the publishers as rosbag2 does (``Rosbag2QoS::
adapt_request_to_offers``): reliable only if every publisher is reliable, transient-local only
if every publisher is, history keep-last with a deep queue so that a slow moment of this
process does not lose messages. The log time of a message is the node clock when it is taken
(``use_sim_time`` works as in rosbag2).

``custom_data`` holds the controller's law, the parameters of that law and the package version,
read from the ``controller_node`` through its parameter services when it appears and refreshed
before the bag is closed; without a controller it is ``controller: unknown``.

SIGINT and SIGTERM end the recording cleanly: rclpy's own signal handlers are disabled, the
handler only sets a flag, and the node then drains the messages already queued, refreshes
``custom_data`` and closes the bag (metadata record, summary, ``metadata.yaml``). A bad
parameter or an output directory that exists or cannot be created is one log line and exit
status 2.

A crash (SIGKILL, the OOM killer) loses at most ``max_chunk_interval`` (default 0.5 s of wall
time) of messages: a chunk is closed when it reaches 768 KiB or that long after its first
message, whichever comes first, and every closed chunk is already with the OS; ``tde bag
reindex`` then rebuilds the bag from its complete chunks. ``fsync_interval`` (off by default)
also forces them to the disk against power loss.

Disk space: the recorder keeps ``min_free_space_mb`` free on the output's file system. Below it
at start-up it exits with one line and status 2, before creating anything; when free space falls
below it during the recording (checked every 100 messages), it stops recording, closes the bag
(valid, with everything written so far) and exits with status 1. A write that fails anyway
(``ENOSPC`` with the check disabled, another process filling the disk) is logged, the bag is
closed as far as the disk allows and the exit status is 1; the bag's complete chunks then stay
readable and ``tde bag reindex`` rebuilds its index once there is room (docs/reliability.md).
"""

from __future__ import annotations

import importlib
import shutil
import sys
import threading
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.topic_endpoint_info import TopicEndpointInfo

from tde_control import __version__
from tde_control.bags import (
    BagError,
    BagWriter,
    MessageDefinitionError,
    QosProfile,
    format_custom_data_value,
)
from tde_control.errors import ConfigError
from tde_control.nodes.common import (
    apply_process_parameters,
    check_overrides,
    declare_process_parameters,
    descriptor,
    end_with_parent,
    stop_on_signals,
)

__all__ = [
    "DEFAULT_TOPICS",
    "DiskSpaceError",
    "RecorderNode",
    "default_output",
    "free_space",
    "main",
    "subscription_qos",
]

DEFAULT_TOPICS = (
    "joint_states",
    "effort_controller/commands",
    "controller/reference",
    "controller/joint_trajectory",
    "controller/active_trajectory",
    "controller/trajectory_status",
    "plant/status",
    "/diagnostics",
    "/clock",
)
"""The loop's topics (DESIGN.md section 4): relative ones in the recorder's namespace (the
loop's, ``-r __ns:=/left``), ``/diagnostics`` and ``/clock`` global. The trajectories the
controller received, those it followed (what replay needs) and its trajectory events are
recorded when they are published (docs/trajectories.md); the plant's status tells the
analysis how many states a late start missed."""

DISCOVERY_PERIOD_S = 0.5
SUBSCRIPTION_DEPTH = 1000  # ~1 s of a 1 kHz topic: the DDS reader acks, so publishers never drop
DRAIN_IDLE_S = 0.1  # on shutdown: stop draining after this long without a message ...
DRAIN_MAX_S = 1.0  # ... or after this long in any case (publishers that never stop)
PARAMS_TIMEOUT_S = 1.5  # refresh of custom_data before closing
SPIN_PERIOD_S = 0.05  # latency of the reaction to a signal
SPACE_CHECK_MESSAGES = 100  # free space is checked every this many messages (~2 us a statvfs)


def default_output(now: datetime | None = None) -> str:
    """``runs/rosbag2_YYYY_MM_DD-HH_MM_SS`` in UTC (rosbag2's naming, UTC instead of local)."""
    now = now or datetime.now(UTC)
    return str(Path("runs") / now.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))


def subscription_qos(offers: Sequence[QoSProfile]) -> QoSProfile:
    """QoS that matches every offered profile (rosbag2's ``adapt_request_to_offers``).

    Reliable only if all publishers are reliable (a reliable reader never matches a best-effort
    writer), transient-local only if all are; keep-last with :data:`SUBSCRIPTION_DEPTH`.
    """
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=SUBSCRIPTION_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def _offered(profile: QoSProfile) -> QosProfile:
    """An rclpy QoS profile (as discovered) in the bag writer's plain form."""
    return QosProfile(
        history=profile.history.short_key,
        depth=int(profile.depth),
        reliability=profile.reliability.short_key,
        durability=profile.durability.short_key,
        deadline_ns=profile.deadline.nanoseconds,
        lifespan_ns=profile.lifespan.nanoseconds,
        liveliness=profile.liveliness.short_key,
        liveliness_lease_duration_ns=profile.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _message_class(type_name: str) -> Any:
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _make_executor() -> Any:
    """EventsExecutor (5x cheaper per message here), else SingleThreadedExecutor.

    Never MultiThreadedExecutor (DESIGN.md section 4).
    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:  # older rclpy
        return SingleThreadedExecutor()
    return EventsExecutor()


class _ControllerParams:
    """Reads the law and its parameters from the controller node's parameter services.

    A small state machine driven by future callbacks: ``controller`` -> list ``<law>.*`` ->
    get their values. :attr:`result` holds the last complete reading.
    """

    def __init__(self, node: Node, remote: str) -> None:
        self._client = AsyncParameterClient(node, remote)
        self._remote = remote
        self._logger = node.get_logger()
        self.busy = False
        self.generation = 0  # completed readings
        self.result: dict[str, str] | None = None
        self._law = ""
        self._names: list[str] = []
        self._started = 0.0

    def ready(self) -> bool:
        return self._client.services_are_ready()

    def start(self) -> None:
        """Begin a reading, unless one is in flight (a reply lost for 5 s is given up)."""
        if self.busy and time.monotonic() - self._started < 5.0:
            return
        self.busy = True
        self._started = time.monotonic()
        self._client.get_parameters(["controller"], callback=self._on_law)

    def _failed(self, what: str, future: Future) -> bool:
        if future.exception() is None and future.result() is not None:
            return False
        self.busy = False
        self._logger.warning(
            f"could not read the parameters of '{self._remote}' ({what}): {future.exception()}"
        )
        return True

    def _on_law(self, future: Future) -> None:
        if self._failed("controller", future):
            return
        values = future.result().values
        law = parameter_value_to_python(values[0]) if values else None
        if not isinstance(law, str) or not law:
            self._law, self._names = "unknown", []
            self._finish([])
            return
        self._law = law
        self._client.list_parameters(prefixes=[law], depth=0, callback=self._on_names)

    def _on_names(self, future: Future) -> None:
        if self._failed("list_parameters", future):
            return
        names = future.result().result.names
        self._names = sorted(n for n in names if n.startswith(self._law + "."))
        if not self._names:
            self._finish([])
            return
        self._client.get_parameters(self._names, callback=self._on_values)

    def _on_values(self, future: Future) -> None:
        if not self._failed("get_parameters", future):
            self._finish(future.result().values)

    def _finish(self, values: Sequence[Any]) -> None:
        data = {"controller": self._law}
        for name, value in zip(self._names, values, strict=False):
            data[name] = format_custom_data_value(parameter_value_to_python(value))
        self.result = data
        self.busy = False
        self.generation += 1


class RecorderNode(Node):
    """Records raw messages of the configured topics into one :class:`BagWriter` bag.

    Raises
    ------
    ConfigError
        A parameter is invalid.
    BagError
        The output exists (:class:`~tde_control.bags.BagExistsError`) or cannot be
        written (:class:`~tde_control.bags.BagNotWritableError`).
    """

    node_name = "recorder"

    def __init__(self, args: Sequence[str] = ()) -> None:
        super().__init__(self.node_name)
        output = self.declare_parameter(
            "output", "",
            ParameterDescriptor(
                description="bag directory to create (must not exist); empty: "
                "runs/rosbag2_<UTC date-time>",
                type=ParameterType.PARAMETER_STRING, read_only=True,
            ),
        ).value  # fmt: skip
        topics = self.declare_parameter(
            "topics", list(DEFAULT_TOPICS),
            ParameterDescriptor(
                description="topics to record; each is subscribed once a publisher appears",
                type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            ),
        ).value  # fmt: skip
        controller = self.declare_parameter(
            "controller_node", "controller",
            ParameterDescriptor(
                description="node whose law and gains are stored in the bag's custom_data",
                type=ParameterType.PARAMETER_STRING, read_only=True,
            ),
        ).value  # fmt: skip
        min_free_mb = self.declare_parameter(
            "min_free_space_mb", 64.0,
            descriptor(
                "free space (MiB) to keep on the output's file system: needed at start-up, and "
                "the recording is ended (bag closed) when free space falls below it; 0 disables",
                ParameterType.PARAMETER_DOUBLE, read_only=True, low=0.0, high=1e7,
            ),
        ).value  # fmt: skip
        max_chunk_interval = self.declare_parameter(
            "max_chunk_interval", 0.5,
            descriptor(
                "close a chunk at the latest this long (s, wall clock) after its first message, "
                "so a kill loses at most that much; 0: at the chunk size (768 KiB) only",
                ParameterType.PARAMETER_DOUBLE, read_only=True, low=0.0, high=3600.0,
            ),
        ).value  # fmt: skip
        fsync_interval = self.declare_parameter(
            "fsync_interval", 0.0,
            descriptor(
                "also fsync the bag after a chunk when the last fsync is this old (s): against "
                "power loss, at the cost of disk flushes; 0: only at the end",
                ParameterType.PARAMETER_DOUBLE, read_only=True, low=0.0, high=3600.0,
            ),
        ).value  # fmt: skip
        declare_process_parameters(self)
        check_overrides(self, args)  # a misspelled parameter: exit 2 before anything is written
        apply_process_parameters(self)
        self._topics = [  # `topics:=[]` gives None; relative names in the node's namespace
            self._resolve(t) for t in _validate_topics(list(topics or []))
        ]
        if not isinstance(controller, str) or not controller:
            raise ConfigError(f"controller_node {controller!r} must be a non-empty node name")
        self._output = output or default_output()
        self._min_free_bytes = int(min_free_mb * 2**20)
        free = free_space(self._output)
        if free < self._min_free_bytes:
            raise ConfigError(
                f"output {self._output}: {free / 2**20:.1f} MiB free on its file system, "
                f"below min_free_space_mb {min_free_mb:g}"
            )

        self._base_custom_data = {"tde_control_version": __version__}
        self._bag = BagWriter(
            self._output,
            custom_data={"controller": "unknown", **self._base_custom_data},
            max_chunk_interval_ns=round(max_chunk_interval * 1e9),
            fsync_interval_ns=round(fsync_interval * 1e9),
        )
        self._recording: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._controller = _ControllerParams(self, controller)
        self._applied_generation = 0
        self._finalized = False
        self._unchecked = 0  # messages written since the last free-space check
        self.failure: BaseException | None = None
        self._discovery = self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        if max_chunk_interval > 0:  # a quiet topic must not keep a chunk open
            self.create_timer(max(0.01, max_chunk_interval / 5), self._flush_if_due)
        self.get_logger().info(
            f"recording {', '.join(self._topics)} to {Path(self._output).resolve()}"
        )

    def _resolve(self, topic: str) -> str:
        """``topic`` with the node's namespace (ConfigError for a name ROS refuses)."""
        try:
            return self.resolve_topic_name(topic)
        except RuntimeError as err:  # rclpy's RCLError for a name rcl refuses
            why = str(err).split(", at ")[0]
            raise ConfigError(f"topics: {topic!r} is not a valid topic name ({why})") from None

    @property
    def bag(self) -> BagWriter:
        return self._bag

    # ----------------------------------------------------------------------------------------
    # Discovery and subscription

    def _discover(self) -> None:
        for topic in self._topics:
            if topic not in self._recording and topic not in self._skipped:
                infos = self.get_publishers_info_by_topic(topic)
                if infos:
                    self._subscribe(topic, infos)
        ctl = self._controller
        if ctl.result is None and ctl.ready():
            ctl.start()
        self._apply_params()

    def _subscribe(self, topic: str, infos: list[TopicEndpointInfo]) -> None:
        type_name = infos[0].topic_type
        others = sorted({i.topic_type for i in infos} - {type_name})
        if others:
            self.get_logger().warning(
                f"{topic} has publishers of several types; recording {type_name}, not {others}"
            )
        infos = [i for i in infos if i.topic_type == type_name]
        try:
            msg_class = _message_class(type_name)
        except (ImportError, AttributeError, ValueError) as err:
            self._skip(topic, f"type {type_name} is not installed ({err})")
            return
        type_hash = str(infos[0].topic_type_hash)
        try:
            self._bag.add_topic(
                topic,
                type_name,
                offered_qos_profiles=[_offered(i.qos_profile) for i in infos],
                type_hash=None if type_hash == "INVALID" else type_hash,
            )
        except (MessageDefinitionError, ConfigError) as err:
            self._skip(topic, str(err))
            return
        qos = subscription_qos([i.qos_profile for i in infos])
        self._recording[topic] = self.create_subscription(
            msg_class, topic, self._writer_for(topic), qos, raw=True
        )
        self.get_logger().info(
            f"subscribed to {topic} [{type_name}], {qos.reliability.short_key}, "
            f"{len(infos)} publisher(s)"
        )

    def _check_space(self) -> None:
        """End the recording (``failure``) when free space fell below ``min_free_space_mb``."""
        if self._min_free_bytes <= 0 or self.failure is not None:
            return
        free = free_space(self._bag.path)
        if free < self._min_free_bytes:
            self.failure = DiskSpaceError(
                f"{free / 2**20:.1f} MiB free on the file system of {self._bag.path}, below "
                f"min_free_space_mb {self._min_free_bytes / 2**20:g}: recording stopped"
            )
            self.get_logger().fatal(str(self.failure))

    def _skip(self, topic: str, reason: str) -> None:
        self._skipped.add(topic)
        self.get_logger().error(f"not recording {topic}: {reason}")

    def _flush_if_due(self) -> None:
        try:
            self._bag.flush_if_due()
        except (OSError, BagError) as err:
            self._fail(err)

    def _fail(self, err: BaseException) -> None:
        if self.failure is None:
            self.failure = err
            self.get_logger().fatal(f"cannot write to the bag: {err}")

    def _writer_for(self, topic: str) -> Callable[[bytes], None]:
        write = self._bag.write
        clock = self.get_clock()

        def on_message(data: bytes) -> None:
            try:
                write(topic, data, clock.now().nanoseconds)
                self._unchecked += 1
                if self._unchecked >= SPACE_CHECK_MESSAGES:
                    self._unchecked = 0
                    self._check_space()
            except (OSError, BagError) as err:
                self._fail(err)

        return on_message

    # ----------------------------------------------------------------------------------------
    # custom_data

    def _apply_params(self) -> None:
        if self._controller.generation != self._applied_generation and self._controller.result:
            self._applied_generation = self._controller.generation
            self._bag.set_custom_data({**self._controller.result, **self._base_custom_data})

    def _refresh_params(self, executor: Any, timeout_s: float) -> None:
        """Read the controller's parameters again (before closing), spinning until done."""
        ctl = self._controller
        if not ctl.ready():
            return  # gone (or never there): keep the last reading
        deadline = time.monotonic() + timeout_s
        while ctl.busy and time.monotonic() < deadline:  # a reading started earlier: finish it
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        target = ctl.generation + 1
        ctl.start()
        while ctl.generation < target and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        self._apply_params()

    # ----------------------------------------------------------------------------------------
    # Shutdown

    def finalize(self, executor: Any | None) -> None:
        """Drain queued messages, refresh custom_data, close the bag. Idempotent.

        With ``executor`` None (or the context already shut down) the bag is only closed.
        """
        if self._finalized:
            return
        self._finalized = True
        self._discovery.cancel()
        if executor is not None and self.context.ok():
            if self.failure is None:  # after a write error or low disk space: write no more
                self._drain(executor)
            self._refresh_params(executor, PARAMS_TIMEOUT_S)
        for sub in self._recording.values():
            self.destroy_subscription(sub)
        self._recording.clear()
        self._bag.close()
        counts = ", ".join(f"{t}: {n}" for t, n in self._bag.message_counts.items())
        self.get_logger().info(
            f"bag closed: {self._bag.path.resolve()} ({self._bag.message_count} messages"
            f"{'; ' + counts if counts else ''}); cpu_s={time.process_time():.3f}"
        )

    def _drain(self, executor: Any) -> None:
        start = last_change = time.monotonic()
        count = self._bag.message_count
        while True:
            executor.spin_once(timeout_sec=DRAIN_IDLE_S / 5)
            now = time.monotonic()
            if self._bag.message_count != count:
                count = self._bag.message_count
                last_change = now
            if now - last_change >= DRAIN_IDLE_S or now - start >= DRAIN_MAX_S:
                return


class DiskSpaceError(BagError):
    """Free space on the bag's file system fell below ``min_free_space_mb``."""


def free_space(path: str | Path) -> int:
    """Free bytes (for this user) on the file system of ``path`` or its nearest existing
    ancestor (the output directory does not exist before the bag is created)."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return shutil.disk_usage(p).free


def _validate_topics(topics: list[Any]) -> list[str]:
    if not topics:
        raise ConfigError("topics is empty: give at least one topic to record")
    out: list[str] = []
    for t in topics:
        if not isinstance(t, str) or not t.strip("/") or t.startswith("~") or " " in t:
            raise ConfigError(
                f"topics: {t!r} is not a topic name (absolute like /clock, or relative to the "
                "namespace like joint_states)"
            )
        if t not in out:
            out.append(t)
    return out


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


def main(args: Sequence[str] | None = None) -> int:
    """Run the recorder until SIGINT or SIGTERM; returns the exit status.

    0: recorded and closed; 1: writing the bag failed; 2: configuration error (bad parameter,
    output that exists or cannot be created), reported as one log line. Started by a process
    that has already ended (:func:`~tde_control.nodes.common.end_with_parent`): 0 at once.
    """
    if not end_with_parent("recorder"):
        return 0
    rclpy.init(
        args=list(args) if args is not None else None,
        signal_handler_options=SignalHandlerOptions.NO,  # our handler finalises the bag first
    )
    with stop_on_signals() as stop:
        return _record(stop, args)


def _record(stop: threading.Event, args: Sequence[str] | None = None) -> int:
    """Build the recorder, record until ``stop`` (or a failure), finalise; the exit status."""
    node: RecorderNode | None = None
    status = 0
    try:
        try:
            node = RecorderNode(sys.argv if args is None else args)
        except (ConfigError, BagError, ParameterException, InvalidParameterTypeException,
                InvalidParameterValueException) as err:  # fmt: skip
            rclpy.logging.get_logger("recorder").fatal(f"configuration error: {_one_line(err)}")
            return 2
        executor = _make_executor()
        executor.add_node(node)
        while not stop.is_set() and node.failure is None and node.context.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        node.finalize(executor)
        status = 1 if node.failure is not None else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BagError as err:  # closing failed (disk full, file removed)
        rclpy.logging.get_logger("recorder").fatal(_one_line(err))
        status = 1
    finally:
        if node is not None:
            try:
                node.finalize(None)  # no-op after a clean finalize; closes the bag otherwise
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
