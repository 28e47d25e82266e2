"""Every bag crane_sim writes carries, in each .mcap file, the `rosbag2` record rosbag2's MCAP
plugin (Jazzy) decodes: the metadata mapping at the root, version 9, no anchors, equal to
metadata.yaml. Offline, recorded, split, lz4 and uncompressed, recovered and repaired bags."""
from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import CONFIG, REPO
from rosbag2_conformance import NotConformant, check_bag, read_file, strict_decode
from rosbags.highlevel import AnyReader
from test_bag_writer import JOINT_STATE, SEC, joint_state_cdr

from crane_sim.bag.info import bag_info
from crane_sim.bag.metadata import dump_metadata, read_metadata
from crane_sim.bag.recover import recover_bag
from crane_sim.bag.repair import expected_records
from crane_sim.bag.scan import scan_mcap, write_mcap
from crane_sim.bag.writer import DEFAULT_CHUNK_SIZE_BYTES, BagWriter
from crane_sim.cli import main

MS = 1_000_000


def two_topic_bag(path: Path, count: int = 300, **options: object) -> Path:
    """Joint states every ms and a String every 10 ms, with shared QoS objects (anchors bait)."""
    from crane_sim.bag.metadata import default_qos_profile
    from crane_sim.bag.typestore import jazzy_typestore
    store = jazzy_typestore()
    qos = [default_qos_profile()]
    with BagWriter(path, **options) as bag:  # type: ignore[arg-type]
        joints = bag.add_topic('/joint_states', JOINT_STATE, offered_qos_profiles=qos)
        mode = bag.add_topic('/crane/mode', 'std_msgs/msg/String', offered_qos_profiles=qos)
        for k in range(count):
            bag.write(joints, SEC + k * MS, joint_state_cdr(k))
            if k % 10 == 0:
                text = store.types['std_msgs/msg/String'](data=f'mode {k}')
                bag.write(mode, SEC + k * MS,
                          bytes(store.serialize_cdr(text, 'std_msgs/msg/String')))
    return path


def conforms(bag: Path) -> int:
    """check_bag, and crane_sim's own bag info finds nothing to report."""
    files = check_bag(bag)
    assert bag_info(bag).problems == ()
    return files


def messages(bag: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, raw bytes) in order, read by rosbags (independent of crane_sim)."""
    with AnyReader([bag]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def test_strict_decoder_refuses_the_old_wrapped_form(tmp_path: Path) -> None:
    """The check itself can fail: the metadata.yaml form and an aliased record are refused."""
    bag = two_topic_bag(tmp_path / 'b', 50)
    meta = read_metadata(bag)
    with pytest.raises(NotConformant, match='record root lacks'):
        strict_decode(dump_metadata(meta))
    root = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    plain = yaml.safe_dump(root, sort_keys=False)
    shared = root['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles']
    root['topics_with_message_count'][1]['topic_metadata']['offered_qos_profiles'] = shared
    with pytest.raises(NotConformant, match='anchor'):
        strict_decode(yaml.safe_dump(root, sort_keys=False))
    assert strict_decode(plain)['version'] == 9


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_written_and_split_bags_conform(tmp_path: Path, compression: str) -> None:
    bag = two_topic_bag(tmp_path / 'b', 400, compression=compression,
                        max_bag_duration_ns=100 * MS)
    assert conforms(bag) == 4
    whole = two_topic_bag(tmp_path / 'w', 100, compression=compression)
    assert conforms(whole) == 1
    (name,) = [p.name for p in whole.glob('*.mcap')]
    assert read_file(whole / name)['record']['compression_format'] == ''
    assert 'rosbag2_bagfile_information' not in read_file(whole / name)['record']


def test_size_split_bag_conforms(tmp_path: Path) -> None:
    bag = two_topic_bag(tmp_path / 'b', 2000, max_bag_size_bytes=20_000, chunk_size_bytes=4096)
    assert conforms(bag) >= 3


def test_offline_bag_conforms(tmp_path: Path) -> None:
    files = [CONFIG / 'paper_cycle.yaml', CONFIG / 'loads' / 'paper_body_3.yaml']
    assert main(['simulate', *map(str, files), '--output', str(tmp_path), '--duration',
                 '1.0']) == 0
    assert conforms(tmp_path / 'bag') == 1
    record = read_file(next((tmp_path / 'bag').glob('*.mcap')))['record']
    assert 'crane_sim.parameters' in record['custom_data']


def test_recovered_bag_conforms(tmp_path: Path) -> None:
    writer = BagWriter(tmp_path / 'killed', chunk_size_bytes=1 << 30, compression='lz4')
    writer.open()
    joints = writer.add_topic('/joint_states', JOINT_STATE)
    for k in range(500):
        writer.write(joints, SEC + k * MS, joint_state_cdr(k))
        if k % 100 == 99:
            writer.flush()
    report = recover_bag(tmp_path / 'killed')
    assert report.message_count == 500 and report.path == tmp_path / 'killed_recovered'
    assert conforms(report.path) == 1
    split = two_topic_bag(tmp_path / 's', 400, max_bag_duration_ns=100 * MS)
    (split / 'metadata.yaml').unlink()
    last = split / 's_3.mcap'
    last.write_bytes(last.read_bytes()[:-200])
    assert conforms(recover_bag(split).path) == 4


def make_old_style(bag: Path) -> None:
    """Rewrite each file's rosbag2 record in the form crane_sim wrote before the fix: the
    metadata.yaml mapping (`rosbag2_bagfile_information:` at the root), with YAML anchors."""
    meta = read_metadata(bag)
    scans = [scan_mcap(bag / f.path) for f in meta.files]
    for scan, text in zip(scans, expected_records(meta, scans), strict=True):
        root = yaml.safe_load(text)
        topics = root['topics_with_message_count']
        for t in topics[1:]:   # shared objects: PyYAML's safe_dump writes &id001 / *id001
            t['topic_metadata']['offered_qos_profiles'] = \
                topics[0]['topic_metadata']['offered_qos_profiles']
        old = yaml.safe_dump({'rosbag2_bagfile_information': root}, sort_keys=False)
        assert '&id' in old
        tmp = scan.path.with_name('old.tmp')
        write_mcap(tmp, scan, old, chunk_size_bytes=DEFAULT_CHUNK_SIZE_BYTES)
        tmp.replace(scan.path)


def test_repair_rewrites_old_records_in_place_keeping_every_message(tmp_path: Path,
                                                                     capsys) -> None:
    bag = two_topic_bag(tmp_path / 'old', 600, max_bag_duration_ns=200 * MS)
    make_old_style(bag)
    with pytest.raises(NotConformant):
        check_bag(bag)
    assert main(['bag', 'info', str(bag)]) == 1
    out = capsys.readouterr().out
    flagged = [line for line in out.splitlines()
               if 'rosbag2 record' in line and 'run: crane-sim bag repair' in line]
    assert len(flagged) == 3
    before = messages(bag)
    inodes = {p.name: p.stat().st_ino for p in bag.glob('*.mcap')}
    metadata_text = (bag / 'metadata.yaml').read_text()
    assert main(['bag', 'repair', str(bag)]) == 0
    assert 'rewrote the rosbag2 record of old_0.mcap, old_1.mcap, old_2.mcap' in \
        capsys.readouterr().out
    assert conforms(bag) == 3
    assert messages(bag) == before and len(before) == 660
    # atomic: each file was replaced by a new one (new inode), no temporary file is left
    assert all(p.stat().st_ino != inodes[p.name] for p in bag.glob('*.mcap'))
    assert sorted(p.name for p in bag.iterdir()) == [
        'metadata.yaml', 'old_0.mcap', 'old_1.mcap', 'old_2.mcap']
    assert (bag / 'metadata.yaml').read_text() == metadata_text
    # a conformant bag is left alone
    inodes = {p.name: p.stat().st_ino for p in bag.glob('*.mcap')}
    assert main(['bag', 'repair', str(bag)]) == 0
    assert 'of no file' in capsys.readouterr().out
    assert {p.name: p.stat().st_ino for p in bag.glob('*.mcap')} == inodes


def test_repair_refuses_what_it_cannot_repair(tmp_path: Path, capsys) -> None:
    bag = two_topic_bag(tmp_path / 'b', 100)
    data = (bag / 'b_0.mcap').read_bytes()
    (bag / 'b_0.mcap').write_bytes(data[:len(data) // 2])
    assert main(['bag', 'repair', str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'bag recover' in err[0]
    assert (bag / 'b_0.mcap').read_bytes() == data[:len(data) // 2]
    assert main(['bag', 'repair', str(tmp_path / 'none')]) == 2
    (tmp_path / 'foreign').mkdir()
    (tmp_path / 'foreign' / 'x.mcap').write_bytes(b'not a bag')
    assert main(['bag', 'repair', str(tmp_path / 'foreign')]) == 2
    assert all(len(e.splitlines()) == 1 for e in capsys.readouterr().err.split('crane-sim:')
               if e.strip())


PUBLISHER = """
import sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('conformance_publisher')
latched = node.create_publisher(String, 'crane/mode', QoSProfile(
    depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
latched.publish(String(data='lifting'))
joints = node.create_publisher(JointState, 'joint_states', QoSProfile(depth=1000))
deadline = time.monotonic() + 60
while joints.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.02)
for k in range(300):
    joints.publish(JointState(name=['slew'], position=[float(k)]))
    time.sleep(0.004)
print('DONE', flush=True)
time.sleep(1.0)
"""


def test_recorded_bag_conforms(tmp_path: Path, ros_env: dict[str, str], processes) -> None:
    """The recorder node (wall-clock log times), lz4, split by duration: every file conforms."""
    bag = tmp_path / 'rec'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'crane_sim.nodes.recorder', '--ros-args', '--params-file',
         str(REPO / 'config' / 'recorder.yaml'), '-p', f'output:={bag}',
         '-p', 'topics:=[joint_states, crane/mode]', '-p', 'compression:=lz4',
         '-p', 'max_bag_duration_s:=0.4', '-p', 'use_sim_time:=false'], env=ros_env, text=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    processes.append(recorder)
    script = tmp_path / 'pub.py'
    script.write_text(PUBLISHER)
    publisher = subprocess.run([sys.executable, str(script)], env=ros_env, text=True,
                               capture_output=True, timeout=120, check=False)
    assert 'DONE' in publisher.stdout
    deadline = time.monotonic() + 30
    while sum(1 for _ in bag.glob('*.mcap')) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    recorder.send_signal(2)
    assert recorder.wait(60) == 0
    assert conforms(bag) >= 2
    meta = read_metadata(bag)
    assert meta.message_count == 301 and meta.custom_data['lost_messages'] == '0'
    shutil.rmtree(bag)

