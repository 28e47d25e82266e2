"""A bag whose log times mix the simulation clock and the wall clock (issue 26: a recorder on
simulation time logged rosout and parameter events received before the first clock at their
wall-clock stamps, a "57-year" bag): `crane-sim bag info` warns about it, `crane-sim bag repair`
mends it, and the repaired bag spans the simulated time for crane_sim, rosbags and mcap alike."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from test_bag_writer import JOINT_STATE, joint_state_cdr

from crane_sim.bag.info import bag_info
from crane_sim.bag.metadata import read_metadata
from crane_sim.bag.typestore import jazzy_typestore
from crane_sim.bag.writer import BagWriter
from crane_sim.timebase import NS

MS = 1_000_000
WALL_NS = 1_766_500_000 * NS   # December 2025: what rosout stamps before the first clock
LOG = 'rcl_interfaces/msg/Log'


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'crane_sim.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def mixed_bag(path: Path) -> Path:
    """Two rosout lines logged at wall time, then a clock and joint states every 10 ms of
    simulation time from 1 s to 1.99 s: the bag a recorder of the old rule left."""
    store = jazzy_typestore()
    time = store.types['builtin_interfaces/msg/Time']
    with BagWriter(path, max_bag_duration_ns=500 * MS) as bag:
        rosout = bag.add_topic('/rosout', LOG)
        clock = bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        joints = bag.add_topic('/joint_states', JOINT_STATE)
        for k in range(2):
            line = store.types[LOG](stamp=time(sec=WALL_NS // NS + k, nanosec=0), level=20,
                                    name='recorder', msg=f'line {k}', file='f', function='g',
                                    line=k)
            bag.write(rosout, WALL_NS + k * NS, bytes(store.serialize_cdr(line, LOG)))
        for k in range(100):
            t_ns = NS + 10 * k * MS
            tick = store.types['rosgraph_msgs/msg/Clock'](
                clock=time(sec=t_ns // NS, nanosec=t_ns % NS))
            bag.write(clock, t_ns, bytes(store.serialize_cdr(tick, 'rosgraph_msgs/msg/Clock')))
            bag.write(joints, t_ns, joint_state_cdr(10 * k))
    return path


def raw_messages(bag: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, bytes) of every message, read by rosbags, in log-time order."""
    with AnyReader([bag]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def test_bag_info_warns_about_mixed_clocks_and_repair_mends_them(tmp_path: Path) -> None:
    bag = mixed_bag(tmp_path / 'mixed')
    before = raw_messages(bag)
    # What a user saw: a duration of decades.
    assert read_metadata(bag).duration_ns > 50 * 365 * 86400 * NS
    info = cli('bag', 'info', bag)
    assert info.returncode == 0, info.stderr
    assert 'Warning:           the log times mix two clocks' in info.stdout
    assert 'crane-sim: warning: ' in info.stderr and 'run: crane-sim bag repair' in info.stderr

    repair = cli('bag', 'repair', bag)
    assert repair.returncode == 0, repair.stderr
    assert ('2 messages logged at wall-clock times now logged at the first simulation time, '
            't = 1.000 s') in repair.stdout, repair.stdout

    # One clock now: from the first clock (1 s) to the last step (1.99 s), in metadata.yaml,
    # in bag info, for rosbags and for mcap; every message kept, byte for byte.
    meta = read_metadata(bag)
    assert (meta.starting_time_ns, meta.duration_ns) == (NS, 990 * MS)
    info = cli('bag', 'info', bag)
    assert info.returncode == 0, info.stdout + info.stderr
    assert 'Warning' not in info.stdout and 'warning' not in info.stderr
    assert 'Duration:          0.990000000s' in info.stdout
    assert bag_info(bag).problems == ()
    after = raw_messages(bag)
    assert sorted((topic, data) for topic, _, data in after) == sorted(
        (topic, data) for topic, _, data in before)
    assert [t for topic, t, _ in after if topic == '/rosout'] == [NS, NS]
    with AnyReader([bag]) as reader:
        assert (reader.start_time, reader.end_time - 1) == (NS, NS + 990 * MS)
    times = []
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as stream:
            times += [m.log_time for _, _, m in make_reader(stream).iter_messages()]
    assert (min(times), max(times)) == (NS, NS + 990 * MS) and len(times) == 202
