"""BagReader, bag_info and recover_bag: contents, time order, one-line errors, recovery."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from crane_sim.bag.errors import BagReaderError, BagWriterError
from crane_sim.bag.info import bag_info, format_bag_info
from crane_sim.bag.reader import BagReader
from crane_sim.bag.recover import recover_bag
from crane_sim.bag.typestore import jazzy_typestore
from crane_sim.bag.writer import BagWriter
from crane_sim.errors import BagError

JOINT_STATE = 'sensor_msgs/msg/JointState'
VECTOR = 'geometry_msgs/msg/Vector3Stamped'
SEC = 1_000_000_000
MS = 1_000_000


def cdr_of(msgtype: str, k: int) -> bytes:
    """A message of `msgtype` whose content encodes k, serialized by rosbags."""
    store = jazzy_typestore()
    stamp = store.types['builtin_interfaces/msg/Time'](sec=1, nanosec=k)
    header = store.types['std_msgs/msg/Header'](stamp=stamp, frame_id='world')
    if msgtype == JOINT_STATE:
        msg = store.types[JOINT_STATE](header=header, name=['winch'],
                                       position=np.array([float(k)]),
                                       velocity=np.zeros(1), effort=np.zeros(0))
    else:
        vector = store.types['geometry_msgs/msg/Vector3'](x=float(k), y=0.0, z=-1.0)
        msg = store.types[VECTOR](header=header, vector=vector)
    return bytes(store.serialize_cdr(msg, msgtype))


def two_topic_bag(path: Path, count: int = 200, **options: object) -> Path:
    """Joint states every 1 ms and sway every 2 ms (interleaved), starting at t = 1 s."""
    with BagWriter(path, **options) as bag:  # type: ignore[arg-type]
        joints = bag.add_topic('/joint_states', JOINT_STATE)
        sway = bag.add_topic('/load/sway', VECTOR)
        for k in range(count):
            bag.write(joints, SEC + k * MS, cdr_of(JOINT_STATE, k))
            if k % 2 == 0:
                bag.write(sway, SEC + k * MS + 1, cdr_of(VECTOR, k))
    return path


def assert_one_line(err: pytest.ExceptionInfo[BagError]) -> None:
    assert '\n' not in str(err.value) and str(err.value)


def test_contents_in_time_order_across_files(tmp_path: Path) -> None:
    bag = two_topic_bag(tmp_path / 'b', max_bag_duration_ns=50 * MS)
    with BagReader(bag) as reader:
        assert len(reader.files) == 4
        assert reader.message_count == 300
        assert {t.name: t.message_count for t in reader.topics} == {
            '/joint_states': 200, '/load/sway': 100}
        assert reader.start_time_ns == SEC
        assert reader.end_time_ns == SEC + 199 * MS
        messages = list(reader.messages())
        stamps = [m.log_time_ns for m in messages]
        assert stamps == sorted(stamps) and len(stamps) == 300
        joints = [reader.deserialize(m.cdr, m.msgtype).position[0]
                  for m in messages if m.topic == '/joint_states']
        assert joints == [float(k) for k in range(200)]
        only_sway = list(reader.messages(topics=['/load/sway'], start_ns=SEC + 100 * MS))
        assert [reader.deserialize(m.cdr, VECTOR).vector.x for m in only_sway] == [
            float(k) for k in range(100, 200, 2)]
    with AnyReader([bag]) as other:
        assert other.message_count == 300


def test_single_mcap_file_and_info(tmp_path: Path) -> None:
    bag = two_topic_bag(tmp_path / 'b')
    with BagReader(bag / 'b_0.mcap') as reader:
        assert reader.message_count == 300
        assert reader.topics[0].type_description_hash.startswith('RIHS01_')
    info = bag_info(bag)
    assert info.message_count == 300 and info.files == ('b_0.mcap',)
    text = format_bag_info(info)
    assert 'Storage id:        mcap' in text
    assert 'Duration:          0.199000000s' in text
    assert ('Topic: /load/sway | Type: geometry_msgs/msg/Vector3Stamped | Count: 100 | '
            'Serialization Format: cdr') in text


def test_missing_bag(tmp_path: Path) -> None:
    with pytest.raises(BagReaderError, match='does not exist') as err:
        BagReader(tmp_path / 'nothing').open()
    assert_one_line(err)
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagReaderError, match='no metadata.yaml') as err:
        BagReader(tmp_path / 'empty').open()
    assert_one_line(err)


def test_missing_file_of_a_bag(tmp_path: Path) -> None:
    bag = two_topic_bag(tmp_path / 'b')
    (bag / 'b_0.mcap').unlink()
    with pytest.raises(BagReaderError, match='does not exist') as err:
        BagReader(bag).open()
    assert_one_line(err)


def test_truncated_bag(tmp_path: Path) -> None:
    bag = two_topic_bag(tmp_path / 'b', count=5000)
    data = (bag / 'b_0.mcap').read_bytes()
    (bag / 'b_0.mcap').write_bytes(data[: len(data) // 2])
    with pytest.raises(BagReaderError, match='truncated.*bag recover') as err:
        BagReader(bag).open()
    assert_one_line(err)


@pytest.mark.parametrize('where', ['magic', 'chunk', 'footer', 'metadata'])
def test_corrupted_bag(tmp_path: Path, where: str) -> None:
    bag = two_topic_bag(tmp_path / 'b', count=5000, chunk_size_bytes=64 * 1024)
    path = bag / 'b_0.mcap'
    data = bytearray(path.read_bytes())
    if where == 'magic':
        data[1:5] = b'XXXX'
    elif where == 'chunk':
        data[200:1200] = bytes(1000)
    elif where == 'footer':
        data[-30:-8] = b'\xff' * 22
    else:
        (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2\n')
    path.write_bytes(bytes(data))
    with pytest.raises(BagReaderError) as err, BagReader(bag) as reader:
        for message in reader.messages():
            reader.deserialize(message.cdr, message.msgtype)
    assert_one_line(err)
    assert any(word in str(err.value) for word in ('corrupted', 'not an MCAP', 'YAML'))


def test_unknown_type(tmp_path: Path) -> None:
    with BagWriter(tmp_path / 'b') as bag:
        topic = bag.add_topic('/mystery', 'mystery_msgs/msg/Thing', msgdef='')
        bag.write(topic, SEC, b'\x00\x01\x00\x00\x01\x02\x03\x04')
    with BagReader(tmp_path / 'b') as reader:
        assert reader.topics[0].msgtype == 'mystery_msgs/msg/Thing'
        (message,) = reader.messages()
        with pytest.raises(BagReaderError, match='unknown message type') as err:
            reader.deserialize(message.cdr, message.msgtype)
    assert_one_line(err)


def test_recover_after_kill(tmp_path: Path) -> None:
    """A writer that was never closed: flushed chunks are recovered, the open chunk is lost."""
    writer = BagWriter(tmp_path / 'killed', chunk_size_bytes=1 << 30)
    writer.open()
    joints = writer.add_topic('/joint_states', JOINT_STATE)
    for k in range(1000):
        writer.write(joints, SEC + k * MS, cdr_of(JOINT_STATE, k))
        if k in (299, 599):
            writer.flush()
    snapshot = tmp_path / 'snapshot'
    shutil.copytree(tmp_path / 'killed', snapshot)
    with pytest.raises(BagReaderError, match='no metadata.yaml'):
        BagReader(snapshot).open()
    original = {p.name: p.read_bytes() for p in snapshot.iterdir()}
    report = recover_bag(snapshot)
    assert report.rebuilt_files == ('killed_0.mcap',)
    assert report.message_count == 600 and not report.already_complete
    assert report.path == tmp_path / 'snapshot_recovered'
    assert {p.name: p.read_bytes() for p in snapshot.iterdir()} == original
    with BagReader(report.path) as reader:
        assert reader.message_count == 600
        values = [reader.deserialize(m.cdr, m.msgtype).position[0] for m in reader.messages()]
    assert values == [float(k) for k in range(600)]
    assert recover_bag(report.path).already_complete
    with AnyReader([report.path]) as other:
        assert other.message_count == 600
    with pytest.raises(BagWriterError, match='exists already: not overwriting'):
        recover_bag(snapshot)


def test_recover_split_bag_with_a_torn_last_file(tmp_path: Path) -> None:
    bag = two_topic_bag(tmp_path / 'b', count=400, max_bag_duration_ns=100 * MS)
    (bag / 'metadata.yaml').unlink()
    last = bag / 'b_3.mcap'
    last.write_bytes(last.read_bytes()[:-100])
    report = recover_bag(bag, tmp_path / 'out')
    assert report.rebuilt_files == ('b_3.mcap',)
    with BagReader(tmp_path / 'out') as reader:
        assert [f.name for f in reader.files] == [f'b_{i}.mcap' for i in range(4)]
        assert reader.message_count == 600
    with pytest.raises(BagReaderError, match='does not exist'):
        recover_bag(tmp_path / 'nothing')
