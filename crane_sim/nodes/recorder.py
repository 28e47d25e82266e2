"""recorder: records topics into an MCAP bag in the rosbag2 layout (crane_sim.bag.writer).

Messages are written as received (raw CDR, never decoded); in one process with their
publisher (crane_sim.nodes.composed) they can be handed over as published (take_directly).
The node subscribes to the chosen topics as their publishers appear (periodic graph
discovery), with a QoS adapted to what the publishers offer, as `ros2 bag record` does. To
keep up with fast publishers, the callback of a subscription takes every message waiting in
that subscription's queue (up to `max_take_per_wakeup`), so the executor wakes once per burst,
not once per message.

Parameters (config/recorder.yaml): see RecorderOptions. Services: ~/pause, ~/resume, ~/split
(std_srvs/Trigger). The crane's parameters (`parameters_from`, default crane_dynamics) are asked
through its parameter services when it appears, and again whenever they change, and stored in
the bag's metadata.yaml (custom_data crane_sim.parameters, as crane-sim run stores them), so
that export, plot and metrics rebuild the run from the bag alone.

On simulation time (use_sim_time) nothing is logged at wall time. Before the recorder's clock
has moved from 0 (no clock yet), a message whose type starts with a header (or a time, as
rosgraph_msgs/Clock) is logged at that stamp when it is a simulation time (the crane's first
messages keep their own times), others at 0; one stamped with a wall-clock time (rosout,
parameter events: timebase.on_wall_clock) is held (at most HELD_LIMIT, the oldest dropped and
counted beyond) and logged at the clock's first time once it moves (at 0 if the recorder stops
before any clock).

SIGINT and SIGTERM stop it one executor wake-up later (the callbacks ready then run first),
after it has taken what waits in its subscriptions; SIGINT, SIGTERM and shutdown finish the
bag and write metadata.yaml; after SIGKILL,
`crane-sim bag recover BAG` rebuilds it up to the last flushed chunk.

A write the file system refuses (a full disk, an I/O error) stops the recorder: one ERROR log
line says what failed, an ERROR status `recorder` goes out on `diagnostics`, the bag file is
closed without its summary (the chunks flushed before stay in it: `crane-sim bag recover`), and
the process exits with status 1. At start it publishes an OK status on `diagnostics`.

Run: python -m crane_sim.nodes.recorder --ros-args --params-file config/recorder.yaml
"""
from __future__ import annotations

import re
import signal
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from types import FrameType
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import GetParameters
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import QoSMessageLostInfo, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.subscription import Subscription
from std_srvs.srv import Trigger

from crane_sim.bag.errors import BagError, BagWriterError
from crane_sim.bag.typestore import msgdef_and_hash
from crane_sim.bag.writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE_BYTES, BagWriter
from crane_sim.errors import ParameterError
from crane_sim.model import schema
from crane_sim.nodes import _ros, conversions
from crane_sim.output_path import check_output
from crane_sim.runs.trajectory import PARAMETERS_KEY, parameters_custom_data
from crane_sim.timebase import NS, on_wall_clock

HELD_LIMIT = 10_000
"""Wall-stamped messages held on simulation time until the first clock, at most (the oldest
are dropped first)."""
PERIOD_RANGE_S = (1e-3, 3600.0)
"""Allowed discovery_period_s and flush_period_s, s (wall clock)."""


@dataclass(frozen=True)
class RecorderOptions:
    """Parameters of the recorder node.

    Attributes:
        output: bag folder to create ('' : rosbag2_YYYY_MM_DD-HH_MM_SS in the working folder).
        topics: topics to record (relative names resolve in the node's namespace).
        include_regex: also record topics whose full name matches (re.search; '' : none).
        exclude_regex: never record topics whose full name matches ('' : none).
        all_topics: record every topic (hidden ones only with include_hidden).
        include_hidden: with all_topics or include_regex, also topics with a '_'-led token.
        compression: MCAP chunk compression, 'zstd', 'lz4' or 'none'.
        max_bag_size_bytes: split at this .mcap size, bytes (0: never).
        max_bag_duration_s: split at this recorded duration per file, s (0: never).
        chunk_size_bytes: uncompressed MCAP chunk size, bytes.
        qos_depth: history depth of the subscriptions, messages (>= 1).
        discovery_period_s: period of the graph discovery of new topics, s (wall clock).
        flush_period_s: period at which the open chunk is written out, s (wall clock); bounds
            what a SIGKILL loses.
        max_take_per_wakeup: messages taken from one subscription per executor wake-up.
        start_paused: start without recording (until ~/resume).
        parameters_from: the node whose crane_dynamics parameters are stored in the bag
            (relative names resolve in the node's namespace; '' : none).
    """

    output: str = ''
    topics: tuple[str, ...] = ()
    include_regex: str = ''
    exclude_regex: str = ''
    all_topics: bool = False
    include_hidden: bool = False
    compression: str = 'zstd'
    max_bag_size_bytes: int = 0
    max_bag_duration_s: float = 0.0
    chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES
    qos_depth: int = 1000
    discovery_period_s: float = 0.1
    flush_period_s: float = 1.0
    max_take_per_wakeup: int = 1000
    start_paused: bool = False
    parameters_from: str = 'crane_dynamics'

    def __post_init__(self) -> None:
        if not (self.topics or self.include_regex or self.all_topics):
            msg = 'recorder: nothing to record: set topics, include_regex or all_topics'
            raise ParameterError(msg)
        for name in ('include_regex', 'exclude_regex'):
            _ros.check_regex(name, getattr(self, name))
        if self.compression not in COMPRESSIONS:
            msg = f'compression = {self.compression!r}: one of {", ".join(COMPRESSIONS)}'
            raise ParameterError(msg)
        checks = (('max_bag_size_bytes', 0, 'bytes'), ('max_bag_duration_s', 0, 's'),
                  ('chunk_size_bytes', 1, 'bytes'), ('qos_depth', 1, 'messages'),
                  ('max_take_per_wakeup', 1, 'messages'))
        for name, low, unit in checks:
            if getattr(self, name) < low:
                msg = f'{name} = {getattr(self, name)!r} {unit}: must be >= {low}'
                raise ParameterError(msg)
        for name in ('discovery_period_s', 'flush_period_s'):
            # A timer's period: below a millisecond it spins, beyond an hour it never comes.
            if not PERIOD_RANGE_S[0] <= getattr(self, name) <= PERIOD_RANGE_S[1]:
                msg = (f'{name} = {getattr(self, name)!r} s: allowed: a period in '
                       f'[{PERIOD_RANGE_S[0]:g}, {PERIOD_RANGE_S[1]:g}] s')
                raise ParameterError(msg)


def _duration(ns: int) -> dict[str, int]:
    sec, nsec = divmod(ns, NS)
    return {'sec': sec, 'nsec': nsec}


def qos_to_bag(qos: QoSProfile) -> dict[str, Any]:
    """An offered QoS profile in rosbag2's version-9 metadata form."""
    return {
        'history': qos.history.name.lower(),
        'depth': qos.depth,
        'reliability': qos.reliability.name.lower(),
        'durability': qos.durability.name.lower(),
        'deadline': _duration(qos.deadline.nanoseconds),
        'lifespan': _duration(qos.lifespan.nanoseconds),
        'liveliness': qos.liveliness.name.lower(),
        'liveliness_lease_duration': _duration(qos.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': qos.avoid_ros_namespace_conventions,
    }


def adapted_qos(offers: list[QoSProfile], depth: int) -> QoSProfile:
    """The subscription QoS that matches every offer (rosbag2's adapt_request_to_offers).

    Reliable only if every publisher is, transient-local only if every publisher is.
    """
    reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def is_hidden(topic: str) -> bool:
    """A hidden topic has a name token that starts with '_'."""
    return any(token.startswith('_') for token in topic.split('/'))


@dataclass
class _TopicRecording:
    """One recorded topic: its bag id, subscription and what was lost."""

    name: str
    topic_id: int
    msg_class: type
    msgtype: str = ''
    subscription: Subscription | None = None
    single_publisher: bool = True
    last_sequence: int = 0
    received: int = 0
    lost_reported_by_dds: int = 0
    sequence_gaps: int = 0

    @property
    def lost(self) -> int:
        """Messages known lost: DDS reports and sequence gaps count the same losses."""
        return max(self.lost_reported_by_dds, self.sequence_gaps)


class _Polled(CallbackGroup):
    """The group of subscriptions the executor never waits on (nor their event handlers):
    Recorder.take_waiting takes their messages."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class Recorder(Node):
    """Records the chosen topics into an MCAP bag (see the module docstring).

    Args:
        polled: subscribe outside the executor's wait set, each wait of which then costs
            less; whoever runs the node calls take_waiting() (composition: at every step of
            the crane in the same process), and the flush timer does every flush_period_s.
    """

    def __init__(self, *, polled: bool = False, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self._polled = _Polled() if polled else None
        self.options = _ros.declare_options(self, RecorderOptions)
        opts = self.options
        self._topics_wanted = {self.resolve_topic_name(t) for t in opts.topics}
        self._include = re.compile(opts.include_regex) if opts.include_regex else None
        self._exclude = re.compile(opts.exclude_regex) if opts.exclude_regex else None
        output = check_output(opts.output or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S'),
                              'parameter output', folder=True)
        self._bag: BagWriter | None = BagWriter(
            output, compression=opts.compression, max_bag_size_bytes=opts.max_bag_size_bytes,
            max_bag_duration_ns=round(opts.max_bag_duration_s * NS),
            chunk_size_bytes=opts.chunk_size_bytes)
        self._bag.open()
        self._bag_path = self._bag.path
        self._recordings: dict[str, _TopicRecording] = {}
        self._ignored: set[str] = set()
        self._paused = opts.start_paused
        self._skipped_while_paused = 0
        self._lost_logged = 0
        self._sim_time = self.get_parameter('use_sim_time').value
        self._stamped: dict[str, bool] = {}   # by type: a header stamp at the front?
        # On simulation time before the first clock: (recording, cdr, publish time ns).
        self._held: deque[tuple[_TopicRecording, bytes, int]] = deque(maxlen=HELD_LIMIT)
        self._held_dropped = 0
        self._parameters_client = None
        self._parameters_asked = False
        self._parameters_stored = False
        if opts.parameters_from:
            crane = opts.parameters_from
            if not crane.startswith('/'):
                crane = self.get_namespace().rstrip('/') + '/' + crane
            self._crane = crane
            self._parameters_client = self.create_client(GetParameters,
                                                         f'{crane}/get_parameters')
            self.create_subscription(ParameterEvent, '/parameter_events',
                                     self._on_parameter_event, 100)
        self.failure = ''
        self._diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/split', self._on_split)
        self._stop_guard = self.create_guard_condition(self._on_stop)
        self._stopping = False
        self.create_timer(opts.discovery_period_s, self._discover, clock=steady)
        self.create_timer(opts.flush_period_s, self._flush, clock=steady)
        self.get_logger().info(f'recording into {self._bag.path}'
                               + (' (paused)' if self._paused else ''))
        self._publish_status(DiagnosticStatus.OK, f'recording into {self._bag.path}')
        self._discover()

    # -- failure --------------------------------------------------------------------------------
    def _publish_status(self, level: bytes | int, message: str) -> None:
        status = DiagnosticStatus(name='recorder', message=message, hardware_id='')
        status.level = level if isinstance(level, bytes) else bytes([level])
        status.values = [KeyValue(key='bag', value=str(self._bag_path)),
                         KeyValue(key='messages', value=str(
                             self._bag.message_count if self._bag is not None else 0))]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array)

    def _fail(self, err: BagError) -> None:
        """The bag cannot be written: say so once, keep what reached the disk, and stop."""
        if self.failure:
            return
        self.failure = str(err)
        self.get_logger().error(f'recording stopped: {self.failure}')
        self._publish_status(DiagnosticStatus.ERROR, f'recording stopped: {self.failure}')
        self._diag_pub.wait_for_all_acked(Duration(seconds=2))
        if self._bag is not None:
            self._bag.abort()
            self._bag = None
        self._stop_guard.trigger()

    # -- discovery ----------------------------------------------------------------------------
    def _wanted(self, topic: str) -> bool:
        if self._exclude is not None and self._exclude.search(topic):
            return False
        if topic in self._topics_wanted:
            return True
        if is_hidden(topic) and not self.options.include_hidden:
            return False
        return self.options.all_topics or bool(
            self._include is not None and self._include.search(topic))

    def _discover(self) -> None:
        client = self._parameters_client
        if client is not None and not self._parameters_asked and client.service_is_ready():
            self._parameters_asked = True
            request = GetParameters.Request(
                names=[spec.name for spec in schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY])
            client.call_async(request).add_done_callback(self._on_parameters)
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recordings:
                self._recordings[topic].single_publisher = self.count_publishers(topic) <= 1
                continue
            if topic in self._ignored or not self._wanted(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if publishers:
                self._subscribe(topic, types, publishers)

    def _subscribe(self, topic: str, types: list[str], publishers: list[Any]) -> None:
        recording = self._add_recording(topic, types, publishers)
        if recording is None:
            return
        qos = adapted_qos([p.qos_profile for p in publishers], self.options.qos_depth)
        recording.subscription = self.create_subscription(
            recording.msg_class, topic, _Intake(self, recording), qos, raw=True,
            callback_group=self._polled, event_callbacks=SubscriptionEventCallbacks(
                message_lost=lambda info, r=recording: self._on_lost(r, info)))
        self.get_logger().info(
            f'recording {topic} [{recording.msgtype}] {qos.reliability.name.lower()} '
            f'{qos.durability.name.lower()} depth {qos.depth}')

    def _add_recording(self, topic: str, types: list[str],
                       publishers: list[Any]) -> _TopicRecording | None:
        """Add topic to the bag, with the type and QoS its publishers offer (None: it is
        not recorded: a type that does not import, or the bag failed)."""
        msgtype = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{topic} has several types {types}: recording {msgtype}')
        try:
            msg_class = conversions.msg_class(msgtype)
        except ImportError as err:
            self.get_logger().warning(f'not recording {topic}: {err}')
            self._ignored.add(topic)
            return None
        try:
            msgdef, known_hash = msgdef_and_hash(msgtype)
        except BagError as err:
            self.get_logger().warning(f'{topic}: {err}; its bag schema stays empty')
            msgdef, known_hash = '', ''
        if self._bag is None:
            return None
        offered_hash = str(publishers[0].topic_type_hash)
        rihs01 = offered_hash if offered_hash.startswith('RIHS01_') else known_hash
        offers = [p.qos_profile for p in publishers]
        try:
            topic_id = self._bag.add_topic(topic, msgtype, msgdef=msgdef, rihs01=rihs01,
                                           offered_qos_profiles=[qos_to_bag(q) for q in offers])
        except BagWriterError as err:
            self._fail(err)
            return None
        recording = _TopicRecording(name=topic, topic_id=topic_id, msg_class=msg_class,
                                    msgtype=msgtype, single_publisher=len(publishers) == 1)
        self._recordings[topic] = recording
        return recording

    def take_directly(self, topic: str) -> Callable[[bytes, int], None] | None:
        """Record a topic published in this process from its messages handed over as they
        are published, instead of a subscription (composition: crane_sim.nodes.composed).

        Args:
            topic: the topic's full name; its publisher must exist (it is in the graph).
        Returns:
            What takes each message: (its CDR bytes, its time, ns: the log time on
            simulation time); None when the topic is not recorded, or is through a
            subscription already.
        """
        if topic in self._recordings or topic in self._ignored or not self._wanted(topic):
            return None
        publishers = self.get_publishers_info_by_topic(topic)
        if not publishers:
            return None
        recording = self._add_recording(topic, [publishers[0].topic_type], publishers)
        if recording is None:
            return None
        self.get_logger().info(f'recording {topic} [{recording.msgtype}] directly from its '
                               'publisher in this process')

        def take(cdr: bytes, time_ns: int) -> None:
            recording.received += 1
            if self._paused:
                self._skipped_while_paused += 1
            elif self._bag is not None:
                if len(cdr) % 4:   # as on the wire: rmw pads a message to whole 4 bytes
                    cdr += bytes(-len(cdr) % 4)
                if self._held and self._sim_time and time_ns:
                    self._release_held(time_ns)
                wall = time.time_ns()
                try:
                    self._bag.write(recording.topic_id, time_ns if self._sim_time else wall,
                                    cdr, publish_time_ns=wall)
                except BagWriterError as err:
                    self._fail(err)
        return take

    # -- the crane's parameters --------------------------------------------------------------
    def _on_parameter_event(self, event: ParameterEvent) -> None:
        if event.node == self._crane:
            self._parameters_asked = False   # ask again at the next discovery

    def _on_parameters(self, future: Any) -> None:
        response = future.result()
        if response is None or self._bag is None:
            return
        names = [spec.name for spec in schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY]
        given = {name: _ros.plain(parameter_value_to_python(value))
                 for name, value in zip(names, response.values)
                 if parameter_value_to_python(value) is not None}
        if not given:
            return
        for key, text in parameters_custom_data(given).items():   # and their digest
            self._bag.set_custom_data(key, text)
        if not self._parameters_stored:
            self._parameters_stored = True
            self.get_logger().info(f'storing the parameters of {self._crane} in the bag '
                                   f'({PARAMETERS_KEY})')

    # -- messages -----------------------------------------------------------------------------
    def now_ns(self) -> int | None:
        """The log time of what is received now on simulation time, ns (None: on wall time
        the log time is each message's receipt time). Read once per wake-up: the clock moves
        only in a callback of this node's own executor, never while one runs."""
        return self.get_clock().now().nanoseconds if self._sim_time else None

    def store(self, recording: _TopicRecording, cdr: bytes, info: dict[str, Any],
              now_ns: int | None) -> None:
        """Write one received message (or count it, while paused); now_ns: see now_ns()."""
        recording.received += 1
        sequence = info.get('publication_sequence_number') or 0
        if recording.single_publisher and recording.last_sequence and \
                sequence > recording.last_sequence + 1:
            recording.sequence_gaps += sequence - recording.last_sequence - 1
        recording.last_sequence = sequence
        if self._paused:
            self._skipped_while_paused += 1
            return
        bag = self._bag
        if bag is None:
            return
        if now_ns is None:
            log_time = info['received_timestamp']
        elif now_ns == 0:   # no clock yet
            log_time = _front_stamp_ns(cdr) if self._has_stamp(recording.msg_class) else 0
            if on_wall_clock(log_time):   # never a wall time on simulation time: hold it
                if len(self._held) == HELD_LIMIT:
                    self._held_dropped += 1
                self._held.append((recording, cdr, info['source_timestamp']))
                return
        else:
            if self._held:
                self._release_held(now_ns)
            log_time = now_ns
        try:
            bag.write(recording.topic_id, log_time, cdr, publish_time_ns=info['source_timestamp'])
        except BagWriterError as err:
            self._fail(err)

    def _release_held(self, clock_ns: int) -> None:
        """Log what was held before the first clock (wall-clock stamps) at clock_ns, the
        clock's first time, ns."""
        held, self._held = self._held, deque(maxlen=HELD_LIMIT)
        if self._held_dropped:
            self.get_logger().warning(
                f'{self._held_dropped} messages stamped with wall-clock time before the first '
                f'clock were dropped (more than {HELD_LIMIT} held)')
        for recording, cdr, publish_ns in held:
            if self._bag is None:
                return
            try:
                self._bag.write(recording.topic_id, clock_ns, cdr, publish_time_ns=publish_ns)
            except BagWriterError as err:
                self._fail(err)
                return

    def _has_stamp(self, msg_class: type) -> bool:
        """Whether messages of msg_class start with a header or a time (their stamp)."""
        name = msg_class.__name__
        if name not in self._stamped:
            fields = list(msg_class.get_fields_and_field_types().values())  # type: ignore
            self._stamped[name] = bool(fields) and fields[0] in (
                'std_msgs/Header', 'builtin_interfaces/Time')
        return self._stamped[name]

    def _on_lost(self, recording: _TopicRecording, info: QoSMessageLostInfo) -> None:
        recording.lost_reported_by_dds += info.total_count_change

    def _flush(self) -> None:
        if self._polled is not None:
            self.take_waiting()
        if self._bag is None:
            return
        if self._held:
            now_ns = self.now_ns()
            if now_ns:
                self._release_held(now_ns)
        try:
            self._bag.flush()
        except BagWriterError as err:
            self._fail(err)
            return
        lost = sum(r.lost for r in self._recordings.values())
        if lost > self._lost_logged:
            self._lost_logged = lost
            self.get_logger().warning(f'{lost} messages lost so far: {self._lost_summary()}')

    def _lost_summary(self) -> str:
        return ', '.join(
            f'{r.name}: {r.lost} (DDS {r.lost_reported_by_dds}, sequence gaps '
            f'{r.sequence_gaps})' for r in self._recordings.values() if r.lost) or 'none'

    # -- services -----------------------------------------------------------------------------
    def _on_pause(self, _request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self._paused = True
        response.success, response.message = True, 'paused'
        return response

    def _on_resume(self, _request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        self._paused = False
        response.success, response.message = True, 'recording'
        return response

    def _on_split(self, _request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        if self._bag is None:
            response.success, response.message = False, f'not recording: {self.failure}'
            return response
        try:
            self._bag.split()
        except BagWriterError as err:
            self._fail(err)
            response.success, response.message = False, str(err)
            return response
        response.success, response.message = True, str(self._bag.files[-1])
        return response

    # -- the end --------------------------------------------------------------------------------
    def request_stop(self, signum: int = 0, _frame: FrameType | None = None) -> None:
        """Signal handler: wake the executor, which then shuts the context down cleanly."""
        self._stop_guard.trigger()

    def take_waiting(self) -> None:
        """Store every message received and not yet taken, on every subscription."""
        now_ns = self.now_ns()
        for recording in self._recordings.values():
            if recording.subscription is not None and not self.failure:
                recording.subscription.callback.take_waiting(self.options.qos_depth, now_ns)

    def _on_stop(self) -> None:
        if not self._stopping:
            # First let the callbacks ready now run (in one process, the other nodes' last
            # ones: a commander's answer to the last clock), then stop at the next wake-up.
            self._stopping = True
            self._stop_guard.trigger()
            return
        if not self.failure:   # else its ERROR line stays the last
            self.get_logger().info('stopping: finishing the bag')
            self.take_waiting()
        self.context.try_shutdown()

    def close_bag(self) -> None:
        """Finish the bag and write metadata.yaml (once); logs what was recorded and lost."""
        if self._bag is None:
            return
        if self._held:   # stopped before any clock: at the clock's reading, 0
            self._release_held(self.now_ns() or 0)
            if self._bag is None:
                return
        bag, self._bag = self._bag, None
        lost = sum(r.lost for r in self._recordings.values())
        bag.set_custom_data('lost_messages', str(lost))
        bag.set_custom_data('skipped_while_paused', str(self._skipped_while_paused))
        try:
            bag.close()
        except BagWriterError as err:
            self.failure = self.failure or str(err)
            self.get_logger().error(f'the bag could not be finished: {err}')
            return
        self.get_logger().info(
            f'bag {bag.path} closed: {bag.message_count} messages, lost {lost} '
            f'({self._lost_summary()})')

    def destroy_node(self) -> None:
        self.close_bag()
        super().destroy_node()


def _front_stamp_ns(cdr: bytes) -> int:
    """The time (ns) a CDR message starts with (a header's stamp, a Clock's time): int32
    seconds and uint32 nanoseconds after the 4-byte encapsulation, in its byte order."""
    order = 'little' if cdr[1] & 1 else 'big'
    sec = int.from_bytes(cdr[4:8], order, signed=True)
    return max(0, sec * NS + int.from_bytes(cdr[8:12], order))


class _Intake:
    """Subscription callback: stores the message, then takes the rest of the queue directly."""

    def __init__(self, recorder: Recorder, recording: _TopicRecording) -> None:
        self._recorder = recorder
        self._recording = recording

    def __call__(self, cdr: bytes, info: dict[str, Any]) -> None:
        recorder, recording = self._recorder, self._recording
        now_ns = recorder.now_ns()
        recorder.store(recording, cdr, info, now_ns)
        self.take_waiting(recorder.options.max_take_per_wakeup - 1, now_ns)

    def take_waiting(self, most: int, now_ns: int | None) -> None:
        """Store what waits in the subscription's queue, at most most messages."""
        recorder, recording = self._recorder, self._recording
        subscription = recording.subscription
        assert subscription is not None
        handle, store, msg_class = subscription.handle, recorder.store, recording.msg_class
        with handle:
            for _ in range(most):
                taken = handle.take_message(msg_class, True)
                if taken is None or recorder.failure:
                    return
                store(recording, taken[0], taken[1], now_ns)


def _spin(node: Recorder) -> None:
    # Instead of rclpy's handlers (a KeyboardInterrupt could strike inside a write): wake the
    # executor, which shuts down between callbacks.
    signal.signal(signal.SIGINT, node.request_stop)
    signal.signal(signal.SIGTERM, node.request_stop)
    rclpy.spin(node)


def main(args: list[str] | None = None) -> int:
    """Run the recorder node until SIGINT, SIGTERM or shutdown; the bag is always finished.

    Returns 0; 2 for a bad parameter or a bag that cannot be created; 1 if writing the bag
    failed (the ERROR log line says why).
    """
    made: list[Recorder] = []

    def make() -> Recorder:
        made.append(Recorder())
        return made[-1]

    parameters = ('parameters (their meaning: config/recorder.yaml, docs/bags.md):\n'
                  + _ros.option_lines(RecorderOptions))
    code = _ros.run_main(make, args, spin=_spin, label='recorder',  # type: ignore[arg-type]
                         help_text=_ros.usage('recorder', __doc__ or '', parameters))
    return 1 if code == 0 and made and made[0].failure else code


if __name__ == '__main__':
    raise SystemExit(main())
