"""Bags: rosbag2 MCAP bags written and read without ROS.

Modules, one concept each:

- :mod:`~tde_control.bags.writer`: :class:`BagWriter`, the rosbag2-compatible MCAP writer of the
  recorder node (layout of Jazzy's ``ros2 bag record -s mcap``);
- :mod:`~tde_control.bags.definitions`: message definitions and type hashes from the installed
  interface files;
- :mod:`~tde_control.bags.metadata`: QoS profiles, yaml-cpp-style YAML, ``custom_data`` values;
- :mod:`~tde_control.bags.info`: :func:`bag_info`, what ``ros2 bag info`` shows;
- :mod:`~tde_control.bags.mcap_reader`: raw messages, the MCAP container read in one pass
  (``rosbags`` for other storages);
- :mod:`~tde_control.bags.cdr`: CDR decoding into numpy arrays (fast path, ``rosbags`` fallback)
  and the readers :func:`read_joint_states`, :func:`read_float64_arrays`;
- :mod:`~tde_control.bags.reindex`: recovery of a bag whose recorder was killed;
- :mod:`~tde_control.bags.loop_bag`: a control run written in the recorder's layout;
- :mod:`~tde_control.bags.errors`: the errors of all of them.

This package imports no control law and no ROS package (test/test_architecture.py). The names
below are its public API; each is defined in the module listed above.
"""

import importlib
from typing import Any

from tde_control.bags import errors

# The public names, each from its module, imported on first use (PEP 562): a node that needs
# the CDR codec (tde_control.nodes.wire) does not load the writer, mcap and rosbags (0.1 s).
_EXPORTS = {
    **dict.fromkeys(
        (
            "ArraySeries",
            "FLOAT64_MULTI_ARRAY",
            "JOINT_STATE",
            "JointSeries",
            "JointTrace",
            "align_by_stamp",
            "decode_float64_arrays",
            "decode_joint_states",
            "decode_messages",
            "first_of_each_stamp",
            "read_float64_arrays",
            "read_joint_states",
        ),
        "cdr",
    ),
    **dict.fromkeys(
        ("default_prefixes", "message_definition", "type_description_hash"), "definitions"
    ),
    **dict.fromkeys(errors.__all__, "errors"),  # (a small module, imported at once)
    **dict.fromkeys(
        ("BagInfo", "TopicInfo", "bag_info", "format_bag_info", "read_custom_data"), "info"
    ),
    **dict.fromkeys(("write_loop_bag",), "loop_bag"),
    **dict.fromkeys(("RawTopic", "read_raw_topics"), "mcap_reader"),
    **dict.fromkeys(
        (
            "INFINITE_NS",
            "QosProfile",
            "dump_metadata_yaml",
            "format_custom_data_value",
            "serialize_qos_profiles",
        ),
        "metadata",
    ),
    **dict.fromkeys(("reindex_bag",), "reindex"),
    **dict.fromkeys(("BagWriter", "DEFAULT_CHUNK_SIZE", "METADATA_VERSION"), "writer"),
}


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "FLOAT64_MULTI_ARRAY",
    "INFINITE_NS",
    "JOINT_STATE",
    "METADATA_VERSION",
    "ArraySeries",
    "BagClosedError",
    "BagError",
    "BagExistsError",
    "BagInfo",
    "BagNotWritableError",
    "BagReadError",
    "BagWriter",
    "JointSeries",
    "JointTrace",
    "MessageDecodeError",
    "MessageDefinitionError",
    "NotABagError",
    "QosProfile",
    "RawTopic",
    "TopicInfo",
    "TopicNotFoundError",
    "TruncatedBagError",
    "UnknownSchemaError",
    "UnknownTopicError",
    "align_by_stamp",
    "bag_info",
    "decode_float64_arrays",
    "decode_joint_states",
    "decode_messages",
    "default_prefixes",
    "dump_metadata_yaml",
    "first_of_each_stamp",
    "format_bag_info",
    "format_custom_data_value",
    "message_definition",
    "read_custom_data",
    "read_float64_arrays",
    "read_joint_states",
    "read_raw_topics",
    "reindex_bag",
    "serialize_qos_profiles",
    "type_description_hash",
    "write_loop_bag",
]
