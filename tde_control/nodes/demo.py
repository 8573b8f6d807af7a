"""Run the whole loop as separate processes: plant, controller and (optionally) recorder.

What ``launch/demo.launch.py`` does on a real ROS 2 install, done here with ``subprocess``
(no ros2launch wheel exists): start the recorder and the controller, wait on the ROS graph until
the recorder subscribes to the controller's topics, start the plant in lock-step with a
``duration`` (it waits for both subscribers of ``/joint_states``, so nothing is lost), wait for
the plant to finish, then end the controller and the recorder with SIGINT (the recorder
finalises the bag). Only the processes started here are signalled, by PID.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions

from tde_control.errors import ConfigError, SimulationError
from tde_control.nodes.common import PARENT_PID_ENV
from tde_control.share import package_share
from tde_control.sigint import sigint_noted

__all__ = [
    "FAST_DDS_PROFILE_VARIABLES",
    "FAST_DISCOVERY_PROFILE",
    "LoopRun",
    "loop_env",
    "run_loop",
    "start_node",
    "stop_process",
    "stop_processes",
]

# The participant profile of the nodes started here (config/dds/fast_discovery.xml) and the
# variables that name a Fast DDS profile file: Fast DDS 2.x (Jazzy) reads the first, 3.x the
# second; a user's own file in either is left as it is.
FAST_DISCOVERY_PROFILE = package_share() / "config" / "dds" / "fast_discovery.xml"
FAST_DDS_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")

_MODULES = {
    "plant": "sim_plant.nodes.plant",
    "controller": "tde_control.nodes.controller",
    "recorder": "tde_control.nodes.recorder",
}


@dataclass
class LoopRun:
    """Outcome of :func:`run_loop`: exit codes and logs per node, the bag, wall time; whether
    a SIGINT cut it short, and the simulated time the plant reached (s; from its log)."""

    bag: Path | None
    returncodes: dict[str, int | None] = field(default_factory=dict)
    logs: dict[str, str] = field(default_factory=dict)
    wall_s: float = 0.0
    interrupted: bool = False
    simulated_s: float = 0.0


def simulated_time(plant_log: str) -> float:
    """The simulated time (s) a plant's log says it reached: its summary's ``steps`` times its
    period ``h`` (0 when the plant did not start or say)."""
    steps = re.findall(r"summary:.* steps=(\d+)", plant_log)
    h = re.search(r"h = ([0-9.eE+-]+) s", plant_log)
    return int(steps[-1]) * float(h.group(1)) if steps and h else 0.0


def loop_env(domain_id: int | None = None) -> dict[str, str]:
    """The environment of the nodes: localhost discovery unless set, the wheels' ament prefix,
    and on Fast DDS (the default RMW) without a profile file of the user's own
    :data:`FAST_DISCOVERY_PROFILE` (a participant announces itself every 0.25 s, not 3 s: a
    node started after its peers finds them in 0.1-0.6 s, not up to 3 s; docs/deployment.md)."""
    env = dict(os.environ)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") == "rmw_fastrtps_cpp" and not any(
        env.get(name) for name in FAST_DDS_PROFILE_VARIABLES
    ):
        env[FAST_DDS_PROFILE_VARIABLES[0]] = str(FAST_DISCOVERY_PROFILE)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    return env


def start_node(
    name: str,
    params: Sequence[str],
    env: dict[str, str],
    log: Path | None = None,
    params_files: Sequence[Path] = (),
    namespace: str = "/",
) -> subprocess.Popen[bytes]:
    """Start node ``name`` (plant, controller, recorder) in ``namespace`` with the ROS 2
    parameter files ``params_files`` (``--params-file``, in order) and then the ``-p``
    parameters ``params``. The node gets SIGTERM when the thread that called this ends, with
    its process or on its own, even by SIGKILL
    (:func:`~tde_control.nodes.common.end_with_parent`): call it from a thread that outlives
    the node."""
    args = [sys.executable, "-m", _MODULES[name], "--ros-args"]
    if namespace != "/":
        args += ["-r", f"__ns:={namespace}"]
    for path in params_files:
        args += ["--params-file", str(Path(path).resolve())]
    for p in params:
        args += ["-p", p]
    out = open(log, "wb") if log is not None else subprocess.DEVNULL  # noqa: SIM115
    env = {**env, PARENT_PID_ENV: str(os.getpid())}  # the node ends with this process
    return subprocess.Popen(args, env=env, stdout=out, stderr=subprocess.STDOUT)


def stop_process(proc: subprocess.Popen[bytes], timeout: float = 15.0) -> int | None:
    """SIGINT, then SIGTERM, then SIGKILL, each after ``timeout`` s; returns the exit code."""
    return stop_processes([proc], timeout)[0]


def stop_processes(
    procs: Sequence[subprocess.Popen[bytes]], timeout: float = 15.0
) -> list[int | None]:
    """:func:`stop_process` for several processes at once: each signal goes to every one
    still running, then all are waited for (together they stop in the time of the slowest,
    not of the sum); returns the exit codes in order."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        running = [p for p in procs if p.poll() is None]
        if not running:
            break
        for p in running:
            p.send_signal(sig)
        deadline = time.monotonic() + timeout
        for p in running:
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                continue
    return [p.poll() for p in procs]


def _wait_for_graph(
    env: dict[str, str], recording: bool, timeout: float, namespace: str = "/"
) -> None:
    """Block until the controller is up and, when recording, the recorder listens to it (the
    loop's topics in ``namespace``)."""
    context = Context()
    # Python's own SIGINT handler stays: rclpy's would swallow a Ctrl-C of tde demo for good.
    rclpy.init(context=context, domain_id=int(env.get("ROS_DOMAIN_ID", "0")),
               signal_handler_options=SignalHandlerOptions.NO)  # fmt: skip
    node = rclpy.create_node("tde_demo_graph_watch", context=context, namespace=namespace)
    commands = node.resolve_topic_name("effort_controller/commands")
    reference = node.resolve_topic_name("controller/reference")
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            ready = node.count_publishers(commands) > 0
            if recording:
                ready = ready and all(node.count_subscribers(t) > 0 for t in (commands, reference))
            if ready:
                return
            time.sleep(0.05)
        raise SimulationError(f"controller/recorder not on the ROS graph after {timeout:g} s")
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _namespace(namespace: str | None) -> str:
    """``namespace`` as an absolute ROS namespace (``left`` -> ``/left``; None: the root)."""
    if namespace is None or namespace in ("", "/"):
        return "/"
    ns = "/" + namespace.strip("/")
    parts = ns[1:].split("/")
    if not all(p and (p[0].isalpha() or p[0] == "_") and p.replace("_", "").isalnum()
               for p in parts):  # fmt: skip
        raise ConfigError(f"namespace {namespace!r}: not a ROS namespace like /left")
    return ns


def default_output(controller: str, friction: str) -> Path:
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    return Path("runs") / f"demo_{stamp}_{controller}_{friction}"


def run_loop(
    controller: str = "fotsmc_pid",
    friction: str = "stribeck",
    duration: float = 20.0,
    output: Path | None = None,
    *,
    record: bool = True,
    mode: str = "lockstep",
    domain_id: int | None = None,
    plant_params: Sequence[str] = (),
    controller_params: Sequence[str] = (),
    recorder_params: Sequence[str] = (),
    controller_params_files: Sequence[Path] = (),
    plant_params_files: Sequence[Path] = (),
    namespace: str | None = None,
    log_dir: Path | None = None,
    timeout: float | None = None,
) -> LoopRun:
    """Run plant + controller (+ recorder into ``output``) for ``duration`` simulated seconds.

    ``*_params`` are ``-p NAME:=VALUE`` items of each node; ``controller_params_files`` and
    ``plant_params_files`` ROS 2 parameter files of the controller and the plant
    (``--params-file``: a robot file of config/robots/, a ``tde tune`` result). ``namespace``
    (``/left``) puts the three nodes and the loop's topics in it (``-r __ns:=``), so several
    loops share a domain.

    A SIGINT (Ctrl-C, to this process or to its process group) at any point stops the loop:
    every node started so far gets SIGINT (the recorder closes its bag, which stays analysable)
    and the run returns with ``interrupted`` set; a further SIGINT while the nodes stop is
    noted, not raised, so that nothing is left behind."""
    ns = _namespace(namespace)
    env = loop_env(domain_id)
    bag = (output or default_output(controller, friction)) if record else None
    if bag is not None:
        bag.parent.mkdir(parents=True, exist_ok=True)
    logs = log_dir or Path(os.environ.get("TMPDIR", "/tmp"))
    logs.mkdir(parents=True, exist_ok=True)
    tag = f"tde_{os.getpid()}_{time.monotonic_ns()}"
    log_paths = {n: logs / f"{tag}_{n}.log" for n in _MODULES}
    timeout = timeout if timeout is not None else 60.0 + 10.0 * duration
    started = time.monotonic()
    procs: dict[str, subprocess.Popen[bytes]] = {}
    run = LoopRun(bag=bag)
    try:
        if bag is not None:
            procs["recorder"] = start_node(
                "recorder", [f"output:={bag.resolve()}", *recorder_params], env,
                log_paths["recorder"], namespace=ns,
            )  # fmt: skip
        # In lock-step the plant paces the loop; a wall-clock state timeout of the controller
        # would inject fault commands whenever the plant process is descheduled: disable it.
        timeout_param = ["state_timeout:=0.0"] if mode == "lockstep" else []
        procs["controller"] = start_node(
            "controller", [f"controller:={controller}", *timeout_param, *controller_params], env,
            log_paths["controller"], params_files=controller_params_files, namespace=ns,
        )  # fmt: skip
        _wait_for_graph(env, bag is not None, timeout=30.0, namespace=ns)
        procs["plant"] = start_node(
            "plant",
            [f"mode:={mode}", f"friction:={friction}", f"duration:={float(duration)}",
             f"wait_for_subscribers:={2 if bag is not None else 1}", *plant_params],
            env, log_paths["plant"], params_files=plant_params_files, namespace=ns,
        )  # fmt: skip
        try:
            procs["plant"].wait(timeout)
        except subprocess.TimeoutExpired:
            raise SimulationError(f"the plant did not finish within {timeout:g} s") from None
    except KeyboardInterrupt:
        run.interrupted = True
    finally:
        with sigint_noted() as late:
            # The plant first (it has ended by itself unless interrupted), so that the last
            # states reach the recorder; then the controller and the recorder together.
            if "plant" in procs:
                run.returncodes["plant"] = stop_process(procs["plant"])
            rest = [n for n in ("controller", "recorder") if n in procs]
            codes = stop_processes([procs[n] for n in rest])
            run.returncodes.update(zip(rest, codes, strict=True))
            for name, path in log_paths.items():
                if path.exists():
                    run.logs[name] = path.read_text(errors="replace")
                    path.unlink()
            run.wall_s = time.monotonic() - started
            run.simulated_s = simulated_time(run.logs.get("plant", ""))
        run.interrupted = run.interrupted or bool(late)
    return run
