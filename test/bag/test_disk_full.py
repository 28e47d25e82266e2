"""A full disk under the recorder node and under bag recover, on a small tmpfs.

The recorder: one ERROR line (no traceback), an ERROR status on diagnostics, exit status 1, and
the chunks flushed before the disk filled are recovered in order. Recover onto a full disk fails
with one line and leaves nothing behind; the original is untouched. Skipped, with the reason,
where this machine does not allow mounting a tmpfs.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO, small_tmpfs
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from test_rosbag2_conformance import two_topic_bag

from crane_sim.bag.errors import BagWriterError
from crane_sim.bag.recover import recover_bag
from crane_sim.cli import main


def fill(folder: Path, leave_bytes: int) -> None:
    """Fill a file system until about leave_bytes are free."""
    stat = os.statvfs(folder)
    free = stat.f_bavail * stat.f_frsize
    if free > leave_bytes:
        (folder / 'filler').write_bytes(b'\0' * (free - leave_bytes))


def test_recover_onto_a_full_disk_fails_and_leaves_nothing(tmp_path: Path, capsys) -> None:
    bag = two_topic_bag(tmp_path / 'b', 2000, chunk_size_bytes=8192)
    (bag / 'metadata.yaml').unlink()
    original = {p.name: p.read_bytes() for p in bag.iterdir()}
    with small_tmpfs(tmp_path, 256) as disk:
        fill(disk, 16 * 1024)
        target = disk / 'recovered'
        with pytest.raises(BagWriterError, match='No space left on device') as err:
            recover_bag(bag, target)
        assert len(str(err.value).splitlines()) == 1 and 'untouched' in str(err.value)
        assert not target.exists()
        assert main(['bag', 'recover', str(bag), '--output', str(target)]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and 'No space left on device' in lines[0]
        assert sorted(p.name for p in disk.iterdir()) == ['filler']
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == original
    # the bag on the full disk itself: recovering it beside fails the same way, and the
    # damaged original there is not changed either
    with small_tmpfs(tmp_path, 512) as disk:
        copy = disk / 'b'
        copy.mkdir()
        for name, data in original.items():
            (copy / name).write_bytes(data)
        fill(disk, 8 * 1024)
        with pytest.raises(BagWriterError, match='No space left on device'):
            recover_bag(copy)
        assert not (disk / 'b_recovered').exists()
        assert {p.name: p.read_bytes() for p in copy.iterdir()} == original


PUBLISHER = """
import sys, time
import rclpy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('disk_filler')
joints = node.create_publisher(JointState, 'joint_states', QoSProfile(depth=1000))
deadline = time.monotonic() + 60
while joints.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.02)
k = 0
while rclpy.ok() and time.monotonic() < deadline:
    # 8 kB of positions that do not compress: the file grows about 8 kB per message
    joints.publish(JointState(name=['slew'], position=[float(k)] + [
        ((k * 7919 + i * 104729) % 1000003) / 7.0 for i in range(1000)]))
    k += 1
    time.sleep(0.002)
"""

WATCHER = """
import sys, time
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
rclpy.init()
node = rclpy.create_node('diag_watcher')
seen = []
node.create_subscription(DiagnosticArray, 'diagnostics', lambda m: seen.extend(
    s for s in m.status if s.name == 'recorder'), 10)
deadline = time.monotonic() + 60
while node.count_publishers('/diagnostics') == 0 and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
settle = time.monotonic() + 0.5   # let the recorder's side of the match complete too
while time.monotonic() < settle:
    rclpy.spin_once(node, timeout_sec=0.05)
print('READY', flush=True)
deadline = time.monotonic() + 90
while time.monotonic() < deadline and not any(s.level == b'\\x02' for s in seen):
    rclpy.spin_once(node, timeout_sec=0.1)
for s in seen:
    print(f'STATUS {s.level[0]} {s.message}', flush=True)
"""


def test_recorder_on_a_full_disk(tmp_path: Path, ros_env: dict[str, str], processes) -> None:
    with small_tmpfs(tmp_path, 1024) as disk:
        bag = disk / 'rec'
        recorder = subprocess.Popen(
            [sys.executable, '-m', 'crane_sim.nodes.recorder', '--ros-args', '--params-file',
             str(REPO / 'config' / 'recorder.yaml'), '-p', f'output:={bag}',
             '-p', 'topics:=[joint_states]', '-p', 'use_sim_time:=false',
             '-p', 'compression:=none', '-p', 'chunk_size_bytes:=32768',
             '-p', 'flush_period_s:=0.1'],
            env=ros_env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        processes.append(recorder)
        (tmp_path / 'watch.py').write_text(WATCHER)
        watcher = subprocess.Popen([sys.executable, str(tmp_path / 'watch.py')], env=ros_env,
                                   text=True, stdout=subprocess.PIPE)
        processes.append(watcher)
        assert watcher.stdout is not None and 'READY' in watcher.stdout.readline()
        (tmp_path / 'pub.py').write_text(PUBLISHER)
        publisher = subprocess.Popen([sys.executable, str(tmp_path / 'pub.py')], env=ros_env,
                                     text=True, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        processes.append(publisher)
        start = time.monotonic()
        try:
            _, err = recorder.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            pytest.fail('the recorder did not stop on a full disk')
        assert time.monotonic() - start < 90
        publisher.kill()
        assert recorder.returncode == 1, err
        assert 'Traceback' not in err
        errors = [line for line in err.splitlines() if '[ERROR]' in line]
        assert len(errors) == 1 and 'No space left on device' in errors[0], err
        statuses = watcher.communicate(timeout=90)[0].splitlines()
        assert any(line.startswith('STATUS 2 recording stopped') and
                   'No space left on device' in line for line in statuses), statuses
        assert not (bag / 'metadata.yaml').exists()
        # what reached the disk is recovered onto a disk with room, in the order published
        report = recover_bag(bag, tmp_path / 'recovered')
        assert report.message_count > 10
        positions = []
        for path in sorted((tmp_path / 'recovered').glob('*.mcap')):
            with path.open('rb') as stream:
                reader = make_reader(stream, decoder_factories=[DecoderFactory()])
                positions += [m.position[0] for *_, m in reader.iter_decoded_messages()]
        assert positions == [float(k) for k in range(int(positions[0]), int(positions[0]) +
                                                     len(positions))]
        print(f'\nrecorder on a full 1 MiB disk: {report.message_count} messages of 8 kB '
              f'kept, {report.dropped_bytes} damaged bytes dropped at the torn end')
