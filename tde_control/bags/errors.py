"""The errors of bag reading and writing (all are :class:`~tde_control.errors.TdeControlError`).

Reading errors derive from :class:`BagReadError` (also a ``ValueError``), writing errors from
:class:`BagError`; each message names the path and what is wrong, in one line.
"""

from __future__ import annotations

from tde_control.errors import TdeControlError

__all__ = [
    "BagClosedError",
    "BagError",
    "BagExistsError",
    "BagNotWritableError",
    "BagReadError",
    "MessageDecodeError",
    "MessageDefinitionError",
    "NotABagError",
    "TopicNotFoundError",
    "TruncatedBagError",
    "UnknownSchemaError",
    "UnknownTopicError",
]


class BagReadError(TdeControlError, ValueError):
    """The path is not a readable bag, or a topic is missing or malformed."""


class NotABagError(BagReadError):
    """The path does not exist, or is neither a rosbag2 directory nor an MCAP file."""


class TruncatedBagError(BagReadError):
    """An MCAP file ends inside a record or without its footer (a recording never closed)."""


class UnknownSchemaError(BagReadError):
    """A topic's type has no usable message definition, or is not the type expected."""


class MessageDecodeError(BagReadError):
    """The bytes of a message do not match its type."""


class TopicNotFoundError(BagReadError, LookupError):
    """The bag has no such topic (the message lists the topics it has)."""


class BagError(TdeControlError):
    """Base class of the errors of the bag writer."""


class BagExistsError(BagError, FileExistsError):
    """The bag directory already exists; rosbag2 never overwrites a bag either."""


class BagNotWritableError(BagError, PermissionError):
    """The bag directory or file cannot be created or written."""


class BagClosedError(BagError, RuntimeError):
    """A write or a new topic after :meth:`BagWriter.close`."""


class UnknownTopicError(BagError, LookupError):
    """A message for a topic that was not added with :meth:`BagWriter.add_topic`."""


class MessageDefinitionError(BagError, LookupError):
    """The ``.msg`` (or ``.idl``) definition of a type or of one of its fields was not found."""
