"""BagWriter: rosbag2 layout, metadata.yaml, splitting, compression, never overwriting."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from crane_sim.bag.errors import BagWriterError
from crane_sim.bag.metadata import default_qos_profile
from crane_sim.bag.typestore import jazzy_typestore, msgdef_and_hash
from crane_sim.bag.writer import BagWriter
from crane_sim.errors import BagError

JOINT_STATE = 'sensor_msgs/msg/JointState'
SEC = 1_000_000_000


def joint_state_cdr(k: int) -> bytes:
    """A JointState of the crane's joints, stamped k ms after t = 1 s, serialized by rosbags."""
    store = jazzy_typestore()
    t = store.types['builtin_interfaces/msg/Time']
    header = store.types['std_msgs/msg/Header'](
        stamp=t(sec=1 + k // 1000, nanosec=(k % 1000) * 1_000_000), frame_id='world')
    msg = store.types[JOINT_STATE](
        header=header, name=['slew', 'luff_cylinder', 'boom_angle', 'telescope', 'winch'],
        position=np.arange(5, dtype=np.float64) + k, velocity=np.full(5, 0.5),
        effort=np.zeros(0))
    return bytes(store.serialize_cdr(msg, JOINT_STATE))


def write_bag(path: Path, count: int, **options: object) -> Path:
    with BagWriter(path, **options) as bag:  # type: ignore[arg-type]
        joints = bag.add_topic('/joint_states', JOINT_STATE,
                               offered_qos_profiles=[default_qos_profile()])
        for k in range(count):
            bag.write(joints, SEC + k * 1_000_000, joint_state_cdr(k))
    return path


def load_metadata(path: Path) -> dict:
    return yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def test_typestore_helper_gives_definition_and_hash() -> None:
    msgdef, rihs01 = msgdef_and_hash(JOINT_STATE)
    assert msgdef.startswith('std_msgs/Header header\n')
    assert 'MSG: builtin_interfaces/Time' in msgdef
    assert rihs01 == 'RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e'
    with pytest.raises(BagError, match='unknown message type'):
        msgdef_and_hash('no_such_msgs/msg/Thing')


def test_metadata_matches_rosbag2_jazzy(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / 'run', 50)
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    info = load_metadata(bag)
    assert list(info) == [
        'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
        'topics_with_message_count', 'compression_format', 'compression_mode',
        'relative_file_paths', 'files', 'custom_data', 'ros_distro']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['message_count'] == 50
    assert info['starting_time'] == {'nanoseconds_since_epoch': SEC}
    assert info['duration'] == {'nanoseconds': 49_000_000}
    (topic,) = info['topics_with_message_count']
    assert topic['message_count'] == 50
    meta = topic['topic_metadata']
    assert meta['name'] == '/joint_states'
    assert meta['type'] == JOINT_STATE
    assert meta['serialization_format'] == 'cdr'
    assert meta['type_description_hash'] == msgdef_and_hash(JOINT_STATE)[1]
    assert meta['offered_qos_profiles'] == [default_qos_profile()]
    assert info['relative_file_paths'] == ['run_0.mcap']
    assert info['files'][0]['message_count'] == 50


def test_mcap_channels_and_schemas_as_rosbag2_writes_them(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / 'run', 10)
    with (bag / 'run_0.mcap').open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary is not None
        (schema,) = summary.schemas.values()
        assert (schema.name, schema.encoding) == (JOINT_STATE, 'ros2msg')
        (channel,) = summary.channels.values()
        assert channel.message_encoding == 'cdr'
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        assert yaml.safe_load(channel.metadata['offered_qos_profiles']) == [
            default_qos_profile()]
        positions = [m.position[0] for _, _, _, m in reader.iter_decoded_messages()]
    assert positions == [float(k) for k in range(10)]


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_compression_options(tmp_path: Path, compression: str) -> None:
    bag = write_bag(tmp_path / compression, 2000, compression=compression,
                    chunk_size_bytes=32 * 1024)
    with (bag / f'{compression}_0.mcap').open('rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    expected = '' if compression == 'none' else compression
    assert {c.compression for c in summary.chunk_indexes} == {expected}
    with AnyReader([bag]) as reader:
        assert reader.message_count == 2000


def test_split_by_size(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / 'big', 6000, compression='none', chunk_size_bytes=16 * 1024,
                    max_bag_size_bytes=100_000)
    info = load_metadata(bag)
    files = info['files']
    assert len(files) >= 5
    assert sum(f['message_count'] for f in files) == info['message_count'] == 6000
    for f in files[:-1]:
        assert (bag / f['path']).stat().st_size < 100_000 + 32 * 1024
    with AnyReader([bag]) as reader:
        stamps = [t for _, t, _ in reader.messages()]
    assert stamps == sorted(stamps) and len(stamps) == 6000


def test_split_by_duration(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / 'long', 1000, max_bag_duration_ns=250_000_000)
    files = load_metadata(bag)['files']
    assert [f['message_count'] for f in files] == [250, 250, 250, 250]
    assert [f['starting_time']['nanoseconds_since_epoch'] for f in files] == [
        SEC + k * 250_000_000 for k in range(4)]
    assert all(f['duration']['nanoseconds'] == 249_000_000 for f in files)


def test_split_on_request_and_custom_data(tmp_path: Path) -> None:
    with BagWriter(tmp_path / 'b', custom_data={'run': 'paper'}) as bag:
        joints = bag.add_topic('/joint_states', JOINT_STATE)
        bag.write(joints, SEC, joint_state_cdr(0))
        bag.split()
        bag.split()  # nothing written since: no empty file
        bag.write(joints, 2 * SEC, joint_state_cdr(1))
        bag.set_custom_data('lost', '0')
    info = load_metadata(tmp_path / 'b')
    assert info['relative_file_paths'] == ['b_0.mcap', 'b_1.mcap']
    assert info['custom_data'] == {'run': 'paper', 'lost': '0'}


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / 'run', 1)
    with pytest.raises(BagWriterError, match='exists already'):
        BagWriter(bag)
    later = BagWriter(tmp_path / 'later')
    (tmp_path / 'later').mkdir()
    with pytest.raises(BagWriterError, match='exists already'):
        later.open()


def test_close_twice_and_misuse(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / 'b')
    with pytest.raises(BagWriterError, match='not open'):
        bag.add_topic('/x', JOINT_STATE)
    bag.open()
    joints = bag.add_topic('/x', JOINT_STATE)
    with pytest.raises(BagWriterError, match='already'):
        bag.add_topic('/x', JOINT_STATE)
    with pytest.raises(BagWriterError, match='unknown topic id'):
        bag.write(joints + 1, SEC, b'')
    with pytest.raises(BagWriterError, match='pass msgdef'):
        bag.add_topic('/y', 'no_such_msgs/msg/Thing')
    bag.close()
    bag.close()
    with pytest.raises(BagWriterError, match='not open'):
        bag.write(joints, SEC, b'')
    with pytest.raises(BagWriterError, match='compression'):
        BagWriter(tmp_path / 'c', compression='bz2')
    with pytest.raises(BagWriterError, match='max_bag_size_bytes'):
        BagWriter(tmp_path / 'c', max_bag_size_bytes=-1)


def test_explicit_definition_for_an_unknown_type(tmp_path: Path) -> None:
    with BagWriter(tmp_path / 'b') as bag:
        topic = bag.add_topic('/custom', 'my_msgs/msg/Level', msgdef='float64 level\n')
        bag.write(topic, SEC, b'\x00\x01\x00\x00' + np.float64(2.5).tobytes())
    (topic_info,) = load_metadata(tmp_path / 'b')['topics_with_message_count']
    assert topic_info['topic_metadata']['type_description_hash'] == ''
    with AnyReader([tmp_path / 'b']) as reader:
        ((conn, _, raw),) = list(reader.messages())
        assert reader.deserialize(raw, conn.msgtype).level == 2.5
