"""Writing a control run as a bag in the recorder's layout (synthetic data, tests, benchmarks,
exported simulations)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tde_control.bags.cdr import FLOAT64_MULTI_ARRAY, JOINT_STATE

__all__ = ["write_loop_bag"]


def write_loop_bag(
    path: str | Path,
    stamp_ns: Sequence[int] | NDArray[np.int64],
    joints: Sequence[str],
    q: NDArray[np.float64],
    qd: NDArray[np.float64],
    effort: NDArray[np.float64],
    ref_q: NDArray[np.float64],
    ref_qd: NDArray[np.float64],
    tau_cmd: NDArray[np.float64],
    *,
    custom_data: Mapping[str, str] | None = None,
    commands: bool = True,
    reference: bool = True,
    t0_ns: int = 0,
) -> Path:
    """Write a run in the recorder's layout: ``/joint_states`` (q, qd, effort),
    ``/controller/reference`` (ref_q, ref_qd and the commanded torque as effort, same stamps)
    and ``/effort_controller/commands`` (tau_cmd); ``commands``/``reference`` = False leave a
    topic out.

    Messages are serialized by ``rosbags`` (a CDR serializer independent of rclpy) and written
    with :class:`tde_control.bags.BagWriter`; the log time of each message is
    ``t0_ns + stamp`` (+0.2 ms for the reference, +0.3 ms for the command). Arrays are (N, n).
    """
    from rosbags.typesys import Stores, get_typestore

    from tde_control.bags.metadata import QosProfile
    from tde_control.bags.writer import BagWriter

    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    js, hdr, tm = (types[n] for n in (JOINT_STATE, "std_msgs/msg/Header",
                                      "builtin_interfaces/msg/Time"))  # fmt: skip
    fma, lay = types[FLOAT64_MULTI_ARRAY], types["std_msgs/msg/MultiArrayLayout"]
    names = [str(j) for j in joints]
    arrays = [np.asarray(a, dtype=np.float64) for a in (q, qd, effort, ref_q, ref_qd, tau_cmd)]
    stamps = [int(s) for s in stamp_ns]
    with BagWriter(path, custom_data=dict(custom_data or {})) as bag:
        qos = [QosProfile()]
        bag.add_topic("/joint_states", JOINT_STATE, offered_qos_profiles=qos)
        if reference:
            bag.add_topic("/controller/reference", JOINT_STATE, offered_qos_profiles=qos)
        if commands:
            bag.add_topic("/effort_controller/commands", FLOAT64_MULTI_ARRAY,
                          offered_qos_profiles=qos)  # fmt: skip
        empty = lay(dim=[], data_offset=0)
        for k, s in enumerate(stamps):
            stamp = tm(sec=s // 1_000_000_000, nanosec=s % 1_000_000_000)
            header = hdr(stamp=stamp, frame_id="")
            state = js(header=header, name=names, position=arrays[0][k],
                       velocity=arrays[1][k], effort=arrays[2][k])  # fmt: skip
            bag.write("/joint_states", bytes(store.serialize_cdr(state, JOINT_STATE)), t0_ns + s)
            if reference:
                ref = js(header=header, name=names, position=arrays[3][k],
                         velocity=arrays[4][k], effort=arrays[5][k])  # fmt: skip
                bag.write("/controller/reference", bytes(store.serialize_cdr(ref, JOINT_STATE)),
                          t0_ns + s + 200_000)  # fmt: skip
            if commands:
                cmd = fma(layout=empty, data=arrays[5][k])
                bag.write("/effort_controller/commands",
                          bytes(store.serialize_cdr(cmd, FLOAT64_MULTI_ARRAY)),
                          t0_ns + s + 300_000)  # fmt: skip
    return Path(path)
