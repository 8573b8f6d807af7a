"""``~/follow_joint_trajectory`` (``control_msgs/action/FollowJointTrajectory``): MoveIt's way in.

JTC's semantics (docs/moveit.md has the table, and what differs):

- A goal is accepted only while the controller is active and its trajectory passes the topic's
  validation (the same functions, the same reasons); a goal with a multi-DOF trajectory or
  component tolerances is rejected. A rejected goal gives one ERROR line and a ``rejected``
  event on ``~/trajectory_status``, and changes nothing.
- An accepted goal is submitted to the :class:`TrajectoryFollower` as a topic message is
  (``header.stamp`` 0: the next state; later: wait), with the goal's tolerances over the
  node's (:meth:`~tde_control.control.joint_trajectory.Tolerances.resolved`). It preempts the
  running goal, whose result is sent at once (aborted, ``INVALID_GOAL``, "preempted by a new
  goal"); the new motion blends in from the current desired state.
- Cancel: ``CANCELED``; the desired state comes to rest in ``cancel_stop_time`` and holds.
- The end: ``SUCCESSFUL`` once every joint is within its goal tolerance; a path violation
  aborts with ``PATH_TOLERANCE_VIOLATED`` (the measured position held), the goal not reached
  ``goal_time`` after the last point with ``GOAL_TOLERANCE_VIOLATED``; deactivation, cleanup,
  shutdown or a new run of the plant abort with the reason.
- Feedback at ``action_monitor_rate`` from the last state answered (its stamp): desired,
  actual and error (desired - actual) per joint. Nothing of this runs in the state callback.

Finished goals are kept ``action_result_timeout`` s for a late result request, then dropped.
"""

from __future__ import annotations

from typing import Any

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future

from tde_control.control.joint_trajectory import TrajectoryRejectedError, command_from_message
from tde_control.nodes.common import ns_to_stamp
from tde_control.nodes.trajectory.follower import TrajectoryFollower, trajectory_point

__all__ = ["ActionInput", "duration_s"]

SOURCE = "goal"
ACTION_NAME = "~/follow_joint_trajectory"


def duration_s(duration: Any) -> float:
    """A ``builtin_interfaces/Duration`` in seconds (``sec`` may be negative)."""
    return duration.sec + duration.nanosec * 1e-9


def _tolerances(tolerances: Any) -> list[tuple[str, float, float, float]]:
    return [(t.name, t.position, t.velocity, t.acceleration) for t in tolerances]


class _GoalRun:
    """One accepted goal: the follower's listener, its handle, and the future its execution
    awaits: (status, error_code, error_string)."""

    def __init__(self, server: ActionInput, handle: Any) -> None:
        self.server = server
        self.handle = handle
        self.result: Future = Future()

    def started(self) -> None:
        self.server.following = self

    def ended(self, outcome: str, why: str) -> None:
        codes = self.server.types.FollowJointTrajectory.Result
        code = {
            "goal_reached": codes.SUCCESSFUL,
            "path_violated": codes.PATH_TOLERANCE_VIOLATED,
            "goal_missed": codes.GOAL_TOLERANCE_VIOLATED,
        }.get(outcome, codes.INVALID_GOAL)
        self.finish("succeed" if outcome == "goal_reached" else "abort", code, why)

    def finish(self, status: str, code: int, why: str) -> None:
        if self.server.following is self:
            self.server.following = None
        if not self.result.done():
            self.result.set_result((status, code, why))


class ActionInput:
    """The controller's FollowJointTrajectory server (from construction: goals are rejected
    until the controller is active) and its feedback."""

    def __init__(self, follower: TrajectoryFollower, types: Any) -> None:
        self.follower = follower
        self.types = types
        node = follower.node
        self.goals_received = 0
        self.goals_rejected = 0
        self.following: _GoalRun | None = None
        self._runs: dict[bytes, _GoalRun] = {}  # accepted and not finished
        self._validated: tuple[Any, Any] | None = None  # (request, submission) of the last goal
        self._feedback_timer: Any = None
        self._last_feedback_ns: int | None = None
        self._server = ActionServer(
            node, types.FollowJointTrajectory, ACTION_NAME,
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            handle_accepted_callback=self._on_accepted,
            cancel_callback=self._on_cancel,
            result_timeout=round(float(node.get_parameter("action_result_timeout").value)),
        )  # fmt: skip

    @property
    def running(self) -> int:
        """Goals accepted and not finished."""
        return len(self._runs)

    def activate(self) -> None:
        rate = float(self.follower.node.get_parameter("action_monitor_rate").value)
        self._feedback_timer = self.follower.node.create_timer(1.0 / rate, self._feedback)

    def deactivate(self) -> None:
        self.follower.node.destroy_timer(self._feedback_timer)
        self._feedback_timer = None

    def destroy(self) -> None:
        self._server.destroy()

    # -- goals --------------------------------------------------------------------------------

    def _on_goal(self, goal: Any) -> GoalResponse:
        """Accept a goal that can be followed now (its submission kept for _on_accepted)."""
        self.goals_received += 1
        follower, node = self.follower, self.follower.node
        try:
            if not node.active:
                raise TrajectoryRejectedError(
                    f"the controller is not active ({node.lifecycle_state})"
                )
            if goal.multi_dof_trajectory.joint_names or goal.multi_dof_trajectory.points:
                raise TrajectoryRejectedError("multi_dof_trajectory is not supported")
            if goal.component_path_tolerance or goal.component_goal_tolerance:
                raise TrajectoryRejectedError(
                    "component tolerances (of multi-DOF joints) are not supported"
                )
            command, stamp_ns = command_from_message(
                goal.trajectory, node.joints, allow_partial=follower.allow_partial,
                position_limits=follower.position_limits,
            )  # fmt: skip
            tolerances = follower.defaults.resolved(
                node.joints, _tolerances(goal.path_tolerance), _tolerances(goal.goal_tolerance),
                duration_s(goal.goal_time_tolerance),
            )  # fmt: skip
            follower.validate(command, stamp_ns)
        except TrajectoryRejectedError as err:
            self.goals_rejected += 1
            follower.reject(err, SOURCE)
            return GoalResponse.REJECT
        self._validated = (goal, (command, stamp_ns, tolerances))
        return GoalResponse.ACCEPT

    def _on_accepted(self, handle: Any) -> None:
        """Submit the goal now (the running one is preempted at once), then execute it."""
        request, (command, stamp_ns, tolerances) = self._validated
        self._validated = None
        assert request is handle.request
        run = _GoalRun(self, handle)
        self._runs[bytes(handle.goal_id.uuid)] = run
        self.follower.submit(command, stamp_ns, SOURCE, tolerances=tolerances, listener=run)
        handle.execute()

    async def _execute(self, handle: Any) -> Any:
        """Wait for the goal's end; set its state; its result."""
        run = self._runs[bytes(handle.goal_id.uuid)]
        status, code, why = await run.result
        del self._runs[bytes(handle.goal_id.uuid)]
        getattr(handle, status)()  # succeed, abort or canceled
        return self.types.FollowJointTrajectory.Result(error_code=code, error_string=why)

    def _on_cancel(self, handle: Any) -> CancelResponse:
        """Accept the cancel of a goal not finished: its motion comes to rest, ``CANCELED``."""
        run = self._runs.get(bytes(handle.goal_id.uuid))
        if run is None or run.result.done():
            return CancelResponse.REJECT
        self.follower.cancel(run)
        run.finish(
            "canceled", self.types.FollowJointTrajectory.Result.SUCCESSFUL,
            f"canceled: the motion comes to rest in {self.follower.stop_time:g} s and holds",
        )  # fmt: skip
        self.follower.node.get_logger().info("goal canceled: coming to rest")
        return CancelResponse.ACCEPT

    # -- feedback -----------------------------------------------------------------------------

    def _feedback(self) -> None:
        """The running goal's feedback, from the last state answered (once per state)."""
        run, state = self.following, self.follower.node.last_state
        if run is None or state is None or state.stamp_ns == self._last_feedback_ns:
            return
        self._last_feedback_ns = state.stamp_ns
        feedback = self.types.FollowJointTrajectory.Feedback()
        ns_to_stamp(state.stamp_ns, feedback.header.stamp)
        feedback.joint_names = list(self.follower.node.joints)
        feedback.desired = trajectory_point(state.ref.q, state.ref.qd, state.ref.qdd)
        feedback.actual = trajectory_point(state.q, state.qd)
        feedback.error = trajectory_point(state.ref.q - state.q, state.ref.qd - state.qd)
        run.handle.publish_feedback(feedback)

    def diagnostics(self) -> list[tuple[str, Any]]:
        return [
            ("goals_received", self.goals_received),
            ("goals_rejected", self.goals_rejected),
            ("goals_running", self.running),
        ]
