"""Load benchmark of the recorder node (a script that prints figures, not a test).

A publisher process sends sensor_msgs/JointState on a reliable topic, paced at given rates or
as fast as it can, for a given time; the recorder (crane_sim.nodes.recorder) records it. For
each phase the script prints what was published, what the bag holds, what was lost, the
recorded rate, MB/s and the recorder's CPU use (of one core, during the publishing window).
The same phases run against a naive recorder (an executor callback per message that decodes the
message and re-encodes it with rclpy.serialization before writing it), and one phase uses
100 kB messages for MB/s.

Run (about 6 min with the defaults):
    source scripts/env.sh
    python benchmarks/bench_recorder.py [--duration 30] [--rates 10000,20000,0] [--depth 10000]
        [--naive-rates 2000,10000,0] [--big-rates 2000,0] [--big-naive-rates 0]
A rate of 0 means as fast as the publisher can. Every process runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in the ROS_DOMAIN_ID given by --domain.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from array import array
from dataclasses import dataclass
from pathlib import Path

TOPIC = '/bench/joint_states'
JOINTS = ['slew', 'luff_cylinder', 'boom_angle', 'telescope', 'winch']
CLK_TCK = os.sysconf('SC_CLK_TCK')


# -- roles run in child processes --------------------------------------------------------------
def run_publisher(args: argparse.Namespace) -> None:
    """Publish JointState at args.rate msg/s (0: flat out) for args.duration s; print JSON."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    qos = QoSProfile(depth=args.depth, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, TOPIC, qos)
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    per_joint = max(1, args.size_bytes // (8 * len(JOINTS)))
    msg = JointState(name=list(JOINTS), velocity=[0.0] * len(JOINTS),
                     position=array('d', bytes(8 * per_joint * len(JOINTS))))
    print('START', flush=True)
    start = time.monotonic()
    end = start + args.duration
    sent = 0
    while True:
        now = time.monotonic()
        if now >= end:
            break
        due = int((now - start) * args.rate) + 1 if args.rate else sent + 100
        while sent < due:
            stamp = msg.header.stamp
            stamp.sec, stamp.nanosec = divmod(sent, 1_000_000_000)
            msg.position[0] = float(sent)
            pub.publish(msg)
            sent += 1
        if args.rate:
            time.sleep(max(0.0, start + sent / args.rate - time.monotonic()))
    seconds = time.monotonic() - start
    acked = pub.wait_for_all_acked(Duration(seconds=20))
    print(json.dumps({'published': sent, 'seconds': seconds, 'acked': acked}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def run_naive_recorder(args: argparse.Namespace) -> None:
    """One executor callback per message: decode, re-encode, write; print JSON at the end."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from crane_sim.bag.writer import BagWriter

    rclpy.init()
    node = rclpy.create_node('naive_recorder')
    bag = BagWriter(args.output)
    bag.open()
    topic_id = bag.add_topic(TOPIC, 'sensor_msgs/msg/JointState')
    received = [0]

    def on_message(msg: JointState) -> None:
        received[0] += 1
        bag.write(topic_id, node.get_clock().now().nanoseconds, serialize_message(msg))

    qos = QoSProfile(depth=args.depth, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, TOPIC, on_message, qos)
    stop = node.create_guard_condition(lambda: node.context.try_shutdown())
    signal.signal(signal.SIGINT, lambda *_: stop.trigger())
    node.create_timer(0.1, lambda: None)  # wakes the executor, so the handler above runs
    print('READY', flush=True)
    rclpy.spin(node)
    bag.close()
    print(json.dumps({'received': received[0]}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


# -- the orchestrator ---------------------------------------------------------------------------
@dataclass
class Phase:
    recorder: str
    rate: int
    size_bytes: int


@dataclass
class Result:
    phase: Phase
    published: int
    seconds: float
    recorded: int
    reported_lost: int
    cpu_percent: float
    bag_bytes: int

    @property
    def lost(self) -> int:
        return self.published - self.recorded


def _cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def _wait_for_line(proc: subprocess.Popen[str], word: str, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    assert proc.stdout is not None
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if word in line:
            return line
    msg = f'{proc.args!r}: no {word!r} within {timeout_s} s'
    raise RuntimeError(msg)


def run_phase(phase: Phase, args: argparse.Namespace, workdir: Path, env: dict[str, str]
              ) -> Result:
    bag = workdir / f'{phase.recorder}_{phase.rate or "max"}_{phase.size_bytes}'
    if phase.recorder == 'raw':
        command = [sys.executable, '-m', 'crane_sim.nodes.recorder', '--ros-args',
                   '-p', f'output:={bag}', '-p', f'topics:=[{TOPIC}]',
                   '-p', f'qos_depth:={args.depth}', '--log-level', 'warn']
        ready = None
    else:
        command = [sys.executable, __file__, '--role', 'naive-recorder', '--output', str(bag),
                   '--depth', str(args.depth)]
        ready = 'READY'
    recorder = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, text=True)
    publisher = None
    try:
        if ready:
            _wait_for_line(recorder, ready, 30)
        publisher = subprocess.Popen(
            [sys.executable, __file__, '--role', 'publisher', '--rate', str(phase.rate),
             '--duration', str(args.duration), '--size-bytes', str(phase.size_bytes),
             '--depth', str(args.depth)], env=env, stdout=subprocess.PIPE, text=True)
        _wait_for_line(publisher, 'START', 60)
        cpu0, wall0 = _cpu_seconds(recorder.pid), time.monotonic()
        report = json.loads(_wait_for_line(publisher, 'published', args.duration + 60))
        cpu1, wall1 = _cpu_seconds(recorder.pid), time.monotonic()
        publisher.wait(30)
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=60)
    finally:
        for proc in (publisher, recorder):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait()
    from crane_sim.bag.reader import BagReader

    with BagReader(bag) as reader:
        recorded = reader.message_count
        lost = int(reader.metadata.custom_data.get('lost_messages', '-1'))
    if phase.recorder == 'naive':
        received = json.loads(out.strip().splitlines()[-1])['received']
        assert received == recorded, (received, recorded)
    return Result(phase=phase, published=report['published'], seconds=report['seconds'],
                  recorded=recorded, reported_lost=lost,
                  cpu_percent=100.0 * (cpu1 - cpu0) / (wall1 - wall0),
                  bag_bytes=sum(p.stat().st_size for p in bag.glob('*.mcap')))


def print_result(r: Result) -> None:
    rate = f'{r.phase.rate}' if r.phase.rate else 'max'
    received_rate = r.recorded / r.seconds
    mb_s = received_rate * (r.phase.size_bytes + 120) / 1e6
    lost = f'{r.lost}' + ('' if r.reported_lost < 0 else f' (reported {r.reported_lost})')
    offered = r.published / r.seconds
    print(f'{r.phase.recorder:6} {r.phase.size_bytes:>9} {rate:>7} {offered:>10.0f}'
          f' {r.published:>9} {r.recorded:>9} {lost:>16} {received_rate:>11.0f}'
          f' {mb_s:>7.1f} {r.cpu_percent:>6.0f}', flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--role', choices=['bench', 'publisher', 'naive-recorder'],
                        default='bench')
    parser.add_argument('--duration', type=float, default=30.0, help='s per phase')
    parser.add_argument('--rates', default='10000,20000,0', help='msg/s; 0: flat out')
    parser.add_argument('--naive-rates', default='2000,10000,0', help='msg/s; 0: flat out')
    parser.add_argument('--big-bytes', type=int, default=100_000, help='large message, bytes')
    parser.add_argument('--big-rates', default='2000,0', help='msg/s of large messages')
    parser.add_argument('--big-naive-rates', default='0', help='msg/s of large messages')
    parser.add_argument('--depth', type=int, default=10000, help='QoS depth, messages')
    parser.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', 61)))
    parser.add_argument('--rate', type=int, default=0)
    parser.add_argument('--size-bytes', type=int, default=40)
    parser.add_argument('--output', default='')
    args = parser.parse_args()
    if args.role == 'publisher':
        run_publisher(args)
        return
    if args.role == 'naive-recorder':
        run_naive_recorder(args)
        return
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), PYTHONUNBUFFERED='1')
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    phases = [Phase(recorder, int(r), size) for recorder, rates, size in (
        ('raw', args.rates, 40), ('naive', args.naive_rates, 40),
        ('raw', args.big_rates, args.big_bytes), ('naive', args.big_naive_rates, args.big_bytes))
        for r in rates.split(',') if r.strip()]
    print(f'{os.cpu_count()} cores, {args.duration:.0f} s per phase, reliable QoS, depth '
          f'{args.depth}; sizes are the position payload (a JointState is ~120 B more)')
    print('recorder  payload B  offered  pub msg/s published  recorded             lost'
          '  rec. msg/s    MB/s  CPU %')
    with tempfile.TemporaryDirectory(prefix='bench_recorder_') as tmp:
        for phase in phases:
            print_result(run_phase(phase, args, Path(tmp), env))


if __name__ == '__main__':
    main()
