"""crane_trajectory_controller: follows joint trajectories as ros2_controllers'
joint_trajectory_controller does (Jazzy, velocity command interface), and forward commands as
forward_command_controller does, by commanding crane_dynamics on crane/command.

A commander like control_profiles: it ticks on the crane's `clock`, and on the tick t_k
publishes the command stamped t_k + 1 / rate_hz (the rates there); a clock repeated with the
same time (a lockstep crane waiting) is answered with the same command. Idle, it holds (zero
rates). The logic (checks, interpolation, shaping, tolerances, stops) is
crane_sim.runtime.trajectory's; this node converts messages and wires the executor.

Offers:
  ~/follow_joint_trajectory       control_msgs/action/FollowJointTrajectory
  ~/joint_trajectory              trajectory_msgs/msg/JointTrajectory (empty: stop and hold)
  ~/controller_state              control_msgs/msg/JointTrajectoryControllerState, every tick
  crane_velocity_controller/commands  std_msgs/msg/Float64MultiArray (the rates, in the order
                                      of the joints parameter)

  diagnostics                     diagnostic_msgs/msg/DiagnosticArray, once a wall second:
                                  goals, forward commands refused, limit stops, timeouts

Like a joint_trajectory_controller whose hardware is not up, it accepts no goal before the
crane's joint_states arrive (it says once every few seconds that it waits for them), and aborts
the active goal (INVALID_GOAL) when they stop arriving for state_timeout wall seconds. A goal
that fails its checks is rejected at goal time (accepted = False, the reason logged), as Jazzy's
controller does; with invalid_goals: abort it is accepted and aborted at once with its result
code and error_string. A new goal, a trajectory on the topic or a forward command preempts the
active goal (ABORTED, INVALID_GOAL, saying by what). The goal follows the crane's clock at any
pace: each tick answers the newest clock waiting, and a goal starts at the crane's time now.

Run: python -m crane_sim.nodes.trajectory_controller --ros-args --params-file config/X.yaml
    --params-file config/trajectory_controller.yaml
"""
from __future__ import annotations

import struct
import time
from dataclasses import replace
from typing import Any

import numpy as np
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTrajectoryControllerState
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from crane_sim import contract
from crane_sim.errors import CraneSimError
from crane_sim.model import schema
from crane_sim.nodes import _ros, conversions
from crane_sim.nodes.control_profiles import crane_parameters
from crane_sim.nodes.serialized import Template
from crane_sim.runtime import trajectory as tr
from crane_sim.runtime.throttle import Throttle

NS = tr.NS
HISTORY_TICKS = 500
"""How many ticks of commanded state are kept to advance a late joint_states to now."""
FORWARD_TOPIC = 'crane_velocity_controller/commands'
"""forward_command_controller's topic (relative, like every name of the contract)."""
CATCH_UP_PERIODS = 5
"""A clock this many command periods older than the crane's newest joint_states is skipped, with
every clock waiting but the newest: behind a fast free-running crane (a loaded machine), old
ticks' commands only come later and later (the clock's queue holds 2 s of a 50 Hz crane), and
the position feedback needs the crane's state of now."""
WATCH_PERIOD_S = 0.1
"""Period of the wall-clock watch (the crane's state, diagnostics), s."""
WAITING_LOG_PERIOD_S = 5.0
"""How often the controller says that it is still waiting for the crane's state, wall s."""
DIAGNOSTICS_PERIOD_S = 1.0
"""Period of the controller's diagnostics, wall s."""
ACTION_QUEUE_DEPTH = 1000
"""Depth of the action server's goal, cancel and result request queues (rclpy's default, 10,
kept the last 10 only: a planner sending goals at 100 a second to a busy controller lost
requests beyond them, and its client waited for their responses for ever)."""


def joint_state_arrays(data: bytes) -> tuple[list[str], tuple[float, ...], tuple[float, ...]]:
    """name, position and velocity of a sensor_msgs/JointState in CDR (little endian, as rmw
    serializes it), read directly: a tenth of rclpy's deserialization, every tick.

    Raises:
        struct.error, UnicodeDecodeError, ValueError: the bytes are not such a message.
    """
    if data[:2] != b'\x00\x01':
        raise ValueError('not little-endian CDR')
    pos = 4 + 8   # the encapsulation, header.stamp

    def align(pos: int, size: int) -> int:
        return pos + (-(pos - 4) % size)

    def string(pos: int) -> tuple[str, int]:
        pos = align(pos, 4)
        (length,) = struct.unpack_from('<I', data, pos)
        return data[pos + 4:pos + 3 + length].decode(), pos + 4 + length

    _, pos = string(pos)   # header.frame_id
    pos = align(pos, 4)
    (count,) = struct.unpack_from('<I', data, pos)
    pos += 4
    names = []
    for _ in range(count):
        name, pos = string(pos)
        names.append(name)
    arrays = []
    for _ in range(2):
        pos = align(pos, 4)
        (count,) = struct.unpack_from('<I', data, pos)
        pos = align(pos + 4, 8) if count else pos + 4
        arrays.append(struct.unpack_from(f'<{count}d', data, pos))
        pos += 8 * count
    return names, arrays[0], arrays[1]


def _ns(duration: Any) -> int:
    return int(duration.sec) * NS + int(duration.nanosec)


def goal_of(trajectory: Any, goal: Any = None) -> tr.Goal:
    """The plain Goal of a JointTrajectory message (and of a FollowJointTrajectory goal's
    tolerances). A trajectory of more than MAX_POINTS points keeps only its count."""
    points = trajectory.points
    if len(points) > tr.MAX_POINTS:
        raise tr.TrajectoryRefused(tr.ResultCode.INVALID_GOAL,
                                   f'{len(points)} points; allowed: at most {tr.MAX_POINTS}')
    plain = tuple(tr.Point(tuple(p.positions), tuple(p.velocities), tuple(p.accelerations),
                           tuple(p.effort), _ns(p.time_from_start)) for p in points)

    def tolerances(items: Any) -> tuple[tr.Tolerance, ...]:
        return tuple(tr.Tolerance(t.name, t.position, t.velocity, t.acceleration)
                     for t in items)
    if goal is None:
        return tr.Goal(tuple(trajectory.joint_names), plain, _ns(trajectory.header.stamp))
    return tr.Goal(tuple(trajectory.joint_names), plain, _ns(trajectory.header.stamp),
                   tolerances(goal.path_tolerance), tolerances(goal.goal_tolerance),
                   _ns(goal.goal_time_tolerance),
                   len(goal.multi_dof_trajectory.joint_names)
                   + len(goal.multi_dof_trajectory.points))


class TrajectoryController(Node):
    """The crane_trajectory_controller node (see the module docstring).

    Raises:
        ParameterError: a parameter is unknown or out of range, joints not the four, a shaper
            the load cannot take, or trajectory_file not a trajectory the crane can follow.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(schema.TRAJECTORY_NODE, **kwargs)
        _ros.declare(self, schema.TRAJECTORY_CONTROLLER)
        if 'use_sim_time' not in _ros._overrides(self):
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        flat = _ros.read(self, schema.TRAJECTORY_CONTROLLER)
        crane = crane_parameters(_ros.params_files(_ros.argv()))
        if crane is None:
            self.get_logger().warn('no crane_dynamics section in the params files: the '
                                   "crane's default limits and initial state are assumed")
        self.setup = tr.controller_setup(crane or {}, flat)
        self._file_plan = (tr.file_plan(self.setup, self.setup.trajectory_file)
                           if self.setup.trajectory_file else None)
        q0 = np.array(self.setup.dynamics.q0, dtype=float)
        self.follower = tr.Follower(self.setup.limits, self.setup.settings, q0)
        self._measured: tuple[int, bytes] | None = None
        self._decoded_at: tuple[int, tuple[Any, Any] | None] | None = None
        self._last_clock_ns = -1
        self._last_command: bytes | None = None
        self._started = False
        self._ticks = 0
        self._active: tuple[Any, Future] | None = None
        self.commands_published = 0
        self.catch_ups = 0
        self._state_wall: float | None = None   # when joint_states last arrived (monotonic s)
        self._state_lost = False   # no joint_states for state_timeout: goal ended, holding
        self._crane_seen = False
        self._waiting_said = -float('inf')
        self._diagnosed = -float('inf')
        self.counts = {'goals_accepted': 0, 'goals_rejected': 0, 'goals_aborted_state_timeout': 0,
                       'forward_commands': 0, 'forward_cmd_timeouts': 0}
        self._refused = Throttle()      # forward commands refused
        self._topic_refused = Throttle()  # trajectories refused on ~/joint_trajectory
        self._stops = Throttle()        # joints held back at a position limit
        self._diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS.name,
                                               _ros.TOPIC_QOS)
        self._pub = self.create_publisher(JointState, contract.COMMAND.name, _ros.TOPIC_QOS)
        self._template: Template | None = None
        self._state_template: Template | None = None
        self._state_pub = self.create_publisher(JointTrajectoryControllerState,
                                                '~/controller_state', _ros.TOPIC_QOS)
        self._clock_sub = self.create_subscription(Clock, contract.CLOCK.name, self._on_clock,
                                                   _ros.TOPIC_QOS)
        # joint_states are taken at each tick by a reader node the executor never waits on:
        # a wake of the executor for every state (one a step) cost about 0.4 ms of this
        # process's CPU a step, more than the rest of the tick.
        self._reader = Node(f'{self.get_name()}_joint_states', context=self.context,
                            start_parameter_services=False)
        self._states = self._reader.create_subscription(
            JointState, 'joint_states', lambda _: None, _ros.TOPIC_QOS, raw=True)
        self._history: dict[int, tuple[Any, Any]] = {}
        self.create_subscription(JointTrajectory, '~/joint_trajectory', self._on_trajectory,
                                 _ros.TOPIC_QOS)
        self.create_subscription(Float64MultiArray, FORWARD_TOPIC, self._on_forward,
                                 _ros.TOPIC_QOS)
        self._server = ActionServer(
            self, FollowJointTrajectory, '~/follow_joint_trajectory',
            execute_callback=self._execute, goal_callback=self._on_goal,
            cancel_callback=self._on_cancel, result_timeout=self.setup.result_timeout,
            goal_service_qos_profile=QoSProfile(depth=ACTION_QUEUE_DEPTH),
            cancel_service_qos_profile=QoSProfile(depth=ACTION_QUEUE_DEPTH),
            result_service_qos_profile=QoSProfile(depth=ACTION_QUEUE_DEPTH))
        # Wall time: the crane's clock stops with the crane, and that is what is watched.
        self.create_timer(WATCH_PERIOD_S, self._watch, clock=RosClock(
            clock_type=ClockType.STEADY_TIME))
        what = (f'following {self.setup.trajectory_file} from the first clock tick'
                if self._file_plan is not None else 'holding until a goal arrives')
        self.get_logger().info(
            f'joints {", ".join(self.setup.joints)}, {self.setup.settings.rate_hz:g} Hz, '
            f'shaper {self.setup.shaper}, invalid goals {self.setup.invalid_goals}ed; {what}; '
            "waiting for the crane's clock and joint_states")

    # --- inputs -------------------------------------------------------------------------
    def _take_states(self) -> None:
        """The newest joint_states waiting (its stamp, the bytes), the others dropped."""
        with self._states.handle:
            while (taken := self._states.handle.take_message(JointState, True)) is not None:
                data = taken[0]
                if len(data) >= 12:   # CDR: the encapsulation, then header.stamp
                    sec, nanosec = struct.unpack_from('<iI', data, 4)
                    self._measured = (sec * NS + nanosec, data)
                    self._state_wall = time.monotonic()

    def _state_age_s(self) -> float | None:
        """Wall s since the crane's joint_states last arrived (None: never)."""
        self._take_states()
        return None if self._state_wall is None else time.monotonic() - self._state_wall

    def _now_ns(self) -> int:
        """The crane's time now, ns: the newest of its clock and its joint_states' stamps."""
        measured = self._measured[0] if self._measured is not None else 0
        return max(self._last_clock_ns, measured, 0)

    def _state_now(self) -> tuple[Any, Any]:
        """The joints' positions and rates now: the newest joint_states, advanced by what the
        commands did since its stamp (in lockstep: the crane's state now, exactly); without
        one, where the commands drove the joints."""
        q, r = self.follower.q_commanded, self.follower.rates
        self._take_states()
        if self._measured is not None:
            if self._decoded_at is None or self._decoded_at[0] != self._measured[0]:
                self._decoded_at = (self._measured[0], self._decoded(self._measured[1]))
            state = self._decoded_at[1]
            if state is not None and self._measured[0] in self._history:
                q_then, r_then = self._history[self._measured[0]]
                return state[0] + (q - q_then), state[1] + (r - r_then)
            if state is not None:
                # Not a tick of this controller (ticks skipped to catch up with a fast crane):
                # the crane's state as measured, advanced at its rates to now.
                ahead = (self._now_ns() - self._measured[0]) / NS
                return state[0] + state[1] * ahead, state[1].copy()
        return q.copy(), r.copy()

    @staticmethod
    def _decoded(data: bytes) -> tuple[Any, Any] | None:
        """(positions, rates) of the four joints of a serialized JointState (None: it does not
        name them all, its arrays are short, or the bytes are not a JointState)."""
        try:
            names, position, velocity = joint_state_arrays(data)
        except (struct.error, UnicodeDecodeError, ValueError):
            return None
        if not all(j in names for j in tr.JOINTS) or min(len(position),
                                                          len(velocity)) < len(names):
            return None
        idx = [names.index(j) for j in tr.JOINTS]
        return (np.array([position[i] for i in idx]), np.array([velocity[i] for i in idx]))

    def _preempt(self, by: str) -> None:
        if self._active is not None:
            _, future = self._active
            self._active = None
            if not future.done():
                future.set_result(tr.Outcome(tr.ResultCode.INVALID_GOAL,
                                             f'Current goal preempted by {by}.'))

    def _no_crane(self) -> str:
        """Why goals cannot be taken now ('' : they can): the crane's state is missing."""
        age = self._state_age_s()
        if age is None:
            return ("no joint_states from the crane yet (is crane_dynamics running, in this "
                    "ROS domain?); goals are taken once the crane's state arrives")
        if age > self.setup.state_timeout:
            return (f'no joint_states from the crane for {age:.1f} s (state_timeout '
                    f'{self.setup.state_timeout:g} s); goals are taken once they arrive again')
        return ''

    def _plan_of(self, request: Any) -> tr.Plan:
        """The plan of a FollowJointTrajectory goal from the crane's state now.

        Raises:
            TrajectoryRefused: the goal fails its checks.
        """
        goal = goal_of(request.trajectory, request)
        q, _ = self._state_now()
        return self.setup.plan(goal, self._now_ns(), q, self.follower.rates)

    def _on_goal(self, request: Any) -> GoalResponse:
        """Accept or reject a goal (Jazzy's controller checks it here, before accepting)."""
        why = self._no_crane()
        if why:
            self.counts['goals_rejected'] += 1
            self.get_logger().warn(f'goal rejected: {why}')
            return GoalResponse.REJECT
        if self.setup.invalid_goals == 'reject':
            try:
                self._plan_of(request)
            except tr.TrajectoryRefused as err:
                self.counts['goals_rejected'] += 1
                self.get_logger().warn(f'goal rejected: {err.code.name}: {err}')
                return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def _execute(self, goal_handle: Any) -> Any:
        result = FollowJointTrajectory.Result()
        try:
            # Planned again from the state now: the goal's start is the crane's time now.
            plan = self._plan_of(goal_handle.request)
        except tr.TrajectoryRefused as err:
            result.error_code, result.error_string = int(err.code), str(err)
            self.get_logger().warn(f'goal aborted: {err.code.name}: {err}')
            goal_handle.abort()
            return result
        goal = goal_of(goal_handle.request.trajectory, goal_handle.request)
        self.counts['goals_accepted'] += 1
        self._preempt('new incoming action')
        future = Future()
        self._active = (goal_handle, future)
        self.follower.follow(plan)
        self.get_logger().info(f'goal accepted: {len(goal.points)} points, from t = '
                               f'{plan.start_ns / NS:.3f} s of the crane, ends '
                               f'{plan.end_s:.3f} s after its start')
        outcome: tr.Outcome = await future
        result.error_string = outcome.message
        if outcome.code is None:
            result.error_code = int(tr.ResultCode.SUCCESSFUL)
            goal_handle.canceled()
        else:
            result.error_code = int(outcome.code)
            (goal_handle.succeed if outcome.code == tr.ResultCode.SUCCESSFUL
             else goal_handle.abort)()
        return result

    def _on_cancel(self, goal_handle: Any) -> CancelResponse:
        if self._active is None or self._active[0] is not goal_handle:
            return CancelResponse.REJECT
        self.follower.stop(tr.Outcome(None, 'Goal canceled: the crane stopped within its '
                                            'acceleration limits and holds'))
        return CancelResponse.ACCEPT

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        if not msg.points:
            self._preempt('an empty trajectory on ~/joint_trajectory')
            self.follower.stop()
            self.get_logger().info('empty trajectory: stopping and holding')
            return
        why = self._no_crane()
        try:
            if why:
                raise tr.TrajectoryRefused(tr.ResultCode.INVALID_GOAL, why)
            q, _ = self._state_now()
            plan = self.setup.plan(goal_of(msg), self._now_ns(), q, self.follower.rates)
        except tr.TrajectoryRefused as err:
            line = self._topic_refused.note(f'~/joint_trajectory refused: {err.code.name}: '
                                            f'{err}', time.monotonic())
            if line:
                self.get_logger().warn(line)
            return
        self._preempt('a trajectory on ~/joint_trajectory')
        self.follower.follow(plan)

    def _on_forward(self, msg: Float64MultiArray) -> None:
        try:
            rates = tr.check_forward_command(list(msg.data), self.setup.joints,
                                             self.setup.limits)
        except ValueError as err:
            line = self._refused.note(f'{FORWARD_TOPIC} refused: {err}; the last command '
                                      'holds', time.monotonic())
            if line:
                self.get_logger().warn(line)
            return
        self.counts['forward_commands'] += 1
        self._preempt('a forward command')
        self.follower.command(rates, self._now_ns())

    # --- the tick ---------------------------------------------------------------------------
    def _on_clock(self, msg: Clock) -> None:
        t = int(msg.clock.sec) * NS + int(msg.clock.nanosec)
        self._take_states()
        if self._measured is not None and (self._measured[0] - t
                                           > CATCH_UP_PERIODS * self.setup.settings.period_ns):
            # Behind a fast crane by more than CATCH_UP_PERIODS ticks: answer the newest
            # clock waiting at once instead of old ticks, whose commands would come too late.
            with self._clock_sub.handle:
                while (taken := self._clock_sub.handle.take_message(Clock, False)) is not None:
                    msg = taken[0]
            t = int(msg.clock.sec) * NS + int(msg.clock.nanosec)
            # Where the commands drove the joints is known tick by tick only: across the gap
            # the crane's state is taken as measured (advanced at its rates) until the ticks
            # from here on are in the history.
            self._history.clear()
            self.catch_ups += 1
        if t == self._last_clock_ns and self._last_command is not None:
            self._pub.publish(self._last_command)   # a lockstep crane waiting: the same command
            return
        if not self._started:
            if self._pub.get_subscription_count() < self.setup.wait_for_subscribers:
                return
            self._check_single_commander()
            self._started = True
            if self._file_plan is not None:
                self.follower.follow(replace(self._file_plan, start_ns=t))
        if t < self._last_clock_ns:
            self.get_logger().info(f'clock went back to {t / NS:.3f} s (the crane was reset): '
                                   'holding')
            self._preempt('a reset of the crane (the clock went back)')
            self.follower = tr.Follower(self.setup.limits, self.setup.settings,
                                        np.array(self.setup.dynamics.q0, dtype=float))
            self._history.clear()
        self._last_clock_ns = t
        self._ticks += 1
        if self._ticks % max(1, int(self.setup.settings.rate_hz)) == 0:
            self._check_single_commander()
        self._history[t] = (self.follower.q_commanded.copy(), self.follower.rates.copy())
        if len(self._history) > HISTORY_TICKS:
            del self._history[next(iter(self._history))]   # the oldest (insertion order)
        q, v = self._state_now()
        tick = self.follower.tick(t, q, v)
        self.publish_command(t + self.setup.settings.period_ns, tick.rates)
        self._publish_state(t, tick)
        if tick.note:
            self.counts['forward_cmd_timeouts'] += 1
            self.get_logger().warn(tick.note)
        for i in tick.limit_stops:
            line = self._stops.note(
                f'{tr.JOINTS[i]} held at its position limit at t = {t / NS:.3f} s: the '
                f'{"forward command" if self.follower.mode == tr.Mode.FORWARD else "command"} '
                f'would drive it past [{self.setup.limits.q_low[i]:g}, '
                f'{self.setup.limits.q_high[i]:g}] {tr.POSITION_UNITS[i]} (it is at '
                f'{q[i]:.6g}); limit stops', time.monotonic())
            if line:
                self.get_logger().warn(line)
        if tick.outcome is not None:
            self._finish(tick.outcome)

    def _watch(self) -> None:
        """Every WATCH_PERIOD_S of wall time: the crane's state (waiting for it, a goal
        aborted when it stops) and the diagnostics."""
        age = self._state_age_s()
        now = time.monotonic()
        if age is None and now - self._waiting_said >= WAITING_LOG_PERIOD_S:
            self._waiting_said = now
            self.get_logger().info("waiting for the crane: no joint_states yet (goals are "
                                   "rejected until the crane's state arrives)")
        if age is not None and not self._crane_seen:
            self._crane_seen = True
            self.get_logger().info(f"the crane's joint_states arrive (t = "
                                   f'{self._now_ns() / NS:.3f} s): goals are taken')
        lost = age is not None and age > self.setup.state_timeout
        if not lost and self._state_lost:
            self._state_lost = False
            self.get_logger().info("the crane's joint_states arrive again: goals are taken")
        if lost and not self._state_lost:
            self._state_lost = True
            self.follower.stop()
            if self._active is not None:
                self.counts['goals_aborted_state_timeout'] += 1
            self._preempt(f"the crane's joint_states stopping (none for {age:.1f} s, "
                          f'state_timeout {self.setup.state_timeout:g} s): holding')
            self.get_logger().warn(f'no joint_states from the crane for {age:.1f} s '
                                   f'(state_timeout {self.setup.state_timeout:g} s): the '
                                   'active goal or command is ended, holding')
        if now - self._diagnosed >= DIAGNOSTICS_PERIOD_S:
            self._diagnosed = now
            self._publish_diagnostics(age)

    def _publish_diagnostics(self, age: float | None) -> None:
        values: dict[str, float | str] = {
            'mode': self.follower.mode.name.lower(),
            'state_age_s': -1.0 if age is None else age,
            **{k: float(v) for k, v in self.counts.items()},
            'forward_commands_refused': float(self._refused.total),
            'trajectories_refused': float(self._topic_refused.total),
            'limit_stops': float(self.follower.limit_stops),
            'commands_published': float(self.commands_published),
            'catch_ups': float(self.catch_ups)}
        if age is None:
            level, message = contract.DIAGNOSTIC_WARN, 'waiting for the crane (no joint_states)'
        elif age > self.setup.state_timeout:
            level, message = contract.DIAGNOSTIC_WARN, (
                f'no joint_states for {age:.1f} s (state_timeout '
                f'{self.setup.state_timeout:g} s): holding, goals rejected')
        else:
            level, message = contract.DIAGNOSTIC_OK, (
                f'{self.follower.mode.name.lower()}; {self.follower.limit_stops} limit stops, '
                f'{self._refused.total} forward commands refused')
        fields = {'header': {'stamp': contract.stamp(self._now_ns()), 'frame_id': ''},
                  'status': [{'level': level, 'name': self.get_name(), 'message': message,
                              'hardware_id': 'crane_sim', 'values': [
                                  {'key': k, 'value': v if isinstance(v, str) else f'{v:.9g}'}
                                  for k, v in values.items()]}]}
        self._diag_pub.publish(conversions.build(DiagnosticArray, fields))

    def _finish(self, outcome: tr.Outcome) -> None:
        # rclpy refuses two severities at one call site: one call per severity.
        if outcome.warn:
            self.get_logger().warn(outcome.message)
        elif outcome.code in (None, tr.ResultCode.SUCCESSFUL):
            self.get_logger().info(outcome.message)
        else:
            self.get_logger().warn(outcome.message)
        if self._active is not None:
            _, future = self._active
            self._active = None
            future.set_result(outcome)

    def publish_command(self, stamp_ns: int, rates: Any) -> None:
        """Publish crane/command stamped stamp_ns holding rates (4,)."""
        fields = contract.command(stamp_ns, rates)
        if self._template is None:
            self._template = Template(JointState, fields)
        self._last_command = self._template.serialize(fields)
        self._pub.publish(self._last_command)
        self.commands_published += 1

    def _publish_state(self, t_ns: int, tick: tr.Tick) -> None:
        """controller_state (serialized by a template, as crane_dynamics publishes its
        state) when it has subscribers and, while a goal is active, its feedback."""
        listened = self._state_pub.get_subscription_count() > 0
        if not listened and self._active is None:
            return

        def floats(values: Any) -> list[float]:
            return [float(x) for x in values]
        plan = self.follower.plan
        into = max(0, t_ns - plan.start_ns) if plan is not None else 0
        desired = {'positions': floats(tick.desired_q), 'velocities': floats(tick.desired_v),
                   'accelerations': floats(tick.desired_a),
                   'time_from_start': {'sec': into // NS, 'nanosec': into % NS}}
        actual = {'positions': floats(tick.actual_q), 'velocities': floats(tick.actual_v)}
        error = {'positions': floats(tick.desired_q - tick.actual_q),
                 'velocities': floats(tick.desired_v - tick.actual_v)}
        header = {'stamp': contract.stamp(t_ns), 'frame_id': ''}
        fields = {'header': header, 'joint_names': list(tr.JOINTS), 'reference': desired,
                  'feedback': actual, 'error': error,
                  'output': {'velocities': floats(tick.rates)}, 'speed_scaling_factor': 1.0}
        if listened:
            if self._state_template is None:
                self._state_template = Template(JointTrajectoryControllerState, fields)
            self._state_pub.publish(self._state_template.serialize(fields))
        if self._active is not None:
            self._active[0].publish_feedback(conversions.build(FollowJointTrajectory.Feedback, {
                'header': header, 'joint_names': list(tr.JOINTS), 'desired': desired,
                'actual': actual, 'error': error}))

    def _check_single_commander(self) -> None:
        """Stop (CraneSimError) if another node publishes crane/command: at the first tick
        and once a simulated second after."""
        others = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                         if i.node_name != '_NODE_NAME_UNKNOWN_'
                         else 'a node not yet discovered by name'
                         for i in self.get_publishers_info_by_topic(
                             self.resolve_topic_name(contract.COMMAND.name))
                         if i.node_name != self.get_name()})
        if others:
            raise CraneSimError(f'another commander publishes {contract.COMMAND.name} '
                                f'({", ".join(others)}): one commander at a time; stopping')


    def destroy_node(self) -> None:
        """Destroy the joint_states reader with the node."""
        self._reader.destroy_node()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the trajectory controller (python -m crane_sim.nodes.trajectory_controller)."""
    parameters = ('parameters (tabled with their meaning in docs/interface.md#parameters; the '
                  "crane's limits and initial state come from the crane_dynamics section of "
                  'the same params files):\n' + _ros.spec_lines(schema.TRAJECTORY_CONTROLLER))
    return _ros.run_main(TrajectoryController, args,
                         help_text=_ros.usage('trajectory_controller', __doc__ or '',
                                              parameters))


if __name__ == '__main__':
    raise SystemExit(main())
