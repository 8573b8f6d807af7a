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

from tde_control.bags.cdr import (
    FLOAT64_MULTI_ARRAY,
    JOINT_STATE,
    ArraySeries,
    JointSeries,
    JointTrace,
    align_by_stamp,
    decode_float64_arrays,
    decode_joint_states,
    decode_messages,
    first_of_each_stamp,
    read_float64_arrays,
    read_joint_states,
)
from tde_control.bags.definitions import (
    default_prefixes,
    message_definition,
    type_description_hash,
)
from tde_control.bags.errors import (
    BagClosedError,
    BagError,
    BagExistsError,
    BagNotWritableError,
    BagReadError,
    MessageDecodeError,
    MessageDefinitionError,
    NotABagError,
    TopicNotFoundError,
    TruncatedBagError,
    UnknownSchemaError,
    UnknownTopicError,
)
from tde_control.bags.info import BagInfo, TopicInfo, bag_info, format_bag_info, read_custom_data
from tde_control.bags.loop_bag import write_loop_bag
from tde_control.bags.mcap_reader import RawTopic, read_raw_topics
from tde_control.bags.metadata import (
    INFINITE_NS,
    QosProfile,
    dump_metadata_yaml,
    format_custom_data_value,
    serialize_qos_profiles,
)
from tde_control.bags.reindex import reindex_bag
from tde_control.bags.writer import DEFAULT_CHUNK_SIZE, METADATA_VERSION, BagWriter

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
