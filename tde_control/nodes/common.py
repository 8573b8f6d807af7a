"""What every node of the project shares: the ``main()`` shape, QoS, executors, parameters.

The ``main()`` shape follows ros2/demos ``demo_nodes_py`` (jazzy): init, build and spin inside
``try``, Ctrl-C and external shutdown are normal exits, the node is destroyed and
``try_shutdown()`` is called in ``finally``. A configuration error (bad parameter value, unknown
law name, unwritable output) is one log line and exit status 2 (STYLE.md point 8).
"""

from __future__ import annotations

import array
import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from tde_control.control.parameters import ParamSpec
from tde_control.errors import ConfigError

__all__ = [
    "EXECUTORS",
    "LOOP_QOS",
    "descriptor",
    "ns_to_stamp",
    "param_value",
    "run_node",
    "spec_descriptor",
    "stamp_to_ns",
]

# The control loop's QoS (DESIGN.md 4): reliable, keep last 10 — measured loss-free at 1 kHz.
LOOP_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10
)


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
) -> ParameterDescriptor:
    """A ParameterDescriptor; ``low``/``high`` give a FloatingPointRange (doubles only)."""
    d = ParameterDescriptor(
        description=description,
        type=type_,
        read_only=read_only,
        additional_constraints=constraints,
    )
    if low is not None and high is not None:
        d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    return d


def spec_descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Descriptor of a law parameter, generated from its :class:`ParamSpec` (one schema).

    Open bounds cannot be expressed by FloatingPointRange (it is inclusive), so the range is
    stated in ``additional_constraints`` and enforced by the node's set-parameters callback.
    """
    unit = f" [{spec.unit}]" if spec.unit else ""
    return descriptor(
        spec.description + unit,
        _KIND_TYPE[spec.kind],
        constraints=f"allowed: {spec.allowed()}",
    )


def param_value(value: Any) -> Any:
    """A parameter value as plain Python (rclpy gives double arrays as ``array.array``)."""
    if isinstance(value, array.array):
        return list(value)
    return value


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time to integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_to_stamp(ns: int, stamp: Any) -> Any:
    """Fill builtin_interfaces/Time ``stamp`` from integer nanoseconds; returns it."""
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
    return stamp


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Build the node from ``factory`` and spin it; returns the process exit status.

    The node may define ``finished`` (an rclpy Future) to end the spin by itself, and
    ``executor_name`` (a key of :data:`EXECUTORS`).
    """
    try:
        rclpy.init(args=list(args) if args is not None else None)
    except Exception as err:  # rclpy raises RCLError (not public) for malformed --ros-args
        print(f"[{_node_name(factory)}] configuration error: invalid ROS arguments: "
              f"{_one_line(err)}", file=sys.stderr)  # fmt: skip
        return 2
    node = None
    status = 0
    try:
        node = factory()
        executor = EXECUTORS[getattr(node, "executor_name", "single")]()
        executor.add_node(node)
        _spin(executor, node.context, getattr(node, "finished", None))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ConfigError, ParameterException, InvalidParameterTypeException,
            InvalidParameterValueException) as err:  # fmt: skip
        print(f"[{_node_name(factory)}] configuration error: {_one_line(err)}", file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


SPIN_PERIOD_S = 0.1  # longest wait of one spin_once: bounds the reaction to a shutdown


def _spin(executor: Any, context: Any, finished: Any | None) -> None:
    """Spin until the context shuts down or ``finished`` (an rclpy Future) is done.

    A loop of ``spin_once`` for every executor: ``EventsExecutor.spin()`` of these rclpy 7.1.6
    wheels runs no callback at all and ignores SIGINT, and its ``spin_until_future_complete``
    without a timeout does the same, while its ``spin_once`` works (test/ros/test_executors.py).
    For the SingleThreadedExecutor this is what its ``spin()`` does.
    """
    while context.ok() and not (finished is not None and finished.done()):
        executor.spin_once(timeout_sec=SPIN_PERIOD_S)


def _node_name(factory: Callable[[], Node]) -> str:
    return getattr(factory, "node_name", getattr(factory, "__name__", "node"))


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())
