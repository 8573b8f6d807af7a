"""Plant and controller on two "hosts": two network namespaces joined by a veth pair (issue 8).

The test builds its own two-host network: namespaces ``tde2h_plant`` (10.231.0.1/24) and
``tde2h_ctrl`` (10.231.0.2/24), a veth pair between them, loopback up in each, and a multicast
route on the veth so that DDS discovery (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``: SPDP
multicast to 239.255.0.1) goes over it. No traffic is sent anywhere else: the namespaces have
no other interface. The plant and the recorder run in the plant's namespace, the controller in
the other one, in lock-step for 2 s; the recorded positions must equal the single-host result
(``tde_control.experiments.sim.simulate``) to 1e-9 rad, and the packet counters of the veth show
that the loop really crossed it.

FastDDS' shared-memory transport would let two processes of one machine talk through /dev/shm
whatever their network namespaces; the test therefore runs the nodes with a UDPv4-only FastDDS
profile (``FASTRTPS_DEFAULT_PROFILES_FILE``, ``useBuiltinTransports`` false): see
docs/deployment.md for what was measured with and without it.

Needs CAP_NET_ADMIN (``ip netns add``); skipped with the reason otherwise. ROS_DOMAIN_ID in
70-79. The namespaces are deleted at the end, also when the test fails, and stale ones of a
crashed earlier run (same names) at the start.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from tde_control.bags import read_joint_states
from tde_control.experiments.sim import simulate
from tde_control.nodes.demo import loop_env, stop_process

pytestmark = pytest.mark.ros

PLANT_NS, CTRL_NS = "tde2h_plant", "tde2h_ctrl"
PLANT_IF, CTRL_IF = "tde2h_vp", "tde2h_vc"  # interface names: at most 15 characters
PLANT_ADDR, CTRL_ADDR = "10.231.0.1", "10.231.0.2"
_DOMAIN = 70 + os.getpid() % 5 * 2  # two consecutive ids per run, all in 70-79

_MODULES = {
    "plant": "sim_plant.nodes.plant",
    "controller": "tde_control.nodes.controller",
    "recorder": "tde_control.nodes.recorder",
}

UDP_ONLY_PROFILE = """\
<?xml version="1.0" encoding="UTF-8"?>
<!-- UDPv4 only: no shared-memory transport, so that two processes on one machine in two
     network namespaces really talk over the network between them. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udp_only</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="udp_only_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udp_only</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=10)


def _delete_namespaces() -> None:
    for ns in (PLANT_NS, CTRL_NS):  # deleting a namespace deletes its end of the veth pair
        _ip("netns", "delete", ns, check=False)
    _ip("link", "delete", PLANT_IF, check=False)  # a pair left in the root namespace


def _create_namespaces() -> None:
    for ns in (PLANT_NS, CTRL_NS):
        _ip("netns", "add", ns)
    _ip("link", "add", PLANT_IF, "type", "veth", "peer", "name", CTRL_IF)
    for ns, dev, addr in ((PLANT_NS, PLANT_IF, PLANT_ADDR), (CTRL_NS, CTRL_IF, CTRL_ADDR)):
        _ip("link", "set", dev, "netns", ns)
        _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
        _ip("-n", ns, "link", "set", dev, "up")
        _ip("-n", ns, "link", "set", "lo", "up")
        # No default route in the namespace: send multicast (SPDP discovery) out of the veth.
        _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)


def _netns_unavailable() -> str | None:
    """Why namespaces cannot be used here (None: they can): try to create one."""
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is missing"
    probe = f"tde2h_probe{os.getpid()}"
    r = _ip("netns", "add", probe, check=False)
    if r.returncode != 0:
        return f"cannot create a network namespace (needs root / CAP_NET_ADMIN): {r.stderr.strip()}"
    _ip("netns", "delete", probe, check=False)
    return None


@pytest.fixture(scope="module")
def two_hosts() -> Iterator[None]:
    reason = _netns_unavailable()
    if reason is not None:
        pytest.skip(reason)
    _delete_namespaces()  # stale ones of a crashed earlier run
    try:
        _create_namespaces()
        r = _ip("netns", "exec", PLANT_NS, "ping", "-c", "1", "-W", "2", CTRL_ADDR, check=False)
        if shutil.which("ping") is not None:
            assert r.returncode == 0, r.stdout + r.stderr
        yield
    finally:
        _delete_namespaces()


def veth_packets() -> dict[str, int]:
    """Packets sent and received on the plant's end of the veth pair."""
    out = _ip("-n", PLANT_NS, "-s", "-j", "link", "show", "dev", PLANT_IF).stdout
    stats = json.loads(out)[0]["stats64"]
    return {"rx": int(stats["rx"]["packets"]), "tx": int(stats["tx"]["packets"])}


def ns_env(domain_id: int, profile: Path | None) -> dict[str, str]:
    env = loop_env(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    if profile is not None:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    else:
        env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    return env


def start_in(
    ns: str, name: str, params: Sequence[str], env: dict[str, str], log: Path
) -> subprocess.Popen[bytes]:
    """Start node ``name`` in namespace ``ns``; ``ip netns exec`` execs it (same PID)."""
    args = ["ip", "netns", "exec", ns, sys.executable, "-m", _MODULES[name], "--ros-args"]
    for p in params:
        args += ["-p", p]
    with open(log, "wb") as out:
        return subprocess.Popen(args, env=env, stdout=out, stderr=subprocess.STDOUT)


def summary(log: str) -> dict[str, int]:
    line = [ln for ln in log.splitlines() if "summary:" in ln][-1]
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}


@dataclass
class TwoHostRun:
    logs: dict[str, str]
    returncodes: dict[str, int | None]
    packets: dict[str, int]  # veth packets during the run (plant side)
    wall_s: float


def run_two_hosts(
    tmp: Path,
    domain_id: int,
    *,
    mode: str = "lockstep",
    duration: float = 2.0,
    friction: str = "stribeck",
    bag: Path | None = None,
    profile: Path | None = None,
    plant_params: Sequence[str] = (),
    controller_params: Sequence[str] = (),
    timeout: float = 45.0,
) -> TwoHostRun:
    """Controller in CTRL_NS; plant (and the recorder into ``bag``) in PLANT_NS."""
    env = ns_env(domain_id, profile)
    logs = {n: tmp / f"{n}.log" for n in _MODULES}
    procs: dict[str, subprocess.Popen[bytes]] = {}
    before = veth_packets()
    started = time.monotonic()
    returncodes: dict[str, int | None] = {}
    try:
        if bag is not None:
            procs["recorder"] = start_in(
                PLANT_NS, "recorder", [f"output:={bag}"], env, logs["recorder"]
            )
        timeout_param = ["state_timeout:=0.0"] if mode == "lockstep" else []
        procs["controller"] = start_in(
            CTRL_NS, "controller", ["controller:=fotsmc_pid", *timeout_param, *controller_params],
            env, logs["controller"],
        )  # fmt: skip
        # The plant waits on the graph for its subscribers (controller, recorder) and the
        # controller's command publisher before its first state: nothing is lost.
        procs["plant"] = start_in(
            PLANT_NS, "plant",
            [f"mode:={mode}", f"friction:={friction}", f"duration:={float(duration)}",
             f"wait_for_subscribers:={2 if bag is not None else 1}", *plant_params],
            env, logs["plant"],
        )  # fmt: skip
        # A plant that does not finish in time is reported by its return code and the logs.
        with contextlib.suppress(subprocess.TimeoutExpired):
            procs["plant"].wait(timeout)
    finally:
        for name in ("plant", "controller", "recorder"):
            if name in procs:
                returncodes[name] = stop_process(procs[name], timeout=10.0)
    after = veth_packets()
    text = {n: p.read_text(errors="replace") for n, p in logs.items() if p.exists()}
    return TwoHostRun(
        logs=text,
        returncodes=returncodes,
        packets={k: after[k] - before[k] for k in after},
        wall_s=time.monotonic() - started,
    )


@pytest.fixture(scope="module")
def udp_profile(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fastdds") / "udp_only.xml"
    path.write_text(UDP_ONLY_PROFILE)
    return path


def test_lockstep_across_two_hosts_equals_single_host_run(two_hosts, udp_profile, tmp_path):
    """2 s lock-step, FOTSMC-PID, Stribeck: the plant's positions equal the in-process
    simulation (= the single-host run, test_loop.py) to 1e-9 rad, and the loop's messages
    crossed the veth (2000 states + 2000 commands + references + /clock: thousands of
    packets each way, not just discovery)."""
    bag = tmp_path / "bag"
    run = run_two_hosts(tmp_path, _DOMAIN, bag=bag, profile=udp_profile)
    assert run.returncodes == {"plant": 0, "controller": 0, "recorder": 0}, run.logs
    plant = summary(run.logs["plant"])
    assert plant["steps"] == 2000, run.logs["plant"]
    print(
        f"two-host lock-step: {run.wall_s:.1f} s wall, veth packets {run.packets}, "
        f"rtt p50 {plant['rtt_p50_us']} us, p99 {plant['rtt_p99_us']} us"
    )
    # The controller is alone in its namespace: every command it sends and every state it
    # receives crosses the veth.
    assert run.packets["rx"] >= 2000 and run.packets["tx"] >= 2000, run.packets
    states = read_joint_states(bag).once_per_stamp()
    sim = simulate("fotsmc_pid", "stribeck", 2.0)
    assert len(states.stamp_ns) == 2001
    np.testing.assert_array_equal(states.stamp_ns[:2000], np.arange(2000) * 1_000_000)
    assert np.max(np.abs(states.position[:2000] - sim.q)) <= 1e-9
    np.testing.assert_allclose(states.effort[1:2001], sim.tau_applied, rtol=0, atol=1e-9)


def test_realtime_round_trip_across_two_hosts(two_hosts, udp_profile, tmp_path):
    """5 s real time at 1 kHz across the veth, the recommended real-time configuration
    (plain TDE, S(0) = 0, drive limits). Round trip logged by the plant; bounded loosely
    (wall-clock figures depend on the load), measured in docs/deployment.md."""
    run = run_two_hosts(
        tmp_path, _DOMAIN + 1, mode="realtime", duration=5.0, friction="none",
        profile=udp_profile,
        controller_params=["fotsmc_pid.second_tde:=false", "fotsmc_pid.integral_init:=surface"],
        plant_params=["effort_limits:=[97.6, 186.4, 89.4]"],
    )  # fmt: skip
    assert run.returncodes == {"plant": 0, "controller": 0}, run.logs
    plant = summary(run.logs["plant"])
    print(
        f"two-host real time: rtt p50 {plant['rtt_p50_us']} us, p99 {plant['rtt_p99_us']} us, "
        f"late {plant['late_periods']}, missing {plant['missing_commands']}, "
        f"command timeouts {plant['command_timeouts']}, veth packets {run.packets}"
    )
    assert plant["steps"] == 5000, run.logs["plant"]
    assert plant["rejected_commands"] == 0
    assert plant["missing_commands"] < 0.5 * plant["steps"]
    assert run.packets["rx"] >= 2500 and run.packets["tx"] >= 2500, run.packets
