"""The ``controller`` node: JointState in, effort command out, one control law in between.

``ros2 run tde_control controller --ros-args -p controller:=fotsmc_pid``

Subscribes to ``joint_states`` (joints mapped by name), runs the chosen law of
:data:`tde_control.control.laws.LAWS` on each state, publishes the command on
``effort_controller/commands`` (``std_msgs/Float64MultiArray``, one value per joint in the
order of the read-only ``joints`` parameter: the forward_command_controller convention), the
reference on ``~/reference`` (``/controller/reference``; JointState with the state's stamp:
desired position and velocity, and as effort the torque commanded for that state) and loop
health on ``/diagnostics`` at 1 Hz (DESIGN.md section 4). The loop's names are relative: a
namespace (``-r __ns:=/left``) moves them; ``/diagnostics`` stays global.

Time comes from the states' header stamps, never from the node's clock: the reference time is
the stamp minus the stamp of the first state after start, so a lock-step run gives the same
numbers however fast the machine is, and epoch-stamped states of a real robot work too.

The reference is the preset ``trajectory`` until a ``trajectory_msgs/JointTrajectory`` arrives
on ``~/joint_trajectory`` or a ``~/follow_joint_trajectory`` goal
(:mod:`tde_control.nodes.trajectory`, docs/trajectories.md, docs/moveit.md). The node is a
lifecycle node: configure validates the parameters and builds the law, activate subscribes and
commands, deactivate sends a zero as its last command (and aborts a running goal);
``autostart`` (default true) does configure and activate at start.

Parameters: ``controller`` (the law), ``<law>.<name>`` for every parameter of every law
(defaults: ``config/controllers.yaml``, the paper's Table 1), and read-only ``joints``,
``period``, ``trajectory``, ``executor``, ``autostart``, ``runtime_changes`` and the trajectory
input's (``allow_partial_joints_goal``, ``position_limits``, ``constraints.*``,
``trajectory_file``). A change of ``controller`` or of the active law's
gains at runtime is validated in the set-parameters callback (refused with the reason if
invalid, nothing changes) and takes effect between two steps. The new law is warm-started:
its TDE from the last sample (PreviousSample), its fractional memories and integrals from the
error history since start (``seed``; the last ``switch_history`` s of it, 600 by default, held
in memory allocated at start-up), so it commands what it would in steady state.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tde_control import __version__
from tde_control.compiled import compile_kernels_in_background, kernels_state
from tde_control.control.history import ErrorHistory
from tde_control.control.joint_trajectory import ReferenceSchedule
from tde_control.control.laws import LAWS, ControlLaw, law_class
from tde_control.control.laws.base import PreviousSample, tde_lag_warning
from tde_control.control.parameters import validate_params
from tde_control.control.trajectory import (
    TRAJECTORY_PARAMETERS,
    Reference,
    trajectory_for_joints,
)
from tde_control.errors import ConfigError
from tde_control.nodes.common import (
    EVENT_QOS,
    LOOP_QOS,
    LogThrottle,
    SourceWatch,
    optional_value,
    param_value,
    run_node,
)
from tde_control.nodes.controller_parameters import ON_FAULT, declare_controller_parameters
from tde_control.nodes.trajectory import (
    LastState,
    TrajectoryInputs,
)
from tde_control.nodes.wire import Float64ArrayEncoder, JointStateDecoder, JointStateEncoder

__all__ = ["ControllerNode", "main"]

FAULT_KINDS = (
    "malformed", "names", "lengths", "nonfinite", "time_backwards", "position_jump",
    "nonfinite_command", "state_timeout", "multiple_sources",
)  # fmt: skip
SOURCE_CHECK_PERIOD_S = 0.1  # how often exclusive_inputs counts the publishers of /joint_states
RESULT_LINGER_S = 0.25  # spinning after a goal's last result at the process's end
_WINDOW = 1000  # compute times of the p50/p99 of /diagnostics (the last second at 1 kHz)
_RING = 1 << 16  # compute times kept for the summary line's p50/p99 (65 s at 1 kHz)


@dataclass(frozen=True)
class _AnsweredState:
    """:class:`~tde_control.nodes.trajectory.LastState` of the controller."""

    stamp_ns: int
    q: np.ndarray
    qd: np.ndarray
    ref: Reference
    tau: np.ndarray


class ControllerNode(LifecycleNode):
    """Thin ROS shell around one :class:`~tde_control.control.laws.ControlLaw`, managed
    (``rclpy.lifecycle``): configure validates the parameters and builds the law, activate
    subscribes to the states and the trajectories and commands, deactivate stops commanding
    (its last command is a zero). ``autostart`` (default true) configures and activates at
    start; a bad parameter then exits 2 with its one line (docs/trajectories.md)."""

    node_name = "controller"

    def __init__(self) -> None:
        super().__init__(self.node_name)
        self.joints, self.executor_name = declare_controller_parameters(self)
        self.n_joints = len(self.joints)
        self.active = False
        self.lifecycle_state = "unconfigured"
        self.law: ControlLaw | None = None
        self._pending: ControlLaw | None = None
        self._configure_error = ""
        self._state_sub: Any = None
        self._source_timer: Any = None
        self._source_watch: SourceWatch | None = None
        self._cmd_pub = self.create_publisher(
            Float64MultiArray, "effort_controller/commands", LOOP_QOS
        )
        # Relative names (a namespace moves the loop); the reference is the node's own.
        self._ref_pub = self.create_publisher(JointState, "~/reference", LOOP_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.trajectories = TrajectoryInputs(self)
        # The plant says when its run ended on purpose (duration reached): then states stop
        # and that is not a fault (docs/reliability.md); when a run begins, with its first
        # stamp (a new run, cold, from that state); and its mode: a lock-step plant is sent
        # commands only in answer to its states.
        self.plant_finished = ""
        self.plant_mode = ""
        self._announced_first_ns: int | None = None
        self.create_subscription(DiagnosticStatus, "plant/status", self._on_plant_status,
                                 EVENT_QOS)  # fmt: skip
        self.create_timer(1.0, self._publish_diagnostics)
        self.create_timer(0.01, self._watchdog)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.states_received = 0
        self.commands_sent = 0
        self.rejected = 0
        self.duplicates = 0
        self.saturated = 0
        self.fault_commands = 0
        self.faults = dict.fromkeys(FAULT_KINDS, 0)
        self._compute_ns = np.zeros(_RING, dtype=np.int64)  # ring of the law steps' times
        self._computed = 0
        self._throttle = LogThrottle(1.0)  # at most one line a second per fault kind
        # The 1 kHz path reads and writes the loop's messages as CDR bytes (raw subscription,
        # bytes published): rclpy's message objects cost more than the law (nodes/wire.py).
        self._state_decoder = JointStateDecoder(self.joints)
        self._cmd_encoder = Float64ArrayEncoder(self.n_joints)
        self._ref_encoder = JointStateEncoder(self.joints)
        self._reset_loop_state()

    def start(self) -> None:
        """``autostart``: configure and activate (ConfigError with the reason if configure
        fails). :func:`~tde_control.nodes.common.run_node` calls this once every parameter of
        the process is declared and the command line checked, so that nothing is declared
        while the node is active (``runtime_changes:=false`` would refuse it)."""
        if self.get_parameter("autostart").value:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise ConfigError(self._configure_error)
            self.trigger_activate()

    # -- lifecycle ----------------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._configure()
        except ConfigError as err:
            self._configure_error = str(err)
            if not self.get_parameter("autostart").value:  # (under autostart: exit 2 with it)
                self.get_logger().error(f"configure failed: {err}")
            return TransitionCallbackReturn.FAILURE
        self.lifecycle_state = "inactive"
        return TransitionCallbackReturn.SUCCESS

    def _configure(self) -> None:
        """Validate every parameter and build the law (raises ConfigError, changes nothing)."""
        n = self.n_joints
        h = float(self.get_parameter("period").value)
        traj_name = self.get_parameter("trajectory").value
        traj_values = {
            key: optional_value(self, f"{traj_name}.{key}")
            for key in TRAJECTORY_PARAMETERS.get(traj_name, {})
        }
        # hold without a position: built at the first state, from its measured position.
        holds_first = traj_name == "hold" and traj_values["position"] is None
        preset = (
            None
            if holds_first
            else trajectory_for_joints(traj_name, traj_values, n, first_position=None)
        )
        limits = optional_value(self, "effort_limits")
        if limits is not None and (
            len(limits) != n or any(not np.isfinite(v) or v < 0 for v in limits)
        ):
            raise ConfigError(
                f"effort_limits = {limits!r}: allowed values are {n} numbers >= 0 (one per joint)"
            )
        on_fault = self.get_parameter("on_fault").value
        if on_fault not in ON_FAULT:
            raise ConfigError(f"on_fault = {on_fault!r}: allowed values are hold, zero")
        self.trajectories.configure()
        self.h = h
        law = self._build_law(self._current_params())
        # One step runs the law's kernels as Python, which records the types the compiled code
        # is then loaded for in the background (~0.8 s; the first steps run as Python
        # meanwhile, the same bits: tde_control.compiled). The law is reset cold at the first
        # state of a run (_on_state), so this step leaves nothing behind.
        zero = np.zeros(n)
        law.step(zero, zero, Reference(zero, zero, zero))
        compile_kernels_in_background()
        self._traj_name, self._traj_values, self._preset = traj_name, traj_values, preset
        self._limits = None if limits is None or all(v == 0 for v in limits) else np.array(limits)
        self.on_fault = on_fault
        self.hold_s = float(self.get_parameter("fault_hold_time").value)
        self.state_timeout_s = float(self.get_parameter("state_timeout").value)
        self.max_speed = float(self.get_parameter("max_joint_speed").value)
        self.exclusive_inputs = bool(self.get_parameter("exclusive_inputs").value)
        self.law, self._pending = law, None
        # e_k since t0 (the last switch_history s of it), to seed a law switched in.
        history_s = float(self.get_parameter("switch_history").value)
        self._errors = ErrorHistory(max(1, round(history_s / self.h)), n_channels=n)
        self.get_logger().info(
            f"law {self.law.name} (accel_source "
            f"{self.law.params.get('accel_source', 'n/a')}), joints {self.joints}"
        )

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """A new run from the next state: t0, the law cold, the preset (or the first measured
        position held) until a commanded trajectory arrives."""
        assert self.law is not None
        self._source_watch = SourceWatch(self, "joint_states")
        self._state_sub = self.create_subscription(
            JointState,
            "joint_states",
            self._source_watch.callback(self._on_state, self.executor_name)
            if self.exclusive_inputs
            else self._on_state,
            LOOP_QOS,
            raw=True,  # CDR bytes, decoded by self._state_decoder
        )
        self.trajectories.activate()
        self._begin_run()
        if self.exclusive_inputs:
            self._check_sources()
            self._source_timer = self.create_timer(SOURCE_CHECK_PERIOD_S, self._check_sources)
        self.active = True
        self.lifecycle_state = "active"
        self.get_logger().info("active: commanding from the next state")
        return TransitionCallbackReturn.SUCCESS

    def _begin_run(self) -> None:
        """A new run from the next state, as at activation: t0 taken from it, the law reset
        cold at it, no error history, no command held from before, the preset reference (or
        the first measured position held) and the ``trajectory_file`` pending."""
        self._reset_loop_state()
        self._errors.clear()
        self.schedule = None if self._preset is None else ReferenceSchedule(self._preset)
        self.trajectories.begin_run()

    def _reset_loop_state(self) -> None:
        self._t0_ns: int | None = None
        self._last_stamp_ns: int | None = None
        self._last_qd: np.ndarray | None = None
        self._last_q: np.ndarray | None = None
        self._last_valid_cmd: np.ndarray | None = None
        self._last_valid_ns = 0
        self._last_ref: Reference | None = None  # of the last state answered with the law
        self._stale = False
        self._reinit = False
        self._zero_sent = False
        self.schedule: ReferenceSchedule | None = None

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp of the last valid state (None before the first of this activation)."""
        return self._last_stamp_ns

    @property
    def last_state(self) -> LastState | None:
        """The last state answered with the law's command (None before the first): what the
        action's feedback and ``~/controller_state`` report, at their own rates."""
        if self._last_ref is None or self._last_valid_cmd is None:
            return None
        return _AnsweredState(self._last_stamp_ns, self._last_q, self._last_qd, self._last_ref,
                              self._last_valid_cmd)  # fmt: skip

    @property
    def t0_ns(self) -> int | None:
        """Stamp of the first state of this activation: reference time 0."""
        return self._t0_ns

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_commanding("the controller was deactivated")
        self.lifecycle_state = "inactive"
        self.get_logger().info("inactive: a zero command sent, no more commands")
        return TransitionCallbackReturn.SUCCESS

    def _stop_commanding(self, why: str) -> None:
        """Leave the active state: unsubscribe, abort a running goal with ``why``, and a zero
        command as the last one."""
        if not self.active:
            return
        self.active = False
        self.destroy_subscription(self._state_sub)
        self.trajectories.deactivate(why)
        if self._source_timer is not None:
            self.destroy_timer(self._source_timer)
            self._source_timer = None
        self._publish_command(np.zeros(self.n_joints))

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.law, self._pending = None, None
        self.lifecycle_state = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_commanding("the controller was shut down")
        self.lifecycle_state = "finalized"
        return TransitionCallbackReturn.SUCCESS

    # -- parameters ---------------------------------------------------------------------------

    def _current_params(self, changes: dict[str, Any] | None = None) -> dict[str, Any]:
        """The full parameter snapshot (law name and every law's section), with ``changes``."""
        changes = changes or {}
        name = changes.get("controller", self.get_parameter("controller").value)
        sections: dict[str, dict[str, Any]] = {}
        for law, cls in LAWS.items():
            sections[law] = {}
            for spec in cls.SPECS:
                key = f"{law}.{spec.name}"
                value = param_value(changes[key]) if key in changes else optional_value(self, key)
                if value is not None:  # unset (a vector of another arm): missing
                    sections[law][spec.name] = value
        return {"controller": name, **sections}

    def _build_law(self, snapshot: dict[str, Any]) -> ControlLaw:
        """Validate a snapshot and build the law it selects (raises ConfigError)."""
        name = snapshot["controller"]
        cls = law_class(name)
        params = validate_params(name, cls.SPECS, snapshot[name], self.n_joints)
        if params.get("accel_source") == "true":
            raise ConfigError(
                f"{name}.accel_source = 'true': the plant acceleration is an oracle of the "
                "in-process simulator, not available on a ROS graph; allowed: soed, backdiff, "
                "filtered"
            )
        law = cls(params, self.h)
        warning = tde_lag_warning(params, self.h, self.n_joints)
        if warning is not None:
            self.get_logger().warning(f"{name}: {warning}")
        return law

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a runtime change; the new law is swapped in at the start of the next step.
        With ``runtime_changes`` false nothing changes while active; unconfigured, the values
        are validated at configure."""
        if self.active and not self.get_parameter("runtime_changes").value:
            return SetParametersResult(
                successful=False,
                reason="runtime_changes is false: no parameter changes while the controller is "
                "active (deactivate, cleanup, set, configure, activate)",
            )
        changes = {p.name: param_value(p.value) for p in params}
        law_keys = [k for k in changes if k == "controller" or k.split(".", 1)[0] in LAWS]
        if not law_keys or self.law is None:
            return SetParametersResult(successful=True)
        try:
            candidate = self._build_law(self._current_params(changes))
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        active = changes.get("controller", self.law.name)
        if any(k == "controller" or k.startswith(active + ".") for k in law_keys):
            self._pending = candidate
        return SetParametersResult(successful=True)

    # -- the loop -----------------------------------------------------------------------------

    def _reject(self, kind: str, why: str) -> None:
        """Count and log (at most once a second) a rejected state; answer it by the policy."""
        self.rejected += 1
        self.faults[kind] += 1
        if self._throttle(kind):
            self.get_logger().warning(f"rejected JointState ({kind}): {why}")
        self._publish_fault_command()

    def _fault_command(self) -> np.ndarray:
        """``on_fault``: the last valid command while it is younger than ``fault_hold_time``
        (policy ``hold``), zero torque after that or at once (policy ``zero``)."""
        age = (time.monotonic_ns() - self._last_valid_ns) / 1e9
        if self.on_fault == "hold" and self._last_valid_cmd is not None and age <= self.hold_s:
            return self._last_valid_cmd
        return np.zeros(self.n_joints)

    def _publish_command(self, tau: np.ndarray) -> None:
        self._cmd_pub.publish(self._cmd_encoder.encode(tau))
        self.commands_sent += 1

    def _publish_fault_command(self) -> np.ndarray:
        """Publish the ``on_fault`` command; returns it."""
        tau = self._fault_command()
        self._publish_command(tau)
        self.fault_commands += 1
        return tau

    def _new_run(self, stamp_ns: int) -> bool:
        """Whether the state at ``stamp_ns`` is the first of a new run of the plant: the first
        stamp the plant announced on ``plant/status``, or a stamp going back after the plant
        said it finished or after a state timeout (a restarted plant's clock starts again at
        0). Not a repeated stamp: that is a re-sent state (docs/reliability.md)."""
        last = self._last_stamp_ns
        if last is None:  # the first state since activation (the run the plant announced)
            if stamp_ns == self._announced_first_ns:
                self._announced_first_ns = None
            return False
        if stamp_ns == last:
            return False
        if stamp_ns == self._announced_first_ns:
            return True
        return stamp_ns < last and (self._stale or bool(self.plant_finished))

    def _parse(self, data: bytes):
        """(q, qd, tau_prev, stamp_ns, new_run) of a valid state, or (kind, reason) of an
        invalid one."""
        state = self._state_decoder.decode(data)
        if len(state) == 2:
            return state  # malformed, names, lengths
        stamp_ns, q, qd, effort = state
        if self._source_watch is not None:
            self._source_watch.note_order(stamp_ns)  # (streams told apart by their stamps)
        if not math.isfinite(q.sum() + qd.sum()):  # one check: NaN or Inf anywhere
            return "nonfinite", "non-finite position or velocity"
        new_run = self._new_run(stamp_ns)
        if self._last_stamp_ns is not None and self._last_q is not None and not new_run:
            if stamp_ns < self._last_stamp_ns:
                return "time_backwards", (
                    f"stamp {stamp_ns} ns is older than the last state {self._last_stamp_ns} ns"
                )
            dt = (stamp_ns - self._last_stamp_ns) / 1e9
            jump = float(np.abs(q - self._last_q).max())
            # After a state timeout continuity is not assumed (the arm moved meanwhile).
            if dt > 0 and jump > self.max_speed * dt + 1e-9 and not self._stale:
                return "position_jump", (
                    f"position moved {jump:.4g} rad in {dt:.4g} s "
                    f"(max_joint_speed {self.max_speed:g} rad/s)"
                )
        tau_prev = effort if effort is not None and math.isfinite(effort.sum()) else None
        return q, qd, tau_prev, stamp_ns, new_run

    def _on_state(self, msg: bytes) -> None:
        started = time.perf_counter_ns()
        self.states_received += 1
        parsed = self._parse(msg)
        if self._source_watch.active:
            self._publish_fault_command()  # two streams interleaved: neither is the state
            return
        if len(parsed) == 2:
            self._reject(*parsed)
            return
        q, qd, tau_prev, stamp_ns, new_run = parsed
        if stamp_ns == self._last_stamp_ns:
            # The plant re-sent a state whose command it did not get: answer it again.
            self.duplicates += 1
            last = self._last_valid_cmd
            self._publish_command(np.zeros(self.n_joints) if last is None else last)
            return
        if new_run:
            # The peer restarted: a new run, cold, from its first state (t0 taken again).
            why = (
                "the plant announced a new run" if stamp_ns == self._announced_first_ns
                else "the plant finished" if self.plant_finished
                else "a state timeout"
            )  # fmt: skip
            self.plant_finished = ""  # (its "running" status may come after its states)
            self._announced_first_ns = None
            self._begin_run()
            self.get_logger().info(
                f"law {self.law.name} re-initialised: a new run from stamp {stamp_ns} ns after "
                f"{why} (plant restarted); t0 taken again, the law cold"
            )
        if self._t0_ns is None:
            self._t0_ns = stamp_ns
            self.law.reset()
        if self.schedule is None:  # hold without a position: the first measured one
            self.schedule = ReferenceSchedule(trajectory_for_joints(
                "hold", self._traj_values, self.n_joints, first_position=q
            ))  # fmt: skip
            self.get_logger().info(f"holding the first measured position {q.tolist()}")
        t = (stamp_ns - self._t0_ns) / 1e9
        self.trajectories.on_state(stamp_ns)
        ref = self.schedule.evaluate(t)
        if self._pending is not None:
            self._switch(tau_prev)
        elif self._reinit:
            self._reinitialise(qd, tau_prev)
        self._record_error(q - ref.q)
        tau = self.law.step(q, qd, ref, tau_prev)
        self._last_stamp_ns = stamp_ns
        self._last_q = q
        self._last_qd = qd
        if not math.isfinite(tau.sum()):
            # Never publish it; the law's state is poisoned: re-initialise at the next state.
            self.faults["nonfinite_command"] += 1
            self._reinit = True
            if self._throttle("nonfinite_command"):
                self.get_logger().error(
                    f"law {self.law.name} computed a non-finite torque: not published"
                )
            self._publish_fault_command()
            return
        if self._limits is not None:
            clipped = np.clip(tau, -self._limits, self._limits)
            if np.any(clipped != tau):
                self.saturated += 1
            tau = clipped
        self._publish_command(tau)
        self._last_valid_cmd = tau
        self._last_valid_ns = time.monotonic_ns()
        self._last_ref = ref
        if self._stale:
            self._stale = False
            self.get_logger().info("states resumed")
        # The effort is the command for this stamp: bags are self-contained.
        self._ref_pub.publish(self._ref_encoder.encode(stamp_ns, ref.q, ref.qd, tau))
        self.trajectories.check_tolerances(stamp_ns, t, q, qd, ref)
        self._compute_ns[self._computed % _RING] = time.perf_counter_ns() - started
        self._computed += 1

    def _on_plant_status(self, status: DiagnosticStatus) -> None:
        values = {kv.key: kv.value for kv in status.values}
        self.plant_mode = values.get("mode", "")
        if status.message == "finished":
            self.plant_finished = values.get("detail", "")
            self.get_logger().info(
                f"plant finished: {self.plant_finished}; no more states expected"
            )
        else:
            self.plant_finished = ""
            if status.message == "running" and values.get("first_stamp_ns", "").isdigit():
                self._announced_first_ns = int(values["first_stamp_ns"])

    def _watchdog(self) -> None:
        """``state_timeout``: no valid state for that long -> the fault policy, reported (not
        after the plant said it finished: then no state is expected).

        The fault command goes to a real-time plant (or a real arm's drive), which keeps
        applying the last command it got. A lock-step plant (its ``plant/status`` says so) is
        sent nothing: it does not advance without a command, and one that answers no state
        would be taken as the answer to its next state, so that every later command is applied
        one state late, which the TDE loop does not survive (a plant restarted under load
        diverged that way: docs/reliability.md)."""
        if not self.active or self.state_timeout_s <= 0.0 or self._last_valid_cmd is None:
            return
        if self._source_watch is not None and self._source_watch.active:
            return  # (several sources: that fault is reported and answered already)
        age = (time.monotonic_ns() - self._last_valid_ns) / 1e9
        if age <= self.state_timeout_s:
            return
        if self.plant_finished:  # stale (a restarted plant is a new run), not a fault
            self._stale = self._reinit = True
            self._zero_sent = True  # nothing to send a plant that ended its run on purpose
            return
        lockstep = self.plant_mode == "lockstep"
        if not self._stale:
            self._stale = True
            # A lock-step plant that stalled did not move meanwhile: its next state continues
            # the run, the law too (no re-initialisation, the run stays the in-process one).
            self._reinit = not lockstep
            self._zero_sent = False
            self.faults["state_timeout"] += 1
            self.get_logger().warning(
                f"no valid state for {age:.3f} s (state_timeout {self.state_timeout_s:g} s): "
                + ("lock-step plant: nothing sent, the run continues with its next state"
                   if lockstep else f"on_fault={self.on_fault}")
            )  # fmt: skip
        if not self._zero_sent and not lockstep:
            self._zero_sent = not self._publish_fault_command().any()

    def _check_sources(self) -> None:
        """``exclusive_inputs``: more than one publisher on /joint_states is a fault (the
        ``on_fault`` command answers every state, one ERROR line names the publishers' nodes)
        until only one is left; then the law restarts warm, as after a state timeout."""
        event = self._source_watch.check()
        if event == "began":
            self.faults["multiple_sources"] += 1
            self._stale = self._last_valid_cmd is not None  # continuity is not assumed after it
            self._reinit = self._stale
        elif event == "named":
            sources = self._source_watch.sources
            self.get_logger().error(
                f"{len(sources)} publishers on {self._source_watch.topic} ({', '.join(sources)}): "
                "answering "
                f"every state with on_fault={self.on_fault} until only one is left"
            )
        elif event == "ended":
            remaining = ", ".join(self._source_watch.remaining) or "none"
            self.get_logger().info(
                f"one source on {self._source_watch.topic} again (publishers: {remaining}): "
                "resuming"
            )

    def _reinitialise(self, qd: np.ndarray, tau_prev: np.ndarray | None) -> None:
        """After a timeout or a non-finite torque: restart the law from the new state, warm
        (TDE from the applied torque, memories from the error history), reference time kept."""
        self._reinit = False
        previous = PreviousSample(qd, tau_prev) if tau_prev is not None else None
        self.law.reset(previous)
        self.law.seed(self._errors.samples())
        self.get_logger().info(f"law {self.law.name} re-initialised from the current state")

    def finish(self, spin_once: Callable[[float], Any]) -> None:
        """The process ends (SIGINT, SIGTERM): a running goal is aborted with that reason and
        its result sent (spinning for at most 1.25 s); nothing else changes (no last
        command)."""
        if not self.trajectories.goals_running():
            return
        self.trajectories.end_goals("the controller process is ending")
        deadline = time.monotonic() + 1.0
        while self.trajectories.goals_running() and time.monotonic() < deadline:
            spin_once(0.01)
        # The result is written, not yet delivered: a participant destroyed at once drops it
        # (seen: the client got no result). A quarter second of spinning lets DDS send it.
        linger = time.monotonic() + RESULT_LINGER_S
        while time.monotonic() < linger:
            spin_once(0.01)

    def destroy_node(self) -> None:
        p50, p99 = self._compute_percentiles(_RING)  # over the run (its last 65 s)
        self.get_logger().info(
            f"summary: states_received={self.states_received} "
            f"commands_sent={self.commands_sent} rejected_messages={self.rejected} "
            f"duplicate_states={self.duplicates} fault_commands={self.fault_commands} "
            f"saturated_commands={self.saturated} "
            f"compute_p50_us={p50:.0f} compute_p99_us={p99:.0f} "
            + " ".join(f"{k}={v}" for k, v in self.faults.items())
            + f" law={self.law.name if self.law is not None else 'none'} "
            + self.trajectories.summary()
        )
        self.trajectories.destroy()
        super().destroy_node()

    def _switch(self, tau_prev: np.ndarray | None) -> None:
        """Swap in the pending law, warm: TDE from the last sample, memories from e history."""
        assert self._pending is not None
        self.law = self._pending
        self._pending = None
        previous = None
        if self._last_qd is not None and tau_prev is not None:
            previous = PreviousSample(self._last_qd, tau_prev)
        self.law.reset(previous)
        self.law.seed(self._errors.samples())
        self.get_logger().info(
            f"switched to law {self.law.name} at sample {self._errors.appended}, seeded with "
            f"{len(self._errors)} error samples"
            + (
                f" (the oldest {self._errors.dropped} beyond switch_history dropped)"
                if self._errors.dropped
                else ""
            )
        )

    def _record_error(self, e: np.ndarray) -> None:
        self._errors.append(e)

    def _compute_percentiles(self, last: int) -> tuple[float, float]:
        """p50 and p99 (us) of the state callback's time over the ``last`` law steps."""
        k = self._computed
        n = min(k, last, _RING)
        if not n:
            return 0.0, 0.0
        times = self._compute_ns.take(np.arange(k - n, k) % _RING) / 1e3
        p50, p99 = np.percentile(times, [50, 99])
        return float(p50), float(p99)

    def _publish_diagnostics(self) -> None:
        sources = self._source_watch.sources if self._source_watch is not None else []
        law = self.law.name if self.law is not None else "none"
        p50, p99 = self._compute_percentiles(_WINDOW)
        status = DiagnosticStatus(
            level=(
                DiagnosticStatus.ERROR
                if (self.active and self._stale) or sources
                else DiagnosticStatus.WARN
                if any(self.faults.values()) or not self.active
                else DiagnosticStatus.OK
            ),
            name="tde_control: controller",
            message=(
                f"{len(sources)} publishers on joint_states: {', '.join(sources)}"
                if sources
                else f"law {law}, {self.lifecycle_state}"
            ),
            hardware_id="tde_control",
            values=[
                KeyValue(key=k, value=str(v))
                for k, v in (
                    ("law", law),
                    ("lifecycle_state", self.lifecycle_state),
                    ("compute_p50_us", f"{p50:.1f}"),
                    ("compute_p99_us", f"{p99:.1f}"),
                    ("kernels", kernels_state()),
                    ("states_received", self.states_received),
                    ("commands_sent", self.commands_sent),
                    ("rejected_messages", self.rejected),
                    *((f"rejected_{k}", v) for k, v in self.faults.items()),
                    ("fault_commands", self.fault_commands),
                    ("saturated_commands", self.saturated),
                    ("stale", self.active and self._stale),
                    ("joint_states_publishers", ", ".join(sources)),
                    ("duplicate_states", self.duplicates),
                    *self.trajectories.diagnostics(),
                    ("version", __version__),
                )
            ],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    return run_node(ControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
