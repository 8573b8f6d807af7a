"""``SourceWatch`` (exclusive_inputs) without a ROS graph: a fake node stands for the graph.

Graph and stream must both show two sources: a second publisher that sends nothing (the ghost a
SIGKILLed node leaves in the DDS graph for ~20 s) is no fault, one stream whose publisher
restarted (its sequence numbers go back once) is none either; two interleaved streams are one
while the graph lists two publishers, named once the names are discovered, and the fault ends
when the streams stop interleaving or the graph is down to one publisher.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

from tde_control.nodes.common import SourceWatch

UNKNOWN = SimpleNamespace(
    node_namespace="_NODE_NAMESPACE_UNKNOWN_", node_name="_NODE_NAME_UNKNOWN_"
)


class FakeGraph:
    def __init__(self) -> None:
        self.publishers: list[SimpleNamespace] = []

    def resolve_topic_name(self, topic: str) -> str:
        return topic if topic.startswith("/") else "/" + topic  # the root namespace

    def count_publishers(self, topic: str) -> int:
        return len(self.publishers)

    def get_publishers_info_by_topic(self, topic: str) -> list[SimpleNamespace]:
        return list(self.publishers)


def node(name: str) -> SimpleNamespace:
    return SimpleNamespace(node_namespace="/", node_name=name)


def feed(watch: SourceWatch, seqs: list[int]) -> None:
    for s in seqs:
        watch.note({"publication_sequence_number": s})


def test_a_silent_second_publisher_or_a_restart_is_no_fault() -> None:
    graph = FakeGraph()
    graph.publishers = [node("plant"), node("ghost")]
    watch = SourceWatch(graph, "/joint_states", window_s=0.5)
    assert watch.check() is None  # nothing received yet
    feed(watch, list(range(1, 50)))
    assert watch.check() is None and not watch.active  # one stream, a ghost in the graph
    feed(watch, list(range(1, 50)))  # the publisher restarted: back once
    assert watch.check() is None and not watch.active


def test_two_interleaved_streams_are_a_fault_until_one_stops() -> None:
    graph = FakeGraph()
    graph.publishers = [node("plant"), UNKNOWN]
    watch = SourceWatch(graph, "/joint_states", window_s=0.2, name_wait_s=5.0)
    feed(watch, [10, 1, 11, 2, 12, 3])
    assert watch.check() == "began" and watch.active
    assert watch.check() is None  # a name is still unknown: not logged yet
    graph.publishers = [node("plant"), node("replay")]
    assert watch.check() == "named"
    assert watch.sources == ["/plant", "/replay"]
    feed(watch, [13, 4, 14, 5])
    assert watch.check() is None and watch.active  # still on, named once only
    feed(watch, [15, 16, 17])
    time.sleep(0.25)  # no more going back for a window: one stream again
    assert watch.check() == "ended" and not watch.active
    assert watch.remaining == ["/plant", "/replay"]  # the second is a ghost in the graph now


def test_the_fault_ends_when_the_graph_has_one_publisher() -> None:
    graph = FakeGraph()
    graph.publishers = [node("a"), node("b")]
    watch = SourceWatch(graph, "/t", window_s=10.0, name_wait_s=0.0)
    feed(watch, [5, 1, 6, 2, 7, 3])
    assert watch.check() == "began"
    assert watch.check() == "named"
    graph.publishers = [node("a")]
    assert watch.check() == "ended" and watch.remaining == ["/a"]


def test_without_sequence_numbers_the_graph_decides() -> None:
    graph = FakeGraph()
    graph.publishers = [node("a"), node("b")]
    watch = SourceWatch(graph, "/t", name_wait_s=0.0)
    assert watch.check() is None  # no message yet
    watch.note(None)  # the events executor gives no message info
    assert watch.check() == "began"


def test_stamps_tell_two_streams_from_a_restart() -> None:
    """Without sequence numbers (the events executor) the controller passes the states'
    stamps: a restart goes back once, a re-sent state repeats its stamp, a ghost sends
    nothing — no fault, with two publishers in the graph; two interleaved stamp streams go
    back again and again — a fault (fails if a repeated stamp counted as going back, or if the
    stamps were ignored: the graph alone would fault on the ghost)."""
    graph = FakeGraph()
    graph.publishers = [node("plant"), node("ghost")]
    watch = SourceWatch(graph, "/joint_states", window_s=1.0, name_wait_s=0.0)
    ns = 1_000_000
    for stamp in (0, ns, 2 * ns, 2 * ns, 3 * ns):  # the state at 2 ms re-sent once
        watch.note(None)
        watch.note_order(stamp)
    assert watch.check() is None and not watch.active
    for stamp in (0, ns, 2 * ns):  # the plant restarted (its clock at 0 again)
        watch.note(None)
        watch.note_order(stamp)
    assert watch.check() is None and not watch.active
    for stamp in (5 * ns, 500 * ns, 6 * ns, 501 * ns, 7 * ns):  # a second stream
        watch.note(None)
        watch.note_order(stamp)
    assert watch.check() == "began" and watch.active
