"""dynamics: the crane_dynamics node. Integrates the crane and its load, publishes the state.

The node is a thin adapter around crane_sim.model.system.CraneSimulator: it reads its
parameters (declared from crane_sim.model.schema.DYNAMICS), steps the simulator once per period
1/rate_hz, and publishes every contract topic (crane_sim.contract) stamped with simulation time,
with `clock` first. It is the time source of the graph.

Command semantics (docs/ros.md): a crane/command stamped t holds the actuator rates at time t.
The step from t_k to t_{k+1} ramps the rates linearly from the command in force at t_k to the
command for t_{k+1}. In lockstep the node integrates that step only once it holds a command
stamped t_{k+1} or later (it uses the newest one stamped at or before t_{k+1}); without lockstep
it uses the latest good command.

Pacing: real_time_factor > 0 runs a wall-clock deadline loop (crane_sim.runtime.pacing: spin
the executor until just before the deadline, sleep, then wait out the last fraction of a
millisecond); 0 runs free. The loop is the node's own (CraneDynamics.run), not a ROS timer.
The lockstep queue and the step statistics are crane_sim.runtime's too: this module is the
ROS wiring. The executor is the one the parameter executor names (_ros.make_executor); a
lockstep crane takes the commands waiting on its subscription directly before it asks the
executor (docs/ros.md, "Speed").

Run: python -m crane_sim.nodes.dynamics --ros-args --params-file config/paper_cycle.yaml
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from crane_sim import contract
from crane_sim.errors import ModelError, ParameterError, TippingError
from crane_sim.model import kernels as kn
from crane_sim.model import schema
from crane_sim.model.params import DynamicsParams, NodeOptions
from crane_sim.model.schema import ACTUATORS, DYNAMICS_NODE
from crane_sim.model.stability import check_integrable, check_node_cost
from crane_sim.model.system import CraneSimulator
from crane_sim.nodes import _ros, conversions
from crane_sim.nodes.serialized import Template
from crane_sim.runtime.commands import MAX_RATE_PARAMETERS, LockstepQueue, check_rate_limits
from crane_sim.runtime.pacing import Pacer
from crane_sim.runtime.stats import StepStats
from crane_sim.timebase import NS, stamp_ns
from crane_sim.warm import compile_notice

try:  # every real Jazzy install has it; the PyPI wheels do not (scripts/build_msgs.sh)
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the machine
    TFMessage = None


NODE_PARAMETERS = schema.DYNAMICS_NODE_ONLY

LIVE_PARAMETERS = frozenset({'real_time_factor', 'lockstep', 'diagnostics_rate_hz',
                             'publish_tf', 'use_sim_time'}
                            | {spec.name for spec in NODE_PARAMETERS}) - _ros.AT_START_ONLY
"""Parameters that take effect at once. Every other one changes the model: it is accepted only
while the node is paused (or failed) and takes effect at the next ~/reset."""

TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""QoS of /tf, as tf2_ros' broadcaster offers it."""
TF_STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""QoS of /tf_static, as tf2_ros' static broadcaster (and robot_state_publisher) offers it."""
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""QoS of robot_description, as robot_state_publisher offers it (late joiners get it)."""

REJECT_WARNINGS_PER_S = 10
"""At most this many warnings about rejected commands per second (a flood of bad commands of
alternating reasons logged every one: 8,400 lines in 10 s); diagnostics count every one."""

RECLOCK_PERIOD_S = 0.1
"""A lockstep crane that has waited this long (wall s) since its last `clock` without the
command it needs publishes `clock` again (same time), and again every RECLOCK_PERIOD_S while it
waits, so a controller that joins late, or whose command was lost, gets its tick."""

SUBSCRIBERS_SETTLE_S = 1.0
"""With wait_for_subscribers, the crane starts once the subscriptions matched on its topics have
not changed for this long (wall s): a recorder discovers and subscribes the topics one
discovery period (0.1 s) after another, joint_states possibly first."""

ACKED_TIMEOUT_S = 5.0
"""After tipping, how long (wall s, in all) the crane waits for its subscribers to acknowledge
every message of the run before it exits (rclpy's wait_for_all_acked, publisher by
publisher)."""
TIPPED = 'tipped'
"""diagnostics' state once the crane has tipped (crane_sim.launcher.TIPPED)."""

_COL = kn.COLUMN


class CraneDynamics(Node):
    """The crane_dynamics node (see the module docstring and docs/ros.md).

    Raises:
        ParameterError: a parameter is of the wrong type, unknown, or out of range, or the
            model cannot start from the set (startable).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(DYNAMICS_NODE, **kwargs)
        _ros.declare(self, schema.DYNAMICS + NODE_PARAMETERS)
        self._flat = _ros.read(self, schema.DYNAMICS)
        # stop_at_s, max_rate.*, ...: checked here as on every live change (checked).
        self.params, self.options, self._own = checked(self._flat,
                                                       _ros.read(self, NODE_PARAMETERS))
        self._pending: tuple[DynamicsParams, NodeOptions] | None = None
        self._pending_names: list[str] = []
        self._executor = _ros.make_executor(self, self._own['executor'])

        names = [t.name for t in contract.STATE_TOPICS]
        self._state_pubs: dict[str, Any] = {}
        self._templates: dict[str, Template] = {}   # by topic: how its messages serialize
        self._add_publishers(contract.STATE_TOPICS)
        self._clock_pub = self.create_publisher(Clock, contract.CLOCK.name, _ros.TOPIC_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS.name,
                                               _ros.TOPIC_QOS)
        self._tf_pub = None
        self._tf_static_pub = None
        self._counts: dict[str, int] = dict.fromkeys(
            names + [contract.CLOCK.name, contract.DIAGNOSTICS.name, contract.TF.name,
                     contract.TF_STATIC.name], 0)
        self._set_tf(self.options.publish_tf)
        # robot_description: the URDF, published again by _build_model whenever it changes.
        self._description_pub = self.create_publisher(
            conversions.msg_class(contract.ROBOT_DESCRIPTION.msgtype),
            contract.ROBOT_DESCRIPTION.name, DESCRIPTION_QOS)

        self._command_sub = self.create_subscription(
            JointState, contract.COMMAND.name, self._on_command, _ros.TOPIC_QOS)
        self.create_subscription(conversions.msg_class(contract.WIND.msgtype),
                                 contract.WIND.name, self._on_wind, _ros.TOPIC_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/pause', self._on_pause)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._commands_received = 0
        self._commands_rejected = 0
        self._commands_limited = 0        # steps in which a drive ramped at its max_accel
        self._last_reject: tuple[str, float] = ('', -math.inf)
        self._reject_second: tuple[float, int] = (-math.inf, 0)   # start (s), warnings in it
        self._last_limit_warning = -math.inf
        self._paused = False
        self._pause_reason = ''
        self._tipped: TippingError | None = None   # the crane tipped: the run ends
        self._cut_mask = 0   # the actuators the load moment limiter cut since the last report
        self._awaiting = False            # waiting for wait_for_subscribers
        self._failure = ''
        self._pacer = Pacer()
        self._queue = LockstepQueue()   # lockstep: commands by stamp
        self._stats = StepStats()
        self.on_published: Callable[[Any, bytes, int], None] | None = None
        """Composition (crane_sim.nodes.composed): called after every templated publish
        (state topics, clock, /tf) with the publisher, the CDR bytes and their time, ns."""
        self._build_model(self.params, self.options)
        self.get_logger().info(
            f'crane {self.params.load.model} load ({self.params.load.coupling}, '
            f'{self.params.load.orientation}), {self.params.rope.model} rope, '
            f'{self.params.rate_hz:g} Hz x {self.params.substeps} RK4 substeps, '
            f'real_time_factor {self.options.real_time_factor:g}, lockstep '
            f'{self.options.lockstep}, /tf {"on" if self._tf_pub else "off"}')

    # -- set-up ----------------------------------------------------------------------------

    def _build_model(self, params: DynamicsParams, options: NodeOptions) -> None:
        """(Re)build the simulator and the message templates; back to t = 0.

        Raises:
            ParameterError: the model cannot start from params (see startable).
        """
        notice = compile_notice()
        if notice:   # else the node is silent for as long (issue 26)
            self.get_logger().info(notice)
        self.sim = startable(params)
        self.sim.max_accel = self._max_accel()
        self.params, self.options = params, options
        self._contract = contract.ContractMessages(params, options.frame_prefix)
        self._description_pub.publish(conversions.build(
            self._description_pub.msg_type, self._contract.robot_description()))
        self._publish_static_transforms()
        self._add_publishers(self._contract.topics)  # a model's own (four slings, drag)
        self._step_ns = params.step_ns
        self._hold = np.zeros(4)          # the command in force (rates at t_k)
        self._latest = np.zeros(4)        # the latest good command (without lockstep)
        self._queue.clear()
        self._waiting_since: float | None = None   # lockstep: waiting for a command since
        self._ready_since: float | None = None     # the step's command at hand since (wall s)
        self._state_published = False     # has the state at sim.t_ns been published?
        self._matched: list[int] = []     # subscriptions matched per state topic ...
        self._matched_since = time.perf_counter()   # ... unchanged since, s
        self._next_diag_ns = 0
        self._last_clock_wall = -math.inf   # when `clock` was last published (wall s)
        self._last_idle_diag = time.perf_counter()
        self._pacer.restart()
        self._stats.reset()

    def _add_publishers(self, topics: tuple[contract.Topic, ...]) -> None:
        """Publishers of the topics not published yet."""
        for t in topics:
            if t.name not in self._state_pubs:
                self._state_pubs[t.name] = self.create_publisher(
                    conversions.msg_class(t.msgtype), t.name, _ros.TOPIC_QOS)

    def _set_tf(self, on: bool) -> None:
        """/tf (the moving joints, every step) and /tf_static (the fixed ones, once) on or
        off."""
        if on and self._tf_pub is None:
            if TFMessage is None:
                self.get_logger().info('tf2_msgs does not import here: /tf is not broadcast')
                return
            self._tf_pub = self.create_publisher(TFMessage, contract.TF.name, TF_QOS)
            self._tf_static_pub = self.create_publisher(TFMessage, contract.TF_STATIC.name,
                                                        TF_STATIC_QOS)
            if hasattr(self, '_contract'):   # else _build_model publishes them
                self._publish_static_transforms()
        elif not on and self._tf_pub is not None:
            self.destroy_publisher(self._tf_pub)
            self.destroy_publisher(self._tf_static_pub)
            self._tf_pub = self._tf_static_pub = None

    def _publish_static_transforms(self) -> None:
        """Every fixed joint of the URDF on /tf_static (latched: late subscribers get it)."""
        if self._tf_static_pub is not None:
            self._tf_static_pub.publish(conversions.build(
                TFMessage, self._contract.static_transforms(self.sim.t_ns)))
            self._counts[contract.TF_STATIC.name] += 1

    # -- callbacks -------------------------------------------------------------------------

    def _on_command(self, msg: JointState) -> None:
        try:
            rates = contract.parse_command(list(msg.name), list(msg.velocity))
            check_rate_limits(rates, np.array([self._own[name] for name in MAX_RATE_PARAMETERS]))
        except ValueError as err:
            self._commands_rejected += 1
            self._warn_rejected(str(err))
            return
        self._commands_received += 1
        self._latest = rates
        if self.options.lockstep:
            self._queue.push(stamp_ns(msg.header.stamp), rates)

    def _warn_rejected(self, reason: str) -> None:
        """Warn of a rejected command: a reason once a second, REJECT_WARNINGS_PER_S at most."""
        now = time.monotonic()
        if now - self._reject_second[0] > 1.0:
            self._reject_second = (now, 0)
        said, last = self._last_reject
        if self._reject_second[1] >= REJECT_WARNINGS_PER_S or (reason == said
                                                                and now - last <= 1.0):
            return
        self._reject_second = (self._reject_second[0], self._reject_second[1] + 1)
        self._last_reject = (reason, now)
        self.get_logger().warning(
            f'{contract.COMMAND.name} rejected: {reason}; the last good command stays in force '
            f'({self._rates_text(self._latest)})')

    def _on_wind(self, msg: Any) -> None:
        try:
            v = msg.vector
            wind = contract.parse_wind(msg.header.frame_id, (v.x, v.y, v.z), self._contract.world)
        except ValueError as err:
            self.get_logger().warning(f'{contract.WIND.name} rejected: {err}', once=True)
            return
        if not self.sim.receive_wind(wind):
            self.get_logger().warning(f'{contract.WIND.name} ignored: wind.drag is off', once=True)

    @staticmethod
    def _rates_text(rates: np.ndarray) -> str:
        return ', '.join(f'{name} {value:g}' for name, value in zip(ACTUATORS, rates))

    def _on_reset(self, _request: Trigger.Request,
                  response: Trigger.Response) -> Trigger.Response:
        applied = ''
        params, options = self.params, self.options
        if self._pending is not None:
            params, options = self._pending
            applied = '; applied ' + ', '.join(self._pending_names)
            self._pending, self._pending_names = None, []
        try:
            self._build_model(params, options)
        except ParameterError as err:   # refused when set: not expected, but never fatal
            response.success = False
            response.message = f'cannot reset: {err}'
            self.get_logger().error(response.message)
            return response
        self._failure = ''
        self._set_tf(self.options.publish_tf)
        self.get_logger().info(f'reset to t = 0{applied}')
        if not self._paused:
            self._start()
        response.success = True
        response.message = f'reset to t = 0{applied}'
        return response

    def _on_pause(self, request: SetBool.Request,
                  response: SetBool.Response) -> SetBool.Response:
        t = self.sim.t_ns / NS
        if request.data:
            self._paused, self._pause_reason = True, 'paused by ~/pause'
            response.message = f'paused at t = {t:.3f} s'
        elif self._failure:
            response.success = False
            response.message = f'cannot resume: {self._failure}; call ~/reset'
            return response
        else:
            self._paused, self._pause_reason = False, ''
            self._pacer.restart()
            self._stats.break_period()
            response.message = f'running from t = {t:.3f} s'
        self.get_logger().info(response.message)
        response.success = True
        self._publish_diagnostics()
        return response

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        fixed = _ros.refuse_fixed(params)
        if fixed:
            return SetParametersResult(successful=False, reason=fixed)
        own = {spec.name for spec in NODE_PARAMETERS}
        names = {p.name for p in params}
        later = sorted(names - LIVE_PARAMETERS)
        try:
            flat = _ros.candidate(self._flat, [p for p in params if p.name not in own
                                               and p.name != 'use_sim_time'])
            new, options, own_values = checked(flat, _ros.candidate(
                self._own, [p for p in params if p.name in own]))
            if later:
                startable(new, later)   # what ~/reset would build
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        except Exception as err:  # noqa: BLE001 - a value no check foresaw: refuse, stay up
            return SetParametersResult(successful=False, reason=(
                f'{", ".join(sorted(names))}: refused: {type(err).__name__}: {err}'))
        if later and not (self._paused or self._failure):
            # rclpy drops the reason of a successful result: refuse, and say what to do.
            return SetParametersResult(successful=False, reason=(
                ', '.join(later) + ' needs a reset (the model is rebuilt from t = 0): pause '
                'with ~/pause, set it, then call ~/reset'))
        self._flat = flat
        live = names & LIVE_PARAMETERS
        self._own = own_values
        self.sim.max_accel = self._max_accel()
        if later:
            self._pending = (new, options)
            self._pending_names = sorted(set(self._pending_names) | set(later))
        elif self._pending is not None:
            self._pending = (new, options)
        if live:
            # Take effect at once: the running model keeps its parameters, the frames their
            # prefix (frame_prefix takes effect at the next ~/reset).
            self.options = dataclasses.replace(options, frame_prefix=self.options.frame_prefix)
            if 'publish_tf' in live:
                self._set_tf(self.options.publish_tf)
            if 'real_time_factor' in live or 'lockstep' in live:
                self._pacer.restart()
                self._queue.clear()
        if later:
            self.get_logger().warning(', '.join(later) + ': accepted, takes effect at the next '
                                      '~/reset (the model is rebuilt from t = 0)')
        return SetParametersResult(successful=True)

    # -- the loop --------------------------------------------------------------------------

    def serve(self, node: Node) -> None:
        """Serve another node of this process from the crane's own executor (composition:
        one executor, the one run() spins)."""
        self._executor.add_node(node)

    def run(self) -> None:
        """Step and publish until shutdown: the node's own deadline loop (docs/ros.md)."""
        self._wait_for_subscribers()
        self._start()
        while rclpy.ok(context=self.context):
            if not self._can_step():
                self._ready_since = None
                self._idle()
                continue
            if self._ready_since is None:
                self._ready_since = time.perf_counter()   # from here on: the pace's wait
            if not self._wait_for_deadline():
                continue
            self._advance()
            if self._tipped is not None:
                raise self._tipped

    def _wait_for_subscribers(self) -> None:
        """Serve callbacks, publishing nothing but diagnostics, until wait_for_subscribers
        subscriptions have matched joint_states and the subscriptions of every topic published
        have not changed for SUBSCRIBERS_SETTLE_S (a recorder subscribes topic by topic)."""
        if not self._own['wait_for_subscribers']:
            return
        joints = self._state_pubs['joint_states']
        self.get_logger().info(f'waiting for {self._own["wait_for_subscribers"]} subscriptions '
                               'on joint_states (wait_for_subscribers) before the first step')
        self._awaiting = True
        while rclpy.ok(context=self.context):
            self._executor.spin_once(timeout_sec=0.05)
            now = time.perf_counter()
            settled = self._subscriptions_settled(now)
            if joints.get_subscription_count() >= self._own['wait_for_subscribers'] and settled:
                break
            if now - self._last_idle_diag > 1.0 / self.options.diagnostics_rate_hz:
                self._publish_diagnostics()
        self._awaiting = False

    def _start(self) -> None:
        """Publish the clock and the state at the current time (in lockstep only when
        subscribers were waited for: otherwise with the first command, so that nodes started
        together all receive it)."""
        self._publish_clock()
        if not self.options.lockstep or self._own['wait_for_subscribers']:
            self._publish_state()
        elif not (self._paused or self._failure):
            self._waiting_since = time.perf_counter()   # for the first command
        self._publish_diagnostics()

    def _can_step(self) -> bool:
        if self._paused or self._failure:
            return False
        if self.options.lockstep:
            target = self.sim.t_ns + self._step_ns
            if not self._queue.ready(target):
                self._take_commands()
            return self._queue.ready(target)
        return True

    def _take_commands(self) -> None:
        """Take every command waiting, without a round of the executor (its wait set costs
        more than the take: docs/ros.md, "Speed")."""
        handle = self._command_sub.handle
        with handle:
            while (taken := handle.take_message(JointState, False)) is not None:
                self._on_command(taken[0])

    def _idle(self) -> None:
        """Not stepping: serve callbacks, keep the clock and the diagnostics alive."""
        waiting = self.options.lockstep and not (self._paused or self._failure)
        if not waiting:
            # Paused or failed: pace afresh, and leave the pause out of the period figures.
            self._pacer.restart()
            self._stats.break_period()
            self._waiting_since = None
        elif self._waiting_since is None:
            self._waiting_since = time.perf_counter()
        self._executor.spin_once(timeout_sec=0.01)
        now = time.perf_counter()
        if (waiting and not self._can_step()
                and now - self._last_clock_wall >= RECLOCK_PERIOD_S):
            if not self._state_published and self._command_sub.get_publisher_count():
                # A feedback commander measures the state before it commands the step: once
                # the subscriptions of the state have settled (it subscribes after it
                # advertises its commands, perhaps on several topics).
                if self._subscriptions_settled(now):
                    self._publish_state()
            self._publish_clock()
        if now - self._last_idle_diag > 1.0 / self.options.diagnostics_rate_hz:
            self._publish_diagnostics()

    def _subscriptions_settled(self, now: float) -> bool:
        """Have the subscriptions matched on every state topic not changed for
        SUBSCRIBERS_SETTLE_S (wall s) until now (perf_counter s)?"""
        counts = [pub.get_subscription_count() for pub in self._state_pubs.values()]
        if counts != self._matched:
            self._matched, self._matched_since = counts, now
        return now - self._matched_since >= SUBSCRIBERS_SETTLE_S

    def _wait_for_deadline(self) -> bool:
        """Wait for the wall-clock deadline of the next step; False if something changed."""
        rtf = self.options.real_time_factor
        if rtf <= 0.0:
            # Free running: still serve what is waiting (commands, services, parameters). In
            # lockstep the wait for each command serves them already, mostly.
            if not self.options.lockstep or self._stats.steps % 10 == 0:
                self._executor.spin_once(timeout_sec=0.0)
            return self._can_step()
        deadline = self._pacer.deadline(self.sim.t_ns, self._step_ns, rtf)
        return self._pacer.wait(deadline, lambda s: self._executor.spin_once(timeout_sec=s),
                                self._can_step)

    def _advance(self) -> None:
        """Integrate one step under the command for its end, then publish."""
        start = self._stats.step_started()
        if self.options.lockstep:
            rates = self._queue.take(self.sim.t_ns + self._step_ns)
            if rates is not None:
                self._hold = rates
        else:
            self._hold = self._latest
        if not self._state_published:
            # The first step of a lockstep run, or after a reset while paused: the state the
            # step starts from.
            self._publish_state()
        # The wait before the step: for its command (lockstep), then for its paced deadline.
        ready = start if self._ready_since is None else self._ready_since
        waited = 0.0 if self._waiting_since is None else max(0.0, ready - self._waiting_since)
        paced = start - ready
        self._waiting_since = self._ready_since = None
        try:
            before = self.sim.rates
            reached = self.sim.step(self._hold)
            if self._note_cut():
                self._warn_cut()
            elif np.any(reached != self._hold):
                self._accel_limited(before, reached)
            row = self.sim.outputs()
            if not np.all(np.isfinite(row)):
                bad = [kn.OUTPUT_COLUMNS[i] for i in np.nonzero(~np.isfinite(row))[0]]
                raise ModelError(f'output {", ".join(bad[:5])} not finite at t = '
                                 f'{self.sim.t_ns / NS:.6f} s')
        except TippingError as err:
            self._tip(err, start, waited)
            return
        except ModelError as err:
            self._fail(str(err))
            return
        except Exception as err:  # noqa: BLE001 - numpy, numba, arithmetic: a model failure too
            first = (str(err).strip().splitlines() or [''])[0]   # numba's run to pages
            self._fail(f'{type(err).__name__}: {first} in the step from t = '
                       f'{self.sim.t_ns / NS:.6f} s')
            return
        integrated = time.perf_counter()
        self._state_published = False
        self._publish_clock()
        self._publish_state(row)
        self._stats.step_done(start, integrated, waited, paced)
        if self.sim.t_ns >= self._next_diag_ns:
            self._publish_diagnostics()
        stop = int(round(self._own['stop_at_s'] * NS))
        if stop and self.sim.t_ns - self._step_ns < stop <= self.sim.t_ns:
            self._paused, self._pause_reason = True, f'reached stop_at_s = {stop / NS:g} s'
            self.get_logger().info(f'{self._pause_reason}: paused')
            self._publish_diagnostics()

    def _max_accel(self) -> np.ndarray:
        """The largest acceleration of each drive (4,), from max_accel.*."""
        return np.array([value for _, value in schema.max_accels(self._own)])

    def _accel_limited(self, before: np.ndarray, reached: np.ndarray) -> None:
        """Count a step whose command a drive could not follow; WARN at most once a second."""
        self._commands_limited += 1
        now = time.monotonic()
        if now - self._last_limit_warning < 1.0:
            return
        self._last_limit_warning = now
        step_s = self._step_ns / NS
        i = int(np.argmax(np.abs(reached - self._hold)))
        (param, limit), unit = schema.max_accels(self._own)[i], schema.ACTUATOR_UNITS[ACTUATORS[i]]
        asked = (self._hold[i] - before[i]) / step_s
        self.get_logger().warning(
            f'{contract.COMMAND.name} at t = {self.sim.t_ns / NS:.3f} s asks {ACTUATORS[i]} '
            f'for {self._hold[i]:g} {unit} from {before[i]:g} {unit} within {step_s:g} s '
            f'({asked:.4g} {unit}^2), beyond {param} = {limit:g} {unit}^2: the drive ramps '
            f'at the limit ({self._commands_limited} steps limited so far; at most one '
            'warning per second)')

    def _tip(self, err: TippingError, start: float, waited: float) -> None:
        """The crane tipped in the step that started at start (perf_counter s): publish the
        tipping step as every step (the simulator stands at it), then the diagnostics that
        say so, wait until every subscriber has acknowledged every message, and stop the loop
        (run raises err: one error line, exit code 1)."""
        self._tipped = err
        integrated = time.perf_counter()
        self._publish_clock()
        self._publish_state()
        self._stats.step_done(start, integrated, waited)
        self._publish_diagnostics()
        deadline = time.monotonic() + ACKED_TIMEOUT_S
        try:
            for publisher in self.publishers:
                left = deadline - time.monotonic()
                if left <= 0.0 or not publisher.wait_for_all_acked(
                        timeout=Duration(nanoseconds=int(left * NS))):
                    self.get_logger().warning(
                        f'not every subscriber acknowledged {publisher.topic_name} within '
                        f'{ACKED_TIMEOUT_S:g} s of the tipping: it may miss the last messages')
                    break
        except (KeyboardInterrupt, ExternalShutdownException):
            pass   # stopped while waiting: the run still ends with the tipping line

    def _fail(self, why: str) -> None:
        self._failure = why
        self.get_logger().error(
            f'model failure: {why}; integration stopped at t = {self.sim.t_ns / NS:.6f} s, '
            'nothing more is published but diagnostics; call ~/reset to start again')
        self._publish_diagnostics()

    # -- publishing ------------------------------------------------------------------------

    def _publish(self, publisher: Any, name: str, fields: dict[str, Any]) -> None:
        """Publish the message of fields on a topic, serialized by the topic's template."""
        template = self._templates.get(name)
        if template is None:
            template = self._templates[name] = Template(publisher.msg_type, fields)
        data = template.serialize(fields)
        publisher.publish(data)
        self._counts[name] = self._counts.get(name, 0) + 1
        if self.on_published is not None:
            self.on_published(publisher, data, self.sim.t_ns)

    def _publish_clock(self) -> None:
        self._publish(self._clock_pub, contract.CLOCK.name, self._contract.clock(self.sim.t_ns))
        self._last_clock_wall = time.perf_counter()

    def _publish_state(self, row: np.ndarray | None = None) -> None:
        t = self.sim.t_ns
        if row is None:
            row = self.sim.outputs()
        for name, fields in self._contract.state(t, row).items():
            self._publish(self._state_pubs[name], name, fields)
        if self._tf_pub is not None:
            self._publish(self._tf_pub, contract.TF.name, self._contract.transforms(t, row))
        self._state_published = True

    def _publish_diagnostics(self) -> None:
        t = self.sim.t_ns
        period_ns = int(round(NS / self.options.diagnostics_rate_hz))
        self._next_diag_ns = (t // period_ns + 1) * period_ns
        self._last_idle_diag = time.perf_counter()
        values = self._values()
        level, message = self._status(values)
        fields = self._contract.diagnostics(t, level, message, values, self._indicator())
        self._diag_pub.publish(conversions.build(DiagnosticArray, fields))
        self._counts[contract.DIAGNOSTICS.name] += 1

    def _indicator(self) -> tuple[dict[str, Any], ...]:
        """The load moment indicator's status (stability.outputs), or none."""
        if not self.params.stability.outputs:
            return ()
        tipped = str(self._tipped) if self._tipped is not None else ''
        return (self._contract.load_moment_status(self.sim.outputs(), self._limited(),
                                                  tipped),)

    def _limited(self) -> str:
        """What the load moment limiter cut since the last diagnostics, one line ('none'),
        with what it did since the reset (drives.LimiterLog)."""
        limiter = self.sim.load_moment_limiter
        mask, self._cut_mask = self._cut_mask, 0
        if limiter is None or not mask:
            return 'none'
        cut = ', '.join(name for i, name in enumerate(ACTUATORS) if mask >> i & 1)
        return f'{cut} (since the last report; {limiter.log.describe()})'

    def _note_cut(self) -> int:
        """Keep which actuators the load moment limiter cut in the step just taken; their
        bit mask (0: none)."""
        limiter = self.sim.load_moment_limiter
        cut = 0 if limiter is None else limiter.cut
        self._cut_mask |= cut
        return cut

    def _warn_cut(self) -> None:
        """WARN that the load moment limiter cut a command, at most once a second."""
        now = time.monotonic()
        if now - self._last_limit_warning < 1.0:
            return
        self._last_limit_warning = now
        limiter = self.sim.load_moment_limiter
        assert limiter is not None
        cut = ', '.join(name for i, name in enumerate(ACTUATORS) if limiter.cut >> i & 1)
        self.get_logger().warning(
            f'load moment limiter at t = {self.sim.t_ns / NS:.3f} s: {cut} stopped (the '
            'command would raise the utilisation; stability.limiter); at most one warning per '
            'second')

    def _status(self, values: dict[str, float | str]) -> tuple[int, str]:
        """Level and message of the diagnostics: what the crane is doing, from values."""
        t = self.sim.t_ns / NS
        if self._tipped is not None:
            return contract.DIAGNOSTIC_ERROR, f'ERROR: {self._tipped}'
        if self._failure:
            return contract.DIAGNOSTIC_ERROR, f'ERROR: {self._failure}'
        if self._paused:
            return contract.DIAGNOSTIC_OK, f'paused at t = {t:.3f} s ({self._pause_reason})'
        if self._awaiting:
            count = self._state_pubs['joint_states'].get_subscription_count()
            return contract.DIAGNOSTIC_OK, (
                f'waiting for subscribers: {count} of wait_for_subscribers = '
                f'{self._own["wait_for_subscribers"]} have matched joint_states')
        if values['state'] == 'waiting for command':
            waited, limit = self._waited_s(), self._own['lockstep_warn_after_s']
            level = contract.DIAGNOSTIC_WARN if waited > limit else contract.DIAGNOSTIC_OK
            more = f'; more than lockstep_warn_after_s = {limit:g} s' if waited > limit else ''
            return level, (f'waiting {waited * 1e3:.0f} ms at t = {t:.3f} s for crane/command '
                           f'(lockstep{more})')
        rtf = self.options.real_time_factor
        achieved = self._stats.achieved_factor
        if rtf > 0 and achieved and achieved < 0.9 * rtf:
            return contract.DIAGNOSTIC_WARN, (
                f'behind real time: factor {achieved:.3g} of {rtf:g}')
        if self.options.lockstep:
            pace = (f', {values["pacing_wait_ms_mean"]:.2f} ms for the pace' if rtf > 0
                    else '')
            return contract.DIAGNOSTIC_OK, (
                f'stepping (lockstep; waiting {values["command_wait_ms_mean"]:.2f} ms a step '
                f'for crane/command{pace})')
        if rtf > 0:
            return contract.DIAGNOSTIC_OK, (
                f'stepping (waiting {values["pacing_wait_ms_mean"]:.2f} ms a step for the pace)')
        return contract.DIAGNOSTIC_OK, 'stepping'

    def _waited_s(self) -> float:
        """How long (wall s) a lockstep crane has been waiting for a command; 0 if not."""
        since = self._waiting_since
        if since is None or self._ready_since is not None:   # its command is at hand
            return 0.0
        return time.perf_counter() - since

    def _values(self) -> dict[str, float | str]:
        figures = self._stats.figures(self.sim.t_ns, self._step_ns, self.options.real_time_factor)
        try:
            row = self.sim.outputs()
        except Exception:  # noqa: BLE001 - after a failure the state may be beyond outputs
            row = np.full(len(kn.OUTPUT_COLUMNS), np.nan)
        values: dict[str, float | str] = {
            'state': (TIPPED if self._tipped else 'error' if self._failure
                      else 'paused' if self._paused
                      else 'waiting for subscribers' if self._awaiting
                      else 'waiting for command' if self._waited_s() > 0.0
                      else 'stepping'),
            'sim_time_s': self.sim.t_ns / NS,
            'steps': float(self._stats.steps),
            'rate_hz': self.params.rate_hz,
            'diagnostics_rate_hz': self.options.diagnostics_rate_hz,
            'real_time_factor_target': self.options.real_time_factor,
            **figures,
            'energy_j': float(row[_COL['energy']]),
            'rope_tension_n': float(row[_COL['tension']]),
            'limits_reached': self._limits_reached(),
            'commands_received': float(self._commands_received),
            'commands_rejected': float(self._commands_rejected),
            'commands_limited': float(self._commands_limited),
            'command_wait_s': self._waited_s(),
            'lockstep': str(self.options.lockstep).lower(),
            'pending_reset': ', '.join(self._pending_names) or 'none',
            'error': str(self._tipped or '') or self._failure or 'none',
        }
        for name, count in self._counts.items():
            values[f'published {name}'] = float(count)
        return values

    def _limits_reached(self) -> str:
        q = self.sim.q
        hit = [name for i, name in enumerate(ACTUATORS)
               if q[i] <= self.params.q_low[i] + 1e-9 or q[i] >= self.params.q_high[i] - 1e-9]
        return ', '.join(hit) or 'none'


def checked(flat: dict[str, Any], own: dict[str, Any]) -> tuple[
        DynamicsParams, NodeOptions, dict[str, Any]]:
    """The model's parameters, the node's options and its own values (NODE_PARAMETERS),
    checked: the one check of a value given at start and of the same value set live.

    Raises:
        ParameterError: naming the parameter, the value, the unit and what is allowed.
    """
    values = {spec.name: spec.check(own[spec.name]) for spec in NODE_PARAMETERS}
    return (DynamicsParams.from_parameters(flat), NodeOptions.from_parameters(flat | values),
            values)


def startable(params: DynamicsParams, names: list[str] | None = None) -> CraneSimulator:
    """The simulator of params at t = 0, or why the model cannot start from them.

    Args:
        params: a checked parameter set.
        names: the parameters that changed, for the message (None: the whole set).
    Raises:
        ParameterError: the fixed RK4 step is unstable on the model or costs too much
            (stability.check_integrable, check_node_cost), building the initial state failed
            (any error: a singular inertia, an overflow, ...) or it is not finite; the message
            says which parameters and why.
    """
    check_integrable(params)
    check_node_cost(params)
    which = ', '.join(names) if names else 'the parameters'
    try:
        sim = CraneSimulator(params)
        finite = bool(np.all(np.isfinite(sim.y)) and np.all(np.isfinite(sim.outputs())))
    except Exception as err:  # noqa: BLE001 - whatever the model raises, it is the set's fault
        raise ParameterError(f'{which}: the model cannot start from this parameter set: '
                             f'{type(err).__name__}: {err}') from err
    if not finite:
        raise ParameterError(f'{which}: the model cannot start from this parameter set: the '
                             'initial state is not finite')
    return sim


def main(args: list[str] | None = None) -> int:
    """Run crane_dynamics (python -m crane_sim.nodes.dynamics --ros-args ...)."""
    parameters = ('parameters (tabled with their meaning in docs/interface.md#parameters):\n'
                  + _ros.spec_lines(schema.DYNAMICS + NODE_PARAMETERS))
    return _ros.run_main(CraneDynamics, args, spin=lambda node: node.run(),
                         help_text=_ros.usage('dynamics', __doc__ or '', parameters))


if __name__ == '__main__':
    raise SystemExit(main())
