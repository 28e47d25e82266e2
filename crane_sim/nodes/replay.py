"""replay: plays a bag (from the recorder or an offline run) back onto its topics.

The serialized messages are published as they are in the bag (raw CDR), with the bag's timing
scaled by `rate`, from `start_offset_s`, once or in a loop, with topic include and exclude.
Each publisher takes the QoS the recorded publishers offered (reliability, durability).
`publish_clock` publishes /clock from bag time, as `ros2 bag play --clock` does. Topics are
remapped with the usual ROS arguments: `--ros-args -r /joint_states:=/replayed/joint_states`.
Services: ~/pause and ~/resume (std_srvs/Trigger).

A bag that cannot be read to its end (a corrupt chunk) stops the replay: the messages before
the damage are played, then one error line names the file and the damage, and the node exits
with status 1 (run `crane-sim bag recover BAG` and play the recovered bag).

Run: python -m crane_sim.nodes.replay --ros-args --params-file config/replay.yaml -p bag:=B
"""
from __future__ import annotations

import re
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from crane_sim.bag.errors import BagError
from crane_sim.bag.metadata import TopicInfo
from crane_sim.bag.reader import BagMessage, BagReader
from crane_sim.errors import ParameterError
from crane_sim.nodes import _ros, conversions
from crane_sim.timebase import NS

CLOCK_TOPIC = '/clock'
RATE_RANGE = (1e-3, 1e6)
"""Allowed playback rates (bag seconds per wall second)."""
CLOCK_RATE_RANGE_HZ = (1e-3, 1e4)
"""Allowed clock_rate_hz, Hz of wall time."""
MAX_WAIT_S = 1.0
"""Longest single wait for a message's time, s: a long gap is waited in slices."""


@dataclass(frozen=True)
class ReplayOptions:
    """Parameters of the replay node.

    Attributes:
        bag: the bag folder (or .mcap file) to play.
        rate: playback speed factor (2.0: twice as fast), > 0.
        start_offset_s: start this far after the bag's first message, s of bag time.
        loop: play again from the start (offset) when the end is reached.
        topics: only these topics ([]: all).
        include_regex: also (or, without topics: only) topics whose name matches ('' : none).
        exclude_regex: never topics whose name matches.
        publish_clock: publish /clock from bag time (the recorded /clock is then not played).
        clock_rate_hz: rate of the /clock messages, Hz of wall time.
        qos_depth: history depth of the publishers, messages.
        start_paused: wait for ~/resume before playing.
        wait_for_subscribers_s: before playing, wait up to this long for every publisher to
            have a subscriber, s (0: do not wait).
        exit_when_done: shut down after the last message once subscribers acknowledged it.
    """

    bag: str = ''
    rate: float = 1.0
    start_offset_s: float = 0.0
    loop: bool = False
    topics: tuple[str, ...] = ()
    include_regex: str = ''
    exclude_regex: str = ''
    publish_clock: bool = False
    clock_rate_hz: float = 40.0
    qos_depth: int = 1000
    start_paused: bool = False
    wait_for_subscribers_s: float = 0.0
    exit_when_done: bool = True

    def __post_init__(self) -> None:
        if not self.bag:
            msg = 'bag is empty: give the bag folder to play (-p bag:=PATH)'
            raise ParameterError(msg)
        for name, unit, (low, high) in (('rate', '', RATE_RANGE),
                                        ('clock_rate_hz', ' Hz', CLOCK_RATE_RANGE_HZ)):
            if not low <= getattr(self, name) <= high:
                msg = (f'{name} = {getattr(self, name)!r}{unit}: allowed: a number in '
                       f'[{low:g}, {high:g}]')
                raise ParameterError(msg)
        for name in ('start_offset_s', 'wait_for_subscribers_s'):
            if getattr(self, name) < 0:
                msg = f'{name} = {getattr(self, name)!r} s: must be >= 0'
                raise ParameterError(msg)
        if self.qos_depth < 1:
            msg = f'qos_depth = {self.qos_depth!r} messages: must be >= 1'
            raise ParameterError(msg)
        for name in ('include_regex', 'exclude_regex'):
            _ros.check_regex(name, getattr(self, name))

    def selects(self, topic: str) -> bool:
        """Whether `topic` is played."""
        if self.exclude_regex and re.search(self.exclude_regex, topic):
            return False
        if self.publish_clock and topic == CLOCK_TOPIC:
            return False
        if not self.topics and not self.include_regex:
            return True
        return topic in self.topics or bool(
            self.include_regex and re.search(self.include_regex, topic))


def qos_from_bag(topic: TopicInfo, depth: int) -> QoSProfile:
    """Publisher QoS from the recorded offers: reliable and transient-local only if all were."""
    offers = topic.offered_qos_profiles
    reliable = all(str(o.get('reliability')) in ('reliable', '1') for o in offers)
    latched = bool(offers) and all(
        str(o.get('durability')) in ('transient_local', '1') for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Replay(Node):
    """Plays a bag back in a thread of its own; the executor serves pause and resume."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('replay', **kwargs)
        self.options = _ros.declare_options(self, ReplayOptions)
        self._reader = BagReader(self.options.bag)
        self._reader.open()
        self._bag_publishers: dict[str, Publisher] = {}
        for topic in self._reader.topics:
            if not self.options.selects(topic.name):
                continue
            try:
                msg_class = conversions.msg_class(topic.msgtype)
            except ImportError as err:
                self.get_logger().warning(f'not playing {topic.name}: {err}')
                continue
            self._bag_publishers[topic.name] = self.create_publisher(
                msg_class, topic.name, qos_from_bag(topic, self.options.qos_depth))
        self._clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, 10) \
            if self.options.publish_clock else None
        self._running = threading.Event()
        if not self.options.start_paused:
            self._running.set()
        self._stop = threading.Event()
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.published = 0
        self.failure = ''
        self._thread = threading.Thread(target=self._play, name='replay', daemon=True)
        self._thread.start()

    # -- playing ------------------------------------------------------------------------------
    def _play(self) -> None:
        try:
            self._play_all()
        except BagError as err:
            self.failure = f'{err} (after {self.published} messages); stopping'
            self.get_logger().error(self.failure)
            self.context.try_shutdown()

    def _play_all(self) -> None:
        opts = self.options
        self._wait_for_subscribers()
        start = self._reader.start_time_ns + round(opts.start_offset_s * NS)
        self.get_logger().info(
            f'playing {self._reader.path}: {len(self._bag_publishers)} topics, rate {opts.rate}')
        while not self._stop.is_set():
            self._play_once(start)
            if not opts.loop:
                break
        if self._stop.is_set() or not opts.exit_when_done:
            return
        for pub in self._bag_publishers.values():
            pub.wait_for_all_acked(Duration(seconds=5))
        self.get_logger().info(f'done: {self.published} messages published')
        self.context.try_shutdown()

    def _play_once(self, start_ns: int) -> None:
        """One pass from bag time `start_ns`, paced by the wall clock (monotonic)."""
        clock_period_ns = round(NS / self.options.clock_rate_hz)
        base_wall = time.monotonic_ns()
        for message in self._reader.messages(topics=list(self._bag_publishers), start_ns=start_ns):
            base_wall = self._wait_until(message.log_time_ns, start_ns, base_wall,
                                         clock_period_ns)
            if self._stop.is_set():
                return
            self._publish(message)

    def _wait_until(self, bag_ns: int, start_ns: int, base_wall: int,
                    clock_period_ns: int) -> int:
        """Sleep until bag time `bag_ns` is due, publishing /clock meanwhile; honour pause.

        Returns the wall time (ns, monotonic) that bag time `start_ns` maps to, moved on by
        the time spent paused.
        """
        rate = self.options.rate
        while not self._stop.is_set():
            if not self._running.is_set():
                paused_at = time.monotonic_ns()
                while not self._running.wait(0.1) and not self._stop.is_set():
                    pass
                base_wall += time.monotonic_ns() - paused_at
            now = time.monotonic_ns()
            due = base_wall + round((bag_ns - start_ns) / rate)
            if self._clock_pub is not None:
                self._publish_clock(start_ns + round((min(now, due) - base_wall) * rate))
            if now >= due:
                return base_wall
            step = due - now if self._clock_pub is None else min(due - now, clock_period_ns)
            self._stop.wait(min(step / NS, MAX_WAIT_S))
        return base_wall

    def _publish(self, message: BagMessage) -> None:
        self._bag_publishers[message.topic].publish(message.cdr)
        self.published += 1

    def _publish_clock(self, bag_ns: int) -> None:
        assert self._clock_pub is not None
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(bag_ns, NS)
        self._clock_pub.publish(clock)

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self.options.wait_for_subscribers_s
        while time.monotonic() < deadline and not self._stop.is_set():
            if all(p.get_subscription_count() for p in self._bag_publishers.values()):
                return
            self._stop.wait(0.05)

    # -- services -----------------------------------------------------------------------------
    def _on_pause(self, _request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self._running.clear()
        response.success, response.message = True, 'paused'
        return response

    def _on_resume(self, _request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        self._running.set()
        response.success, response.message = True, 'playing'
        return response

    def destroy_node(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._reader.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the replay node until the bag is played, SIGINT, SIGTERM or shutdown.

    Returns 0, 2 for a bad parameter or an unreadable bag, 1 if the bag failed mid-play.
    """
    made: list[Replay] = []

    def make() -> Replay:
        made.append(Replay())
        return made[-1]

    parameters = ('parameters (their meaning: config/replay.yaml, docs/bags.md):\n'
                  + _ros.option_lines(ReplayOptions))
    code = _ros.run_main(make, args, label='replay',
                         help_text=_ros.usage('replay', __doc__ or '', parameters))
    if code == 0 and made and made[0].failure:
        print(f'replay: {made[0].failure}', file=sys.stderr, flush=True)
        return 1
    return code


if __name__ == '__main__':
    raise SystemExit(main())
