"""The recorder node across real processes: complete bags on SIGINT and SIGTERM, a recoverable
one after SIGKILL, contents read by rosbags and by mcap independently, latched topics."""
from __future__ import annotations

import shutil
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from crane_sim.bag.errors import BagReaderError
from crane_sim.bag.reader import BagReader
from crane_sim.bag.recover import recover_bag

REPO = Path(__file__).resolve().parents[2]
COUNT = 400
NS = 1_000_000_000
DEADLINE_S = 90.0

PUBLISHER = """
import sys, time
import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

count = int(sys.argv[1])
rclpy.init()
node = rclpy.create_node('test_publisher')
latched = node.create_publisher(String, 'crane/mode', QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL))
latched.publish(String(data='lifting'))
joints = node.create_publisher(JointState, 'joint_states', QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.RELIABLE))
while joints.get_subscription_count() == 0:
    time.sleep(0.02)
print('MATCHED', flush=True)
for k in range(count):
    msg = JointState(name=['slew', 'winch'], position=[float(k), -float(k)],
                     velocity=[0.5, 0.25])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1, k
    msg.header.frame_id = 'world'
    joints.publish(msg)
    if k % 50 == 49:
        time.sleep(0.01)
joints.wait_for_all_acked(Duration(seconds=30))
print('DONE', flush=True)
while rclpy.ok():
    time.sleep(0.1)
"""


def wait_for(condition: Callable[[], bool], what: str, timeout_s: float = DEADLINE_S) -> None:
    """Poll `condition` until it holds; fail naming `what` after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out after {timeout_s} s waiting for {what}')
        time.sleep(0.05)


def wait_for_line(proc: subprocess.Popen[str], word: str, timeout_s: float = DEADLINE_S) -> None:
    """Read the child's stdout until a line holds `word` (the child must print it)."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    for line in proc.stdout:
        if word in line:
            return
        if time.monotonic() > deadline:
            break
    pytest.fail(f'{proc.args!r} did not print {word!r}')


def stop(proc: subprocess.Popen[str], sig: int = signal.SIGINT, timeout_s: float = 30) -> int:
    """Send `sig`, wait for the exit; kill it if it does not exit in time."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f'{proc.args!r} ignored signal {sig}')


def start_recorder(processes: list, python: str, env: dict[str, str], bag: Path,
                   *extra: str) -> subprocess.Popen[str]:
    command = [python, '-m', 'crane_sim.nodes.recorder', '--ros-args',
               '--params-file', str(REPO / 'config' / 'recorder.yaml'),
               '-p', f'output:={bag}', '-p', 'topics:=[joint_states, crane/mode]', *extra]
    proc = subprocess.Popen(command, env=env, cwd=REPO, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    processes.append(proc)
    return proc


def start_publisher(processes: list, python: str, env: dict[str, str], tmp_path: Path
                    ) -> subprocess.Popen[str]:
    script = tmp_path / 'publisher.py'
    script.write_text(PUBLISHER)
    proc = subprocess.Popen([python, str(script), str(COUNT)], env=env, text=True,
                            stdout=subprocess.PIPE)
    processes.append(proc)
    return proc


def joint_positions_rosbags(bag: Path) -> list[float]:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/joint_states']
        return [reader.deserialize(raw, c.msgtype).position[0]
                for c, _, raw in reader.messages(connections=conns)]


def joint_positions_mcap(bag: Path) -> list[float]:
    values = []
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            values += [m.position[0] for _, _, _, m in
                       reader.iter_decoded_messages(topics=['/joint_states'])]
    return values


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_leaves_a_complete_bag(tmp_path: Path, ros_env: dict[str, str], python: str,
                                      processes: list, sig: int) -> None:
    bag = tmp_path / 'bag'
    publisher = start_publisher(processes, python, ros_env, tmp_path)
    recorder = start_recorder(processes, python, ros_env, bag)
    wait_for_line(publisher, 'MATCHED')
    wait_for_line(publisher, 'DONE')
    assert stop(recorder, sig) == 0
    stop(publisher)
    with BagReader(bag) as reader:
        counts = {t.name: t.message_count for t in reader.topics}
        assert counts == {'/joint_states': COUNT, '/crane/mode': 1}
        assert reader.message_count == COUNT + 1
        assert reader.metadata.custom_data['lost_messages'] == '0'
        topics = {t.name: t for t in reader.topics}
        mode = topics['/crane/mode']
        assert mode.offered_qos_profiles[0]['durability'] == 'transient_local'
        assert topics['/joint_states'].type_description_hash.startswith('RIHS01_')
        latched = [m for m in reader.messages() if m.topic == '/crane/mode']
        assert reader.deserialize(latched[0].cdr, latched[0].msgtype).data == 'lifting'
        # On simulation time with no clock yet: stamped messages are logged at their stamps
        # (sec 1, nanosec k), the unstamped String at 0.
        joints = [m for m in reader.messages() if m.topic == '/joint_states']
        assert [m.log_time_ns for m in joints] == [NS + k for k in range(COUNT)]
        assert latched[0].log_time_ns == 0
    expected = [float(k) for k in range(COUNT)]
    assert joint_positions_rosbags(bag) == expected
    assert joint_positions_mcap(bag) == expected


def test_sigkill_leaves_a_recoverable_bag(tmp_path: Path, ros_env: dict[str, str],
                                          python: str, processes: list) -> None:
    bag = tmp_path / 'bag'
    publisher = start_publisher(processes, python, ros_env, tmp_path)
    recorder = start_recorder(processes, python, ros_env, bag, '-p', 'flush_period_s:=0.2')
    wait_for_line(publisher, 'DONE')
    probe = tmp_path / 'probe'

    def all_flushed() -> bool:
        shutil.rmtree(probe, ignore_errors=True)
        shutil.copytree(bag, probe)
        shutil.rmtree(tmp_path / 'probe_recovered', ignore_errors=True)
        return recover_bag(probe).message_count == COUNT + 1

    wait_for(all_flushed, 'the recorder to flush every message')
    recorder.kill()
    recorder.wait()
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagReaderError, match='bag recover'):
        BagReader(bag).open()
    report = recover_bag(bag)
    assert report.rebuilt_files == ('bag_0.mcap',)
    assert report.message_count == COUNT + 1
    assert joint_positions_rosbags(report.path) == [float(k) for k in range(COUNT)]


def test_bad_parameters_give_one_line(tmp_path: Path, ros_env: dict[str, str],
                                      python: str) -> None:
    (tmp_path / 'exists').mkdir()
    result = subprocess.run(
        ['timeout', '-k', '5', '60', python, '-m', 'crane_sim.nodes.recorder', '--ros-args',
         '-p', f'output:={tmp_path / "exists"}', '-p', 'all_topics:=true'],
        env=ros_env, capture_output=True, text=True, check=False)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f'recorder: {tmp_path / "exists"} exists already: not overwriting a bag']


CLIENT = """
import sys, time
import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

rclpy.init()
node = rclpy.create_node('test_client')
joints = node.create_publisher(JointState, 'joint_states', QoSProfile(
    depth=100, reliability=ReliabilityPolicy.RELIABLE))
clients = {name: node.create_client(Trigger, f'/recorder/{name}')
           for name in ('pause', 'resume', 'split')}
for client in clients.values():
    client.wait_for_service(timeout_sec=60.0)
while joints.get_subscription_count() == 0:
    time.sleep(0.02)


def call(name):
    future = clients[name].call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=30.0)
    assert future.result().success, name


def burst(first):
    for k in range(first, first + 10):
        joints.publish(JointState(name=['winch'], position=[float(k)]))
    joints.wait_for_all_acked(Duration(seconds=30))


burst(0)        # paused at start: skipped
call('resume')
burst(10)
call('split')
burst(20)
call('pause')
burst(30)       # skipped
print('DONE', flush=True)
"""


def test_pause_resume_split_services(tmp_path: Path, ros_env: dict[str, str], python: str,
                                     processes: list) -> None:
    bag = tmp_path / 'bag'
    recorder = start_recorder(processes, python, ros_env, bag, '-p', 'start_paused:=true')
    script = tmp_path / 'client.py'
    script.write_text(CLIENT)
    client = subprocess.Popen([python, str(script)], env=ros_env, text=True,
                              stdout=subprocess.PIPE)
    processes.append(client)
    wait_for_line(client, 'DONE')
    assert client.wait(30) == 0
    assert stop(recorder) == 0
    with BagReader(bag) as reader:
        assert [f.name for f in reader.files] == ['bag_0.mcap', 'bag_1.mcap']
        assert [f.message_count for f in reader.metadata.files] == [10, 10]
        assert reader.metadata.custom_data['skipped_while_paused'] == '20'
    assert joint_positions_rosbags(bag) == [float(k) for k in range(10, 30)]


def test_a_recorder_started_before_the_crane_logs_nothing_at_wall_time(
        tmp_path: Path, ros_env: dict[str, str], python: str, processes: list) -> None:
    # Issue 26: started by hand with all_topics on, before any clock, the recorder logged
    # rosout and parameter events (stamped with wall-clock time) at their stamps beside the
    # simulation-time messages: a bag of 57 years. Now they wait for the first clock.
    from crane_sim.timebase import on_wall_clock
    bag = tmp_path / 'bag'
    recorder = subprocess.Popen(
        [python, '-m', 'crane_sim.nodes.recorder', '--ros-args', '--params-file',
         str(REPO / 'config' / 'recorder.yaml'), '-p', f'output:={bag}', '-p',
         'all_topics:=true'], env=ros_env, cwd=REPO, text=True, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT)
    processes.append(recorder)
    wait_for_line(recorder, 'recording /rosout')   # its own lines reach its bag from here on
    crane = subprocess.Popen(
        [python, '-m', 'crane_sim.nodes.dynamics', '--ros-args', '--params-file',
         str(REPO / 'config' / 'paper_cycle.yaml'), '-p', 'real_time_factor:=1.0', '-p',
         'stop_at_s:=2.0', '-p', 'wait_for_subscribers:=1'], env=ros_env, cwd=REPO, text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT)
    processes.append(crane)
    wait_for_line(crane, 'reached stop_at_s')   # the crane's log: paused at t = 2 s
    wait_for_line(recorder, 'recording /clock')
    assert stop(recorder) == 0
    stop(crane)
    info = subprocess.run([python, '-m', 'crane_sim.cli', 'bag', 'info', str(bag)],
                          capture_output=True, text=True, timeout=120)
    assert info.returncode == 0, info.stdout + info.stderr
    assert 'Warning' not in info.stdout and 'warning' not in info.stderr, info.stdout
    with BagReader(bag) as reader:
        meta = reader.metadata
        rosout = [m for m in reader.messages() if m.topic == '/rosout']
        clock = [m.log_time_ns for m in reader.messages() if m.topic == '/clock']
    # The bag spans the simulated time: from the first clock (the crane waits for the
    # recorder's subscription, which an all_topics recorder makes when it discovers the crane's
    # topics: without the wait a real-time crane ran 1.98 s of its 2 s before the recorder
    # subscribed, once in CI) to the last, 2 s. Every wall-
    # clock line the recorder logged before the first clock is in it, at a simulation time.
    assert rosout and not any(on_wall_clock(m.log_time_ns) for m in rosout)
    assert meta.starting_time_ns + meta.duration_ns == max(clock) <= 2 * NS
    assert 1.5 * NS <= meta.duration_ns <= 2 * NS, meta.duration_ns
    with AnyReader([bag]) as reader:
        assert reader.duration - 1 == meta.duration_ns


FEEDBACK = '/crane_trajectory_controller/follow_joint_trajectory/_action/feedback'
STATUS = '/crane_trajectory_controller/follow_joint_trajectory/_action/status'


def test_action_feedback_and_status_recorded_and_read_by_rosbags_and_mcap(
        tmp_path: Path, ros_env: dict[str, str], python: str, processes: list) -> None:
    # Issue 26: asked for the action's topics, the recorder said "no Python message class for
    # 'control_msgs/action/FollowJointTrajectory_FeedbackMessage'" and left them out.
    demo = REPO / 'config' / 'antisway_demo.yaml'
    bag = tmp_path / 'bag'

    def start(*argv: str) -> subprocess.Popen[str]:
        proc = subprocess.Popen([python, *argv], env=ros_env, cwd=REPO, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        processes.append(proc)
        return proc
    recorder = start('-m', 'crane_sim.nodes.recorder', '--ros-args', '--params-file',
                     str(REPO / 'config' / 'recorder.yaml'), '-p', f'output:={bag}', '-p',
                     f'topics:=[joint_states, clock, {FEEDBACK}, {STATUS}]', '-p',
                     "include_regex:=''")
    crane = start('-m', 'crane_sim.nodes.dynamics', '--ros-args', '--params-file', str(demo),
                  '-p', 'lockstep:=true', '-p', 'real_time_factor:=2.0')
    controller = start('-m', 'crane_sim.nodes.trajectory_controller', '--ros-args',
                       '--params-file', str(demo), '--params-file',
                       str(REPO / 'config' / 'trajectory_controller.yaml'))
    wait_for_line(recorder, f'recording {FEEDBACK} '
                  '[control_msgs/action/FollowJointTrajectory_FeedbackMessage]')
    sent = subprocess.run([python, '-m', 'crane_sim.cli', 'trajectory', 'send',
                           str(REPO / 'config' / 'trajectories' / 'four_joints.yaml')],
                          env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=180)
    assert sent.returncode == 0, sent.stdout + sent.stderr
    assert stop(recorder) == 0
    stop(controller)
    stop(crane)
    with BagReader(bag) as reader:
        types = {t.name: t.msgtype for t in reader.topics}
        hashes = {t.name: t.type_description_hash for t in reader.topics}
    assert types[FEEDBACK] == 'control_msgs/action/FollowJointTrajectory_FeedbackMessage'
    assert types[STATUS] == 'action_msgs/msg/GoalStatusArray'
    # The publisher's type hashes, which the schemas in the bag reproduce (rosbags checks).
    assert hashes[FEEDBACK].startswith('RIHS01_') and hashes[STATUS].startswith('RIHS01_')
    # rosbags decodes them from the bag's own schemas (no type store given) ...
    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        feedback = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                    reader.messages(connections=[conns[FEEDBACK]])]
        statuses = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                    reader.messages(connections=[conns[STATUS]])]
    assert len(feedback) > 50   # about one per step of the 6 s trajectory
    assert list(feedback[-1].feedback.joint_names) == [
        'slew', 'luff_cylinder', 'telescope', 'winch']
    goal = bytes(feedback[0].goal_id.uuid)
    assert all(bytes(f.goal_id.uuid) == goal for f in feedback)
    # ... and the goal's last status is SUCCEEDED (4).
    assert [s.status for s in statuses[-1].status_list
            if bytes(s.goal_info.goal_id.uuid) == goal] == [4]
    # mcap's reader finds every message with its schema; rclpy decodes their bytes as the
    # same messages. (mcap's ROS 2 decoder, mcap_ros2, refuses any action type: its message
    # names must match ^[A-Z][A-Za-z0-9]*$, and rosidl's FollowJointTrajectory_FeedbackMessage
    # has an underscore.)
    from control_msgs.action import FollowJointTrajectory
    from rclpy.serialization import deserialize_message
    raw = []
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as stream:
            for schema, _channel, message in make_reader(stream).iter_messages(
                    topics=[FEEDBACK]):
                assert schema.name == types[FEEDBACK] and schema.encoding == 'ros2msg'
                assert b'MSG: control_msgs/action/FollowJointTrajectory_Feedback' in schema.data
                raw.append(deserialize_message(
                    message.data, FollowJointTrajectory.Impl.FeedbackMessage))
    assert [list(m.feedback.actual.positions) for m in raw] == [
        list(f.feedback.actual.positions) for f in feedback]
