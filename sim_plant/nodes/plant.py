"""The ``plant`` node: the simulated PUMA 560, or any MJCF/URDF arm, on a ROS 2 graph.

``ros2 run tde_control plant --ros-args -p mode:=lockstep -p friction:=stribeck``
``ros2 run tde_control plant --ros-args -p model:=package://tde_control/models/<arm>.xml``

``model`` (read-only): ``puma560`` (default: the built-in AKB model,
:class:`~sim_plant.simulator.Simulator`) or an MJCF (``.xml``) or URDF (``.urdf``) file: an
absolute path, a path relative to the working directory, or ``package://tde_control/<path>``
(:class:`~sim_plant.mujoco_plant.MujocoSimulator`: timestep = ``period``, ``integrator``
RK4 unless set, the file's actuators disabled unless ``use_model_actuators``; each command is
applied as generalized force on the joints' DoFs). ``joints``, ``initial_position``,
``initial_velocity`` and ``effort_limits`` have one value per joint; unset, they are the
model's: its joints (PUMA: ``joint1..3``; a file: every hinge and slide joint in model order),
its initial position (PUMA: the paper's; a file: ``qpos0``), at rest, unlimited.

Publishes ``joint_states`` (``sensor_msgs/JointState``: names, position, velocity and the
torque actually applied over the previous step as effort) and, in lock-step mode, ``/clock``;
subscribes to ``effort_controller/commands`` (``std_msgs/Float64MultiArray``, one value per
joint in the order of the read-only ``joints`` parameter). The loop's names are relative, so
``--ros-args -r __ns:=/left`` moves them (``/left/joint_states``); ``/clock`` stays global.
Wrong-size or non-finite commands are counted and logged (rate-limited), never applied
(DESIGN.md section 4).

Modes (read-only ``mode`` parameter):

``lockstep`` (default)
    One physics step per received command. State k (stamp ``k h`` in simulated time) is
    published, the plant waits for the command that answers it, steps, publishes state k+1.
    Deterministic and as fast as the loop allows. The first state is published once
    ``wait_for_subscribers`` subscribers of the states and a publisher of commands are
    matched; a state that gets
    no answer within ``resend_timeout`` is published again (same stamp; the controller answers
    a repeated stamp with its last command).
``realtime``
    A 1 kHz wall-clock timer steps the physics with the latest command held (zero-order hold);
    stamps are the node's clock. Late periods and periods without a new command are counted.
    After a stall the timer's catch-up calls are skipped (counted): the simulation then runs
    behind the wall clock rather than bursting states at the controller.

``command_latency_steps`` = N > 0 emulates a slow link (the kernel here has no ``netem``): each
command is applied N steps late. The plant keeps a FIFO of the last N commands and applies the
one received N steps ago (zeros until the FIFO is full); in lock-step it still advances one
step per received command, so a run stays deterministic. In real-time mode the FIFO holds the
command of each of the last N ticks. docs/deployment.md measures what TDE tolerates.

``duration`` > 0 ends the node (exit status 0) once that much simulated time has elapsed.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from sim_plant.disturbance import DISTURBANCES, make_disturbance
from sim_plant.friction import FRICTION_MODELS, StribeckFriction, make_friction
from sim_plant.plants import BUILTIN_MODEL, INTEGRATOR_NAMES, load_plant_model
from sim_plant.puma560 import Puma560
from sim_plant.sensor import SENSOR_KEYS, Sensor, sensor_settings
from sim_plant.simulator import Simulator
from tde_control.compiled import compile_kernels_in_background
from tde_control.errors import ConfigError, PlantDivergedError
from tde_control.nodes.common import (
    EVENT_QOS,
    EXECUTORS,
    LOOP_QOS,
    LogThrottle,
    SourceWatch,
    descriptor,
    ns_to_stamp,
    optional_value,
    run_node,
)
from tde_control.nodes.wire import Float64ArrayDecoder, JointStateEncoder

if TYPE_CHECKING:
    from sim_plant.mujoco_plant import MujocoSimulator


__all__ = ["MODES", "PlantNode", "main"]

MODES = ("lockstep", "realtime")
STATES = "joint_states"  # relative: in the node's namespace
COMMANDS = "effort_controller/commands"
SOURCE_CHECK_PERIOD_S = 0.1  # how often exclusive_inputs counts the commanders
# After the last step, keep receiving until no command came for _QUIET_NS (at most _DRAIN_NS),
# so that the commands answering the last states are delivered and counted, not cut off.
_QUIET_NS = 200_000_000
_DRAIN_NS = 3_000_000_000
_STATUS_WAIT_NS = 500_000_000  # longest wait for a reader of the "finished" status
_HANDSHAKE_NS = 100_000_000  # re-send the first state every 0.1 s until it is answered
_D = ParameterType


class PlantNode(Node):
    """Thin ROS shell around one plant: :class:`~sim_plant.simulator.Simulator` (the PUMA) or
    :class:`~sim_plant.mujoco_plant.MujocoSimulator` (a model file)."""

    node_name = "plant"

    def __init__(self) -> None:
        super().__init__(self.node_name)
        ro = {"read_only": True}
        stribeck = StribeckFriction()
        declared = {
            "model": (BUILTIN_MODEL, descriptor(
                "the arm: puma560 (built-in AKB model) or an MJCF/URDF file (a path, or "
                "package://tde_control/<path>)", _D.PARAMETER_STRING, **ro)),
            "integrator": ("RK4", descriptor("a model file's MuJoCo integrator",
                                             _D.PARAMETER_STRING, **ro,
                                             constraints="one of " + ", ".join(INTEGRATOR_NAMES))),
            "use_model_actuators": (False, descriptor(
                "keep a model file's own actuators (default: disabled, they would fight the "
                "controller)", _D.PARAMETER_BOOL, **ro)),
            "joints": (Parameter.Type.STRING_ARRAY, descriptor(
                "joint names (command order); unset: the model's (puma560: joint1..3; a file: "
                "every hinge and slide joint)", _D.PARAMETER_STRING_ARRAY, **ro)),
            "mode": ("lockstep", descriptor("lockstep | realtime", _D.PARAMETER_STRING, **ro,
                                            constraints="one of " + ", ".join(MODES))),
            "period": (0.001, descriptor("integration step = publish period (s)",
                                         _D.PARAMETER_DOUBLE, **ro, low=1e-5, high=0.1)),
            "friction": ("none", descriptor("friction model", _D.PARAMETER_STRING, **ro,
                                            constraints="one of " + ", ".join(FRICTION_MODELS))),
            **{
                f"friction_{key}": (
                    getattr(stribeck, key),
                    descriptor(f"Stribeck {what} (eq. 11): a number, or one per joint on a "
                               "model file's arm", _D.PARAMETER_DOUBLE, **ro,
                               dynamic_typing=True),
                )
                for key, what in (
                    ("b0", "Coulomb level b0 (N m)"), ("b1", "static excess b1 (N m)"),
                    ("b2", "speed level b2 (N m)"), ("psi1", "decay psi1 (s/rad)"),
                    ("psi2", "decay psi2 (s/rad)"),
                )
            },
            "friction_scale": (1.0, descriptor(
                "stribeck: multiplies b0, b1, b2 (robustness studies)", _D.PARAMETER_DOUBLE,
                **ro, low=0.0, high=100.0)),
            "disturbance": ("zero", descriptor("disturbance preset", _D.PARAMETER_STRING, **ro,
                                               constraints="one of " + ", ".join(DISTURBANCES))),
            "initial_position": (Parameter.Type.DOUBLE_ARRAY, descriptor(
                "q(0) (rad); unset: the model's (puma560: the paper's; a file: qpos0)",
                _D.PARAMETER_DOUBLE_ARRAY, **ro)),
            "initial_velocity": (Parameter.Type.DOUBLE_ARRAY, descriptor(
                "q'(0) (rad/s); unset: at rest", _D.PARAMETER_DOUBLE_ARRAY, **ro)),
            "payload": (0.0, descriptor(
                "point mass at the wrist centre (kg), unknown to the controller; rated 2.5",
                _D.PARAMETER_DOUBLE, **ro, low=0.0, high=100.0)),
            "effort_limits": (Parameter.Type.DOUBLE_ARRAY, descriptor(
                "per-joint |tau| limit (N m); unset or all 0 = unlimited",
                _D.PARAMETER_DOUBLE_ARRAY, **ro)),
            "duration": (0.0, descriptor("stop after this much simulated time (s); 0 = never",
                                         _D.PARAMETER_DOUBLE, **ro, low=0.0, high=1e9)),
            "wait_for_subscribers": (1, descriptor(
                "subscribers of /joint_states to wait for before the first state (a recorder "
                "counts too)", _D.PARAMETER_INTEGER, **ro)),
            "command_timeout": (0.1, descriptor(
                "realtime: no command for this long -> zero torque until one arrives (s)",
                _D.PARAMETER_DOUBLE, **ro, low=0.001, high=60.0)),
            "resend_timeout": (1.0, descriptor("lockstep: re-publish an unanswered state (s)",
                                               _D.PARAMETER_DOUBLE, **ro, low=0.01, high=60.0)),
            "exclusive_inputs": (True, descriptor(
                "more than one publisher on /effort_controller/commands is a fault: their "
                "commands are ignored (realtime: zero torque; lockstep: the simulation waits) "
                "until only one is left", _D.PARAMETER_BOOL, **ro)),
            "noise_sd": ([0.0, 0.0], descriptor(
                "measurement noise in the published states: standard deviations on q (rad) and "
                "q' (rad/s); the simulated arm is not affected", _D.PARAMETER_DOUBLE_ARRAY, **ro)),
            "noise_seed": (0, descriptor("seed of the measurement noise (and of the encoders' "
                                         "phases)", _D.PARAMETER_INTEGER, **ro)),
            "sensor": ("ideal", descriptor(
                "what the published states measure: a profile of config/sensors.yaml (ideal, "
                "encoder_1e-4, ...; docs/sensing.md); the keys below replace its settings",
                _D.PARAMETER_STRING, **ro)),
            "encoder_resolution": (None, descriptor(
                "encoder rad per count at the joint (> 0): one number or one per joint; unset: "
                "the profile's", _D.PARAMETER_NOT_SET, **ro, dynamic_typing=True)),
            "velocity_source": (Parameter.Type.STRING, descriptor(
                "the published velocity: true, difference (of the quantised positions) or "
                "filtered; unset: the profile's", _D.PARAMETER_STRING, **ro)),
            "velocity_cutoff_hz": (Parameter.Type.DOUBLE, descriptor(
                "filtered: the low-pass cutoff (Hz, below the Nyquist rate); unset: the profile's",
                _D.PARAMETER_DOUBLE, **ro)),
            "sensor_delay_steps": (Parameter.Type.INTEGER, descriptor(
                "publish the measurement of this many steps earlier; unset: the profile's",
                _D.PARAMETER_INTEGER, **ro)),
            "command_latency_steps": (0, descriptor(
                "apply each command this many steps late (emulated link latency); 0 = none",
                _D.PARAMETER_INTEGER, **ro, constraints=">= 0")),
            "executor": ("events", descriptor("rclpy executor", _D.PARAMETER_STRING, **ro,
                                              constraints="one of " + ", ".join(EXECUTORS))),
        }  # fmt: skip
        for name, (default, desc) in declared.items():
            self.declare_parameter(name, default, desc)
        p = {name: optional_value(self, name) for name in declared}

        arm = load_plant_model(
            p["model"], p["joints"], h=p["period"], integrator=p["integrator"],
            use_model_actuators=p["use_model_actuators"],
        )  # fmt: skip
        self.joints = list(arm.joint_names)
        n = self.n_joints = arm.n_joints
        self.mode = p["mode"]
        if self.mode not in MODES:
            raise ConfigError(f"mode = {self.mode!r}: allowed values are {', '.join(MODES)}")
        self.executor_name = p["executor"]
        if self.executor_name not in EXECUTORS:
            raise ConfigError(
                f"executor = {self.executor_name!r}: allowed values are {', '.join(EXECUTORS)}"
            )
        if p["friction"] == "stribeck":
            friction = make_friction(
                "stribeck", p["friction_scale"],
                **{k: p[f"friction_{k}"] for k in ("b0", "b1", "b2", "psi1", "psi2")},
            )  # fmt: skip
        else:
            friction = make_friction(p["friction"], p["friction_scale"])
        limits = p["effort_limits"]
        if limits is not None and (
            len(limits) != n or any(not (np.isfinite(v) and v >= 0.0) for v in limits)
        ):
            raise ConfigError(
                f"effort_limits = {limits!r}: allowed values are {n} numbers >= 0 (one per joint)"
            )
        if limits is not None and all(v == 0.0 for v in limits):
            limits = None
        for key in ("initial_position", "initial_velocity"):
            if p[key] is not None and len(p[key]) != n:
                raise ConfigError(
                    f"{key} = {p[key]!r}: allowed values are {n} numbers (one per joint)"
                )
        q0 = arm.default_q0 if p["initial_position"] is None else p["initial_position"]
        qd0 = np.zeros(n) if p["initial_velocity"] is None else p["initial_velocity"]
        disturbance = make_disturbance(p["disturbance"], n_joints=n)
        if arm.name == BUILTIN_MODEL:
            self.sim: Simulator | MujocoSimulator = Simulator(
                model=Puma560(payload=p["payload"]),
                friction=friction,
                disturbance=disturbance,
                h=p["period"],
                effort_limits=limits,
                q0=q0,
                qd0=qd0,
            )
            # Its step ran once, as Python (the Simulator's warm-up): the compiled kernels are
            # loaded for those types in the background, the first steps run as Python meanwhile
            # (the same bits; tde_control.compiled). (A MuJoCo plant has no kernel to load.)
            compile_kernels_in_background()
        else:
            arm.check_loop_settings(p["payload"], disturbance)
            from sim_plant.mujoco_plant import MujocoSimulator  # (MuJoCo for a file only)

            self.sim = MujocoSimulator(arm, friction, effort_limits=limits, q0=q0, qd0=qd0)
        self.model_name = arm.name
        self.h = p["period"]
        self._h_ns = round(self.h * 1e9)
        self._steps_total = round(p["duration"] / self.h) if p["duration"] > 0 else None
        self._resend_ns = int(p["resend_timeout"] * 1e9)
        self._command_timeout_ns = int(p["command_timeout"] * 1e9)
        self._timed_out = False
        self._min_subscribers = int(p["wait_for_subscribers"])
        if self._min_subscribers < 1:
            raise ConfigError(
                f"wait_for_subscribers = {self._min_subscribers}: allowed values are >= 1"
            )

        noise_sd = p["noise_sd"]
        if len(noise_sd) != 2 or not all(np.isfinite(v) and v >= 0.0 for v in noise_sd):
            raise ConfigError(
                f"noise_sd = {noise_sd!r}: allowed values are 2 standard deviations >= 0"
            )
        settings = sensor_settings(
            p["sensor"], {k: p[k] for k in SENSOR_KEYS},
            (float(noise_sd[0]), float(noise_sd[1])),
        )  # fmt: skip
        self._sensor = Sensor([settings], [int(p["noise_seed"])], n, self.h)
        self._latency_steps = int(p["command_latency_steps"])
        if self._latency_steps < 0:
            raise ConfigError(
                f"command_latency_steps = {self._latency_steps}: allowed values are >= 0"
            )
        # The last N commands, oldest first; zeros until N have been received.
        self._delay_line: deque[np.ndarray] = deque(
            [np.zeros(n) for _ in range(self._latency_steps)]
        )

        # Relative names: a namespace (-r __ns:=/left) moves the whole loop; /clock is global.
        self._state_pub = self.create_publisher(JointState, STATES, LOOP_QOS)
        self._clock_pub = self.create_publisher(Clock, "/clock", LOOP_QOS)
        # "running" once started, "finished" when duration is reached: the controller sees
        # that the states stopped on purpose (docs/ros_interfaces.md).
        self._status_pub = self.create_publisher(DiagnosticStatus, "~/status", EVENT_QOS)
        # A deeper queue than the loop's 10 on this side only (depth is not part of QoS
        # matching): after a stall of this process the commands that arrived meanwhile are all
        # taken (the latest one counts), none dropped.
        self._source_watch = SourceWatch(self, COMMANDS)
        self.create_subscription(
            Float64MultiArray, COMMANDS,
            self._source_watch.callback(self._on_command, self.executor_name)
            if p["exclusive_inputs"]
            else self._on_command,
            QoSProfile(reliability=LOOP_QOS.reliability, history=LOOP_QOS.history, depth=100),
            raw=True,  # CDR bytes, decoded by self._command_decoder (tde_control.nodes.wire)
        )  # fmt: skip
        self.finished = Future()
        self._throttle = LogThrottle(1.0)  # at most one line a second per kind
        # The loop's messages as CDR bytes: rclpy's message objects cost more than a step.
        self._command_decoder = Float64ArrayDecoder()
        self._state_encoder = JointStateEncoder(self.joints)
        self._state_bytes = b""  # the last state published (a re-send publishes it again)
        self._clock_msg = Clock()
        self._latest: np.ndarray = np.zeros(n)
        self._new_command = False
        self._started = False
        self._first_stamp_ns = 0
        self._stopping = False
        self._last_publish = 0
        self._first_publish = 0
        self._loop_ns = 0
        self._last_command_ns = 0
        self._stop_ns = 0
        self._rtt_ns = np.zeros(1 << 16, dtype=np.int64)  # ring buffer of round trips
        self.steps = 0
        self._extra_answers = 0  # re-sends of the current state (answers that may come twice)
        self._stale_answers = 0  # answers of the previous state still expected
        self._answered: bytes | None = None
        self.duplicate_answers = 0
        self.states_published = 0
        self.commands_received = 0
        self.rejected_commands = 0
        self.missing_commands = 0
        self.late_periods = 0
        self.skipped_ticks = 0
        self.command_timeouts = 0
        self.conflicting_commands = 0
        self.multiple_sources = 0
        self.resends = 0
        self._stamp_ns = 0
        self._last_tick: int | None = None
        self._tick_timer = None
        self.create_timer(0.05, self._watchdog)
        if p["exclusive_inputs"]:
            self._check_sources()
            self.create_timer(SOURCE_CHECK_PERIOD_S, self._check_sources)
        what = "PUMA 560" if arm.name == BUILTIN_MODEL else f"MuJoCo model {arm.name}"
        self.get_logger().info(
            f"{what} plant, joints {self.joints}, mode {self.mode}, friction {friction.name}, "
            f"h = {self.h:g} s"
        )

    # -- publishing ---------------------------------------------------------------------------

    def _publish_state(self, stamp_ns: int, resend: bool = False) -> None:
        """Publish the state (a re-sent state is the same message, measurement noise included).

        Each new state goes through the sensor (``sensor`` and its keys, ``noise_sd``:
        :class:`~sim_plant.sensor.Sensor`, encoders, velocity, delay, noise), as
        ``simulate(sensor=, noise_sd=, noise_seed=)`` does for its law, so a lock-step run sees
        the same measurements as the in-process one.
        """
        if not resend:
            st = self.sim.state
            q, qd = self._sensor.measure(self.steps, st.q[None], st.qd[None])
            q, qd = q[0], qd[0]
            self._state_bytes = self._state_encoder.encode(stamp_ns, q, qd, self.sim.applied_torque)
        self._state_pub.publish(self._state_bytes)
        if resend:
            self.resends += 1
        else:
            self.states_published += 1
            if self.states_published == 1:
                self._first_publish = time.monotonic_ns()
        if self.mode == "lockstep":
            ns_to_stamp(stamp_ns, self._clock_msg.clock)
            self._clock_pub.publish(self._clock_msg)
        self._last_publish = time.monotonic_ns()

    def _sim_stamp_ns(self) -> int:
        return self.steps * self._h_ns

    def _delayed(self, tau: np.ndarray) -> np.ndarray:
        """``tau`` into the FIFO of ``command_latency_steps``; the command due now out of it."""
        if not self._latency_steps:
            return tau
        self._delay_line.append(tau)
        return self._delay_line.popleft()

    def _step(self, tau: np.ndarray) -> bool:
        """One physics step; False (and the node finishes) if the plant diverged or is done."""
        tau = self._delayed(tau)
        try:
            self.sim.step(tau)
        except PlantDivergedError as err:
            self.get_logger().error(str(err))
            self._finish()
            return False
        self.steps += 1
        return True

    def _finish(self) -> None:
        """Stop stepping; end the spin after a short linger so that messages in flight (the
        last states, the commands answering them) are delivered and counted, not cut off."""
        if not self._stopping:
            self._stopping = True
            self._publish_status(
                "finished", f"duration reached: {self.steps} steps ({self.steps * self.h:g} s "
                "simulated); no more states"
            )  # fmt: skip
            self._loop_ns = self._last_publish - self._first_publish
            self._stop_ns = time.monotonic_ns()
            self._drain_timer = self.create_timer(0.05, self._drain)

    def _publish_status(self, state: str, detail: str) -> None:
        """``~/status``: the run's state, its first state's stamp and the period (a recording
        that missed the first states can tell how many: docs/analysis.md), the run's planned
        ``duration_s`` (0: none; a run cut short is told from one that ended), and the ``mode``: a
        controller must not send a lock-step plant a command that answers no state (it would
        be taken as the answer to the next state, every later command one state late)."""
        values = {"detail": detail, "first_stamp_ns": self._first_stamp_ns,
                  "period_ns": round(self.h * 1e9), "mode": self.mode,
                  "duration_s": (self._steps_total or 0) * self.h}  # fmt: skip
        self._status_pub.publish(DiagnosticStatus(
            level=DiagnosticStatus.OK, name="tde_control: plant", message=state,
            hardware_id="tde_control",
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        ))  # fmt: skip

    def _drain(self) -> None:
        now = time.monotonic_ns()
        quiet = now - max(self._last_command_ns, self._stop_ns) > _QUIET_NS
        # ... and the "finished" status has a reader: on a short run the status topic may be
        # matched after the states were, and a transient-local message dies with its writer.
        # (A loop whose controller reads no status waits _STATUS_WAIT_NS for nobody.)
        told = self._status_pub.get_subscription_count() > 0
        told = told or now - self._stop_ns > _STATUS_WAIT_NS
        if (quiet and told) or now - self._stop_ns > _DRAIN_NS:
            self._drain_timer.cancel()
            self._end()

    def _end(self) -> None:
        if not self.finished.done():
            self.get_logger().info(
                f"finished after {self.steps} steps ({self.steps * self.h:g} s simulated); "
                f"rejected commands {self.rejected_commands}, missing {self.missing_commands}, "
                f"late periods {self.late_periods}, resends {self.resends}"
            )
            self.finished.set_result(self.steps)

    def destroy_node(self) -> None:
        n = min(self.commands_received, len(self._rtt_ns))
        rtt = self._rtt_ns[:n] if n else np.zeros(1, dtype=np.int64)
        p50, p99 = (int(v) for v in np.percentile(rtt, [50, 99]) // 1000)
        self.get_logger().info(
            f"summary: states_published={self.states_published} "
            f"commands_received={self.commands_received} steps={self.steps} "
            f"rejected_commands={self.rejected_commands} missing_commands={self.missing_commands} "
            f"late_periods={self.late_periods} skipped_ticks={self.skipped_ticks} "
            f"resends={self.resends} duplicate_answers={self.duplicate_answers} "
            f"command_timeouts={self.command_timeouts} "
            f"conflicting_commands={self.conflicting_commands} "
            f"multiple_sources={self.multiple_sources} "
            f"loop_wall_us={self._loop_ns // 1000} "
            f"rtt_p50_us={p50} rtt_p99_us={p99}"
        )
        super().destroy_node()

    def _done(self) -> bool:
        return self._steps_total is not None and self.steps >= self._steps_total

    # -- commands -----------------------------------------------------------------------------

    def _on_command(self, msg: bytes) -> None:
        if self._source_watch.active:
            self.conflicting_commands += 1  # two commanders: neither command is applied
            return
        tau = self._command_decoder.decode(msg)
        if isinstance(tau, tuple):  # ("malformed", why): not a Float64MultiArray's CDR
            self._reject_command(tau[1], "malformed_command")
            return
        if len(tau) != self.n_joints or not math.isfinite(tau.sum()):  # NaN/Inf anywhere
            self._reject_command(
                f"{tau.tolist()!r}: expected {self.n_joints} finite values (order {self.joints})"
            )
            return
        self.commands_received += 1
        self._last_command_ns = time.monotonic_ns()
        # Round trip: from the publication of the latest state to the command answering it.
        self._rtt_ns[(self.commands_received - 1) % len(self._rtt_ns)] = (
            time.monotonic_ns() - self._last_publish
        )
        if self.mode == "realtime":
            self._latest = tau
            self._new_command = True
            if self._tick_timer is None and not self._stopping:
                self._last_tick = time.monotonic_ns()
                self._tick_timer = self.create_timer(self.h, self._realtime_tick)
            return
        if not self._started or self._stopping:
            return
        # A state re-sent because its answer was slow, not lost, is answered twice, the second
        # time with the same command (the controller answers a repeated stamp with its last
        # command). Taken as the answer to the next state, it would apply every command one
        # state late from then on. So after a re-send, one bit-identical command per re-send
        # is dropped; if it was in fact the next state's answer, that state is re-sent in turn
        # and answered again (a delay, never a shift).
        key = self._command_decoder.data_bytes(msg)
        if self._stale_answers and key == self._answered:
            self._stale_answers -= 1
            self.duplicate_answers += 1
            return
        self._stale_answers, self._extra_answers = self._extra_answers, 0
        self._answered = key
        if self._step(tau):
            self._stamp_ns = self._sim_stamp_ns()
            self._publish_state(self._stamp_ns)
            if self._done():
                self._finish()

    def _reject_command(self, why: str, kind: str = "rejected_command") -> None:
        """Count a command that is not applied; log it at most once a second per ``kind``."""
        self.rejected_commands += 1
        if self._throttle(kind):
            self.get_logger().warning(f"rejected command {why}")

    # -- timers -------------------------------------------------------------------------------

    def _watchdog(self) -> None:
        """Start once the peers are matched; re-send a state that got no answer.

        The first state is re-sent until it is answered in both modes: a state published
        before the subscriber's side of the connection is matched would otherwise be lost
        (reliable, volatile QoS), and in real-time mode the 1 kHz loop starts only after that
        handshake.
        """
        if self._stopping:
            return
        if not self._started:
            if self._peers_matched():
                self._started = True
                self._stamp_ns = (
                    self._sim_stamp_ns() if self.mode == "lockstep"
                    else self.get_clock().now().nanoseconds
                )  # fmt: skip
                self._first_stamp_ns = self._stamp_ns
                self._publish_status("running", "stepping")
                self._publish_state(self._stamp_ns)
                self.get_logger().info(
                    f"peers matched ({self._state_pub.get_subscription_count()} subscriber(s) "
                    "of the states, a publisher of commands): first state published"
                )
            return
        waited = time.monotonic_ns() - self._last_publish
        if self.commands_received == 0 and waited > _HANDSHAKE_NS:
            self._extra_answers += 1
            self._publish_state(self._stamp_ns, resend=True)
        elif self.mode == "lockstep" and waited > self._resend_ns:
            self._extra_answers += 1
            # (several commanders: reported already)
            if not self._source_watch.active and self._throttle("resend"):
                self.get_logger().warning(
                    f"no command for the state at step {self.steps}: re-sending it"
                )
            self._publish_state(self._stamp_ns, resend=True)

    def _check_sources(self) -> None:
        """``exclusive_inputs``: more than one publisher on /effort_controller/commands is a
        fault (one ERROR line names their nodes; commands ignored) until only one is left."""
        watch = self._source_watch
        event = watch.check()
        if event == "began":
            self.multiple_sources += 1
        elif event == "named":
            what = "zero torque" if self.mode == "realtime" else "the simulation waits"
            self.get_logger().error(
                f"{len(watch.sources)} publishers on {watch.topic} ({', '.join(watch.sources)}): "
                f"their commands are ignored ({what}) until only one is left"
            )
        elif event == "ended":
            self._last_command_ns = time.monotonic_ns()  # the command timeout starts again
            remaining = ", ".join(watch.remaining) or "none"
            self.get_logger().info(
                f"one source on {watch.topic} again (publishers: {remaining}): resuming"
            )

    def _peers_matched(self) -> bool:
        return (
            self._state_pub.get_subscription_count() >= self._min_subscribers
            and self.count_publishers(self._source_watch.topic) > 0
        )

    def _realtime_tick(self) -> None:
        if self._stopping:
            return
        now = time.monotonic_ns()
        if self._last_tick is not None:
            if now - self._last_tick < self._h_ns // 2:
                # rcl fires a late timer back to back to catch up; a burst of states would
                # overflow the subscriber's queue (keep last 10). Skip: after a stall the
                # simulation runs behind the wall clock instead (counted as a late period).
                self.skipped_ticks += 1
                return
            if now - self._last_tick > 1.5 * self._h_ns:
                self.late_periods += 1
        self._last_tick = now
        if not self._new_command:
            self.missing_commands += 1
        self._new_command = False
        if self._source_watch.active:
            self._latest = np.zeros(self.n_joints)  # as the command timeout does, reported
        elif now - self._last_command_ns > self._command_timeout_ns:
            if not self._timed_out:
                self._timed_out = True
                self.command_timeouts += 1
                self.get_logger().warning(
                    f"no command for {(now - self._last_command_ns) / 1e9:.3f} s: "
                    "applying zero torque until commands resume"
                )
            self._latest = np.zeros(self.n_joints)
        elif self._timed_out:
            self._timed_out = False
            self.get_logger().info("commands resumed")
        if self._step(self._latest):
            self._stamp_ns = self.get_clock().now().nanoseconds
            self._publish_state(self._stamp_ns)
            if self._done():
                self._finish()


def main(args: Sequence[str] | None = None) -> int:
    return run_node(PlantNode, args)


if __name__ == "__main__":
    sys.exit(main())
