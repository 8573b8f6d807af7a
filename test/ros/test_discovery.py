"""Discovery of the nodes that tde_control starts (``loop_env``'s Fast DDS profile,
config/dds/fast_discovery.xml): a participant created after a node finds it at once, not after
Fast DDS's default 3 s announcement period."""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context

from tde_control.nodes.demo import (
    FAST_DDS_PROFILE_VARIABLES,
    FAST_DISCOVERY_PROFILE,
    loop_env,
    start_node,
    stop_process,
)

pytestmark = pytest.mark.ros

DOMAIN = 229
NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_the_profile_is_a_default_participant_profile_announcing_every_quarter_second():
    root = ET.parse(FAST_DISCOVERY_PROFILE).getroot()
    (participant,) = root.iter(f"{NS}participant")
    assert participant.get("is_default_profile") == "true"
    (period,) = participant.iter(f"{NS}leaseAnnouncement")
    seconds = int(period.findtext(f"{NS}sec")) + int(period.findtext(f"{NS}nanosec")) / 1e9
    assert seconds == 0.25


OURS = {"FASTRTPS_DEFAULT_PROFILES_FILE": str(FAST_DISCOVERY_PROFILE)}
MINE_2 = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"}  # Fast DDS 2.x (Jazzy)
MINE_3 = {"FASTDDS_DEFAULT_PROFILES_FILE": "/mine.xml"}  # Fast DDS 3.x


@pytest.mark.parametrize(
    ("given", "expected"),
    [({}, OURS), ({"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}, OURS), (MINE_2, MINE_2),
     (MINE_3, MINE_3), ({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, {})],
)  # fmt: skip
def test_loop_env_sets_the_profile_only_on_fast_dds_without_a_users_own(
    monkeypatch, given, expected
):
    for name in (*FAST_DDS_PROFILE_VARIABLES, "RMW_IMPLEMENTATION"):
        monkeypatch.delenv(name, raising=False)
    for name, value in given.items():
        monkeypatch.setenv(name, value)
    env = loop_env(DOMAIN)
    assert {k: env[k] for k in FAST_DDS_PROFILE_VARIABLES if k in env} == expected


def test_a_participant_started_after_the_controller_finds_it_within_a_second(tmp_path: Path):
    """Five new participants of this process, one after the other, each see the controller's
    command publisher within 1 s of their creation (measured: 0.11-0.57 s, most 0.15-0.24 s).
    The same with the controller on Fast DDS's defaults: 18 of 20 such participants waited
    2.98-3.09 s, one announcement period."""
    proc = start_node("controller", ["controller:=pd"], loop_env(DOMAIN), tmp_path / "c.log")
    try:
        deadline = time.monotonic() + 30
        while "active" not in (tmp_path / "c.log").read_text():
            assert time.monotonic() < deadline and proc.poll() is None, "controller not active"
            time.sleep(0.05)
        waits = []
        for i in range(5):
            context = Context()
            rclpy.init(context=context, domain_id=DOMAIN)
            try:
                node = rclpy.create_node(f"discovery_probe_{i}", context=context)
                started = time.monotonic()
                while node.count_publishers("/effort_controller/commands") == 0:
                    assert time.monotonic() - started < 10, "the controller was never found"
                    time.sleep(0.005)
                waits.append(time.monotonic() - started)
                node.destroy_node()
            finally:
                rclpy.try_shutdown(context=context)
        assert max(waits) < 1.0, waits
    finally:
        stop_process(proc)
