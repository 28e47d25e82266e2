"""`crane-sim run --composed` (crane_sim.nodes.composed): crane, commander and recorder in one
process, the recorder taking the crane's messages as they are published."""
from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from ros_helpers import Observer, short_cycle
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from crane_sim.bag.reader import BagReader
from crane_sim.commanders import RUN_COMMANDS_AHEAD
from crane_sim.contract import STATE_TOPICS
from crane_sim.launcher import run_graph
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate
from crane_sim.nodes.composed import parse
from crane_sim.runs.trajectory import trajectory_from_bag
from crane_sim.timebase import stamp_ns

CRANE = [f'/{t.name}' for t in STATE_TOPICS] + ['/tf']
"""The crane's topics serialized by its templates: the same message is the same bytes on
the wire, whichever process recorded it."""


def _messages(bag: Path) -> dict[str, list[tuple[int, int, bytes]]]:
    """Per topic: (stamp, log time, CDR bytes) of every message, in stamp order."""
    found: dict[str, list[tuple[int, int, bytes]]] = {}
    with BagReader(bag) as reader:
        for msg in reader.messages():
            decoded = reader.deserialize(msg.cdr, msg.msgtype)
            if hasattr(decoded, 'clock'):
                stamp = stamp_ns(decoded.clock)
            elif hasattr(decoded, 'header'):
                stamp = stamp_ns(decoded.header.stamp)
            elif hasattr(decoded, 'transforms'):
                stamp = stamp_ns(decoded.transforms[0].header.stamp)
            elif hasattr(decoded, 'markers'):
                stamp = stamp_ns(decoded.markers[0].header.stamp)
            else:
                stamp = 0
            found.setdefault(msg.topic, []).append((stamp, msg.log_time_ns, bytes(msg.cdr)))
    return {topic: sorted(items) for topic, items in found.items()}


def test_composed_bag_is_the_separate_processes_bag(in_domain, tmp_path):
    files = short_cycle(tmp_path)
    separate = run_graph(files, tmp_path / 'separate', log=print)
    lines: list[str] = []
    observer = Observer(in_domain, 'listener')
    observer.subscribe('joint_states', JointState)
    listened = tmp_path / 'listened.yaml'
    listened.write_text('/**/crane_dynamics:\n  ros__parameters:\n    wait_for_subscribers: 1\n')
    stop = threading.Event()

    def listen() -> None:   # another ROS tool, in another process than the crane
        while not stop.is_set():
            observer.executor.spin_once(timeout_sec=0.05)
    listener = threading.Thread(target=listen)
    listener.start()
    try:
        # The crane waits for the listener (its one subscription of joint_states: the
        # recorder takes them directly), which would otherwise race the 2 s run's discovery.
        composed = run_graph([*files, listened], tmp_path / 'composed', log=lines.append,
                             composed=True, real_time_factor=2.0)
    finally:
        stop.set()
        listener.join(30.0)
    heard = [msg for _, msg in observer.messages['joint_states']]
    observer.close()
    assert composed.steps == separate.steps == 200, lines
    assert any('every message of the crane recorded' in line for line in lines), lines
    assert (tmp_path / 'composed' / 'logs' / 'composed.log').exists()
    assert not (tmp_path / 'composed' / 'logs' / 'recorder.log').exists()   # one process

    one, other = _messages(separate.bag), _messages(composed.bag)
    assert set(one) == set(other)
    crane = [topic for topic in CRANE if topic in one]   # /tf: where tf2_msgs is
    assert len(crane) >= len(STATE_TOPICS)
    for topic in crane:
        # Byte for byte (padded as on the wire), stamp for stamp: the same messages; taken
        # as published, each is logged at its simulation time.
        assert [(s, cdr) for s, _, cdr in one[topic]] == [
            (s, cdr) for s, _, cdr in other[topic]], topic
        assert all(stamp == log for stamp, log, _ in other[topic]), topic
    end_ns = composed.steps * 20_000_000   # the last step's end: 4 s (rate_hz 50)
    for topic in ('/clock', '/crane/command'):
        # What the run defines: the clock of every step and the command for every step that
        # ran (stamped at the step's end), the same in both bags; the repeats differ (a
        # lockstep crane waiting for its first command repeats its clock, control_profiles
        # its command). control_profiles sends its commands RUN_COMMANDS_AHEAD periods ahead:
        # which of those past the end of the run the recorder gets before the stop is a race,
        # so they are only bounded, not compared.
        ran = [{(s, cdr) for s, _, cdr in bag[topic] if s <= end_ns} for bag in (one, other)]
        assert ran[0] == ran[1], topic
        # The clock at t = 0, 0.02, ..., 4 s; a command for the end of each of the 200 steps.
        assert len({s for s, _ in ran[1]}) == (201 if topic == '/clock' else 200), topic
        # Beyond the end: no clock; the commands answering the last clocks, at most
        # RUN_COMMANDS_AHEAD + 1 steps past the end (the answer to the clock of 4 s).
        ahead = RUN_COMMANDS_AHEAD + 1 if topic == '/crane/command' else 0
        for bag in (one, other):
            beyond = {s for s, _, _ in bag[topic] if s > end_ns}
            assert beyond <= {end_ns + k * 20_000_000 for k in range(1, ahead + 1)}, (
                topic, sorted(beyond))

    # The crane still publishes for the others: a subscriber in another process heard it.
    assert heard, 'the listener heard no joint_states of the composed crane'
    positions = {s: cdr for s, _, cdr in other['/joint_states']}
    with BagReader(composed.bag) as reader:
        for msg in heard:
            recorded = reader.deserialize(positions[stamp_ns(msg.header.stamp)],
                                          'sensor_msgs/msg/JointState')
            assert list(recorded.position) == list(msg.position)

    # The composed run is the offline fixed-step run (1e-9 m: the bag's float64 round trip
    # leaves the lockstep run's 1e-13 m of rounding well inside it).
    run, params = trajectory_from_bag(composed.bag)
    offline = simulate(load_scenario(files).dynamics, load_scenario(files).cycle,
                       method='fixed_step')
    np.testing.assert_array_equal(run.t_ns, offline.t_ns)
    np.testing.assert_allclose(run.vector('hook'), offline.vector('hook'), rtol=0, atol=1e-9)

    # Other readers read it: rosbags decodes every message, mcap's reader counts them all.
    with AnyReader([composed.bag]) as reader:
        decoded = sum(1 for conn, _, raw in reader.messages()
                      if reader.deserialize(raw, conn.msgtype) is not None)
    mcap, = composed.bag.glob('*.mcap')
    with mcap.open('rb') as stream:
        counted = sum(1 for _ in make_reader(stream).iter_messages())
    assert decoded == counted == sum(composed.bag_counts.values())


@pytest.mark.parametrize('argv, reason', [
    (['control_profiles', '--ros-args', '--'], 'one dynamics'),
    (['dynamics', 'dynamics'], 'one dynamics'),
    (['dynamics', 'control_profiles', 'trajectory_controller'], 'at most one commander'),
    (['dynamics', 'replay'], "unknown node 'replay'"),
])
def test_composition_refuses_what_it_cannot_hold(argv, reason):
    with pytest.raises(Exception, match=reason):
        parse(['composed', *argv])


def test_composed_command_line_error_is_one_line(ros_env):
    done = subprocess.run([sys.executable, '-m', 'crane_sim.nodes.composed', 'dynamics',
                           'dynamics'], env=ros_env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        'composed: nodes dynamics, dynamics: a composition holds one dynamics, at most one '
        'recorder and at most one commander']


def test_a_composed_feedback_controller_is_its_offline_run(in_domain, tmp_path):
    """The closed loop composes too: antisway_controller measuring the crane through its
    subscriptions in the same process equals the offline loop (1e-9 m at the hook, as in
    separate processes: test_antisway_node)."""
    from test_antisway_node import files

    from crane_sim.control.loop import closed_loop, controller_settings
    params = files(tmp_path)
    result = run_graph(params, tmp_path / 'run', log=print, commander='feedback',
                       composed=True)
    assert result.steps == 150
    offline = closed_loop(load_scenario(params), controller_settings(
        params, {'controller': 'feedback'}))
    ros, _ = trajectory_from_bag(result.bag)
    assert np.array_equal(ros.t_ns, offline.t_ns)
    assert np.max(np.abs(ros['slew_rate'])) > 0.1             # it moved
    assert np.max(np.abs(ros.vector('hook') - offline.vector('hook'))) < 1e-9


def test_a_full_disk_stops_the_composed_run_and_leaves_a_readable_bag(in_domain, tmp_path):
    """The run's folder on a 256 KiB tmpfs: the bag fills it, the recorder fails in the one
    process, which stops (exit 1); the run ends with the reason on one line, and the chunks
    flushed before are recovered into a complete bag elsewhere."""
    from conftest import REPO, small_tmpfs

    from crane_sim.bag.recover import recover_bag
    from crane_sim.launcher import LaunchError
    recorder = tmp_path / 'recorder.yaml'
    recorder.write_text((REPO / 'config' / 'recorder.yaml').read_text().replace(
        'compression: zstd', 'compression: none'))   # about 0.2 MB per simulated second
    with small_tmpfs(tmp_path, 256) as disk:
        with pytest.raises(LaunchError) as failed:
            run_graph(short_cycle(tmp_path), disk / 'run', real_time_factor=1.0,
                      recorder_params=recorder, log=print, composed=True)
        message = str(failed.value)
        # In one process the cycle may start before the launcher has seen the crane.
        assert message.startswith(('composed exited with 1 while waiting for the ',
                                   'the recorder failed: ')), message
        assert '\n' not in message
        report = recover_bag(disk / 'run' / 'bag', tmp_path / 'recovered')
    assert report.message_count > 0
    with BagReader(tmp_path / 'recovered') as reader:
        assert reader.message_count == report.message_count == sum(1 for _ in
                                                                   reader.messages())


def test_help_prints_the_usage_and_where_the_parameters_are(python: str) -> None:
    """`python -m crane_sim.nodes.composed --help`: the usage line, that there is no ros2 run
    form, where the nodes' parameters are listed; exit 0 before anything starts."""
    done = subprocess.run([python, '-m', 'crane_sim.nodes.composed', '--help'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith('usage: python -m crane_sim.nodes.composed [-h]')
    assert 'no ros2 run form' in lines[1]
    assert lines[2].startswith('parameters: none of its own; each NODE takes its own')
