"""Round trip across real processes: an offline bag (BagWriter, rosbags CDR) played by replay
and recorded again by recorder gives the same messages, with /clock from bag time."""
from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import numpy as np

from crane_sim.bag.reader import BagReader
from crane_sim.bag.typestore import jazzy_typestore
from crane_sim.bag.writer import BagWriter

REPO = Path(__file__).resolve().parents[2]
JOINT_STATE = 'sensor_msgs/msg/JointState'
VECTOR = 'geometry_msgs/msg/Vector3Stamped'
SEC = 1_000_000_000
MS = 1_000_000
STEPS = 200  # 10 ms apart: 2 s of bag time
RATE = 4.0


def offline_bag(path: Path) -> Path:
    """What an offline run writes: joint states and sway every 10 ms from t = 100 s."""
    store = jazzy_typestore()
    time_t = store.types['builtin_interfaces/msg/Time']
    header_t = store.types['std_msgs/msg/Header']
    with BagWriter(path) as bag:
        joints = bag.add_topic('/joint_states', JOINT_STATE)
        sway = bag.add_topic('/load/sway', VECTOR)
        for k in range(STEPS):
            t = 100 * SEC + k * 10 * MS
            header = header_t(stamp=time_t(sec=t // SEC, nanosec=t % SEC), frame_id='world')
            js = store.types[JOINT_STATE](
                header=header, name=['slew', 'winch'], position=np.array([0.01 * k, 2.0]),
                velocity=np.array([0.01, 0.0]), effort=np.zeros(0))
            bag.write(joints, t, bytes(store.serialize_cdr(js, JOINT_STATE)))
            vec = store.types['geometry_msgs/msg/Vector3'](x=0.001 * k, y=-0.001 * k, z=0.0)
            msg = store.types[VECTOR](header=header, vector=vec)
            bag.write(sway, t + 1, bytes(store.serialize_cdr(msg, VECTOR)))
    return path


def decoded(bag: Path) -> dict[str, list[tuple[float, ...]]]:
    """Per topic, the decoded values of every message, in order."""
    out: dict[str, list[tuple[float, ...]]] = {}
    with BagReader(bag) as reader:
        for m in reader.messages(topics=['/joint_states', '/load/sway']):
            msg = reader.deserialize(m.cdr, m.msgtype)
            stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            values = tuple(msg.position) if m.topic == '/joint_states' else (
                msg.vector.x, msg.vector.y, msg.vector.z)
            out.setdefault(m.topic, []).append((*stamp, *values))
    return out


def test_replay_then_record_gives_the_same_messages(
        tmp_path: Path, ros_env: dict[str, str], python: str, processes: list) -> None:
    source = offline_bag(tmp_path / 'offline')
    copy = tmp_path / 'recorded'
    recorder = subprocess.Popen(
        [python, '-m', 'crane_sim.nodes.recorder', '--ros-args',
         '--params-file', str(REPO / 'config' / 'recorder.yaml'), '-p', f'output:={copy}',
         '-p', 'topics:=[/joint_states, /load/sway, /clock]'],
        env=ros_env, cwd=REPO, text=True)
    processes.append(recorder)
    replay = subprocess.Popen(
        [python, '-m', 'crane_sim.nodes.replay', '--ros-args',
         '--params-file', str(REPO / 'config' / 'replay.yaml'), '-p', f'bag:={source}',
         '-p', f'rate:={RATE}', '-p', 'publish_clock:=true', '-p', 'clock_rate_hz:=50.0',
         '-p', 'wait_for_subscribers_s:=60.0'],
        env=ros_env, cwd=REPO, text=True)
    processes.append(replay)
    assert replay.wait(120) == 0
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(60) == 0

    assert decoded(copy) == decoded(source)
    with BagReader(copy) as reader:
        counts = {t.name: t.message_count for t in reader.topics}
        assert counts['/joint_states'] == counts['/load/sway'] == STEPS
        # Played at RATE times the bag's speed: 1.99 s of bag time in about 0.5 s.
        joints = [m.log_time_ns for m in reader.messages(topics=['/joint_states'])]
        assert 0.8 * 1.99 / RATE < (joints[-1] - joints[0]) / SEC < 10.0
        clocks = [reader.deserialize(m.cdr, m.msgtype).clock
                  for m in reader.messages(topics=['/clock'])]
    assert counts['/clock'] >= 5
    clock_ns = [c.sec * SEC + c.nanosec for c in clocks]
    assert clock_ns == sorted(clock_ns)
    assert 100 * SEC <= clock_ns[0] and clock_ns[-1] <= 100 * SEC + STEPS * 10 * MS
