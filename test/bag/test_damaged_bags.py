"""A corpus of damaged and foreign bags through bag info, bag export, plot, replay and recover.

Every damaged copy of one offline bag (truncated at many offsets; a byte flipped in the header,
in chunks' data and framing, in message indexes, in the summary and in the footer; metadata.yaml
edited) and every foreign layout (another robot's joints, no .mcap, a db3 bag, not MCAP at all)
must give either a clear one-line error or a correct result, never a traceback or a hang. Recover
must keep every message of every intact chunk; which chunks are intact is decided from the
original file's chunk indexes and the damaged byte range, and their messages are read with
mcap's own record parser, independently of crane_sim's scanner. The fraction of messages recover
keeps per damage class is printed (run with -s to see the table).
"""
from __future__ import annotations

import collections
import io
import shutil
import signal
import sqlite3
import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CONFIG
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, breakup_chunk

from crane_sim.bag.metadata import read_metadata, write_metadata
from crane_sim.bag.repair import expected_records
from crane_sim.bag.scan import scan_mcap, write_mcap
from crane_sim.bag.writer import BagWriter
from crane_sim.cli import main

CALL_TIMEOUT_S = 20
# plot draws figures after the reading that export shares: once per class where reading fails
# differently (a file that does not open, a chunk that does not read, a bad summary).
PLOTTED = ('truncated', 'chunk data', 'summary')
CHUNK_BYTES = 16 * 1024
Key = tuple[str, int, bytes]


@contextmanager
def deadline(seconds: int) -> Iterator[None]:
    """Fail (instead of hanging) if the block takes longer than `seconds`."""
    def expire(_signum: int, _frame: object) -> None:
        raise TimeoutError(f'hung for more than {seconds} s')
    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def cli(*argv: str) -> tuple[int, str, str]:
    """crane-sim in-process: (exit code, stdout, stderr); any exception fails the test."""
    out, err = io.StringIO(), io.StringIO()
    with deadline(CALL_TIMEOUT_S), redirect_stdout(out), redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def assert_clear(code: int, err: str, what: str) -> None:
    """A failing command printed exactly one error line, and no traceback."""
    assert 'Traceback' not in err, f'{what}: traceback\n{err}'
    if code != 0:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith('crane-sim: error: '), \
            f'{what}: exit {code}, stderr {err!r}'


@pytest.fixture(scope='module')
def base(tmp_path_factory) -> dict:  # type: ignore[no-untyped-def]
    """A 2 s offline bag rewritten in 16 KiB chunks, its export, messages and chunk layout."""
    root = tmp_path_factory.mktemp('corpus')
    files = [CONFIG / 'paper_cycle.yaml', CONFIG / 'loads' / 'paper_body_3.yaml']
    assert main(['simulate', *map(str, files), '--output', str(root / 'sim'),
                 '--duration', '2.0']) == 0
    bag = root / 'base'
    bag.mkdir()
    meta = read_metadata(root / 'sim' / 'bag')
    scan = scan_mcap(root / 'sim' / 'bag' / meta.files[0].path)
    name = 'base_0.mcap'
    meta = replace(meta, files=(replace(meta.files[0], path=name),))
    write_mcap(bag / name, scan, expected_records(meta, [scan])[0], chunk_size_bytes=CHUNK_BYTES)
    write_metadata(bag, meta)
    assert cli('bag', 'export', str(bag), '--csv', str(root / 'base.csv'))[0] == 0
    data = (bag / name).read_bytes()
    with (bag / name).open('rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    topics = {cid: c.topic for cid, c in summary.channels.items()}
    chunks = []
    for index in summary.chunk_indexes:
        start, length = index.chunk_start_offset, index.chunk_length
        record = next(iter(StreamReader(io.BytesIO(data[start:start + length]),
                                        skip_magic=True, emit_chunks=True).records))
        assert isinstance(record, Chunk)
        keys = [(topics[m.channel_id], m.log_time, bytes(m.data))
                for m in breakup_chunk(record, validate_crc=True)
                if type(m).__name__ == 'Message']
        chunks.append((start, length, keys))
    assert len(chunks) >= 8, 'the corpus needs a file of many chunks'
    total = collections.Counter(k for _, _, keys in chunks for k in keys)
    assert sum(total.values()) == meta.message_count
    summary_start = chunks[-1][0] + chunks[-1][1]
    return {'root': root, 'bag': bag, 'name': name, 'data': data, 'chunks': chunks,
            'messages': total, 'csv': (root / 'base.csv').read_text(),
            'summary_start': summary_start, 'footer': len(data) - 8 - 29}


@dataclass(frozen=True)
class Damage:
    """One damaged copy: its class, a label, and the bytes of the file it changes."""

    klass: str
    label: str
    damage: Callable[[bytes], bytes]
    first: int     # first byte changed (or cut)
    last: int      # one past the last byte changed (len for a cut)


def corpus(base: dict) -> list[Damage]:
    data, chunks = base['data'], base['chunks']
    n = len(data)
    out = []
    cuts = sorted({8, 20, 40, *(c[0] + c[1] // 2 for c in chunks[::3]),
                   *(c[0] + c[1] for c in chunks[::4]), base['summary_start'] + 10,
                   base['summary_start'] + (n - base['summary_start']) // 2, n - 20, n - 1})
    for cut in cuts:
        out.append(Damage('truncated', f'cut at {cut}', lambda d, c=cut: d[:c], cut, n))

    def flip(at: int) -> Callable[[bytes], bytes]:
        return lambda d: d[:at] + bytes([d[at] ^ 0x5A]) + d[at + 1:]

    for i, (start, length, _) in enumerate(chunks):
        if i % 2 == 0:
            at = start + length - 50   # in the compressed records
            out.append(Damage('chunk data', f'chunk {i} data', flip(at), at, at + 1))
        if i % 4 == 1:
            at = start + 3             # the chunk's record length
            out.append(Damage('chunk framing', f'chunk {i} length', flip(at), at, at + 1))
        if i % 4 == 3:
            at = start + length + 12   # the message index after it
            out.append(Damage('message index', f'index after chunk {i}', flip(at), at, at + 1))
    for at in (0, 3, 9, 14):
        out.append(Damage('header', f'header byte {at}', flip(at), at, at + 1))
    span = base['footer'] - base['summary_start']
    for frac in (0.05, 0.3, 0.6, 0.9):
        at = base['summary_start'] + int(frac * span)
        out.append(Damage('summary', f'summary byte {at}', flip(at), at, at + 1))
    for at in (base['footer'] + 10, base['footer'] + 20, n - 3):
        out.append(Damage('footer', f'footer byte {at}', flip(at), at, at + 1))
    return out


def intact_messages(base: dict, case: Damage) -> collections.Counter[Key]:
    """Messages of the chunks whose bytes the damage left untouched."""
    keep: collections.Counter[Key] = collections.Counter()
    for start, length, keys in base['chunks']:
        if start + length <= case.first or start >= case.last:
            keep.update(keys)
    return keep


def read_all(bag: Path) -> collections.Counter[Key]:
    """Messages of a bag's .mcap files by mcap's own reader (independent of crane_sim)."""
    found: collections.Counter[Key] = collections.Counter()
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as stream:
            found.update((c.topic, m.log_time, bytes(m.data))
                         for _, c, m in make_reader(stream).iter_messages())
    return found


def test_damaged_bags(base: dict, tmp_path: Path) -> None:
    cases = corpus(base)
    kept: dict[str, list[int]] = collections.defaultdict(lambda: [0, 0, 0, 0])
    plotted: set[str] = set()
    for k, case in enumerate(cases):
        bag = tmp_path / f'case{k}'
        shutil.copytree(base['bag'], bag)
        target = bag / base['name']
        target.write_bytes(case.damage(base['data']))
        what = f'{case.klass} ({case.label})'
        for argv in (('bag', 'info', str(bag)),
                     ('bag', 'export', str(bag), '--csv', str(tmp_path / f'{k}.csv'))):
            code, _, err = cli(*argv)
            assert_clear(code, err, f'{argv[1]} of {what}')
            if argv[1] == 'export' and code == 0:
                assert (tmp_path / f'{k}.csv').read_text() == base['csv'], \
                    f'export of {what} succeeded with other data'
        if case.klass in PLOTTED and case.klass not in plotted:
            plotted.add(case.klass)
            code, _, err = cli('plot', str(bag), '--output', str(tmp_path / f'fig{k}'))
            assert_clear(code, err, f'plot of {what}')
        before = target.read_bytes()
        code, out, err = cli('bag', 'recover', str(bag))
        assert_clear(code, err, f'recover of {what}')
        assert target.read_bytes() == before, f'recover of {what} changed the original'
        must = intact_messages(base, case)
        result = bag if 'complete already' in out else bag.with_name(bag.name + '_recovered')
        if code != 0:
            assert not must and 'nothing to recover' in err, f'recover of {what}: {err}'
        recovered = read_all(result) if code == 0 else collections.Counter()
        missing = must - recovered
        assert not missing, f'recover of {what} lost {sum(missing.values())} intact messages'
        assert not recovered - base['messages'], f'recover of {what} invented messages'
        counts = kept[case.klass]
        counts[0] += 1
        counts[1] += sum(base['messages'].values())
        counts[2] += sum(must.values())
        counts[3] += sum(recovered.values())
        shutil.rmtree(bag)
        shutil.rmtree(result, ignore_errors=True)
    print('\nrecover on damaged bags (messages kept per damage class):')
    print(f'{"class":15} {"cases":>5} {"messages":>9} {"in intact chunks":>17} '
          f'{"recovered":>9} {"kept/all":>8} {"kept/intact":>11}')
    for klass, (cases_n, total, intact, got) in kept.items():
        print(f'{klass:15} {cases_n:5d} {total:9d} {intact:17d} {got:9d} '
              f'{got / total:8.3f} {got / intact if intact else 1.0:11.3f}')


def edited(meta_text: str, edit: Callable[[dict], None]) -> str:
    doc = yaml.safe_load(meta_text)
    edit(doc['rosbag2_bagfile_information'])
    return yaml.safe_dump(doc, sort_keys=False)


def _set(path: list, value: object) -> Callable[[dict], None]:
    def edit(info: dict) -> None:
        node = info
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


METADATA_EDITS: dict[str, Callable[[str], str | bytes]] = {
    'wrong total count': lambda t: edited(t, _set(['message_count'], 5)),
    'wrong file count': lambda t: edited(t, _set(['files', 0, 'message_count'], 7)),
    'wrong topic count': lambda t: edited(
        t, _set(['topics_with_message_count', 0, 'message_count'], 3)),
    'wrong topic type': lambda t: edited(
        t, _set(['topics_with_message_count', 0, 'topic_metadata', 'type'],
                'std_msgs/msg/String')),
    'wrong start time': lambda t: edited(t, _set(['files', 0, 'starting_time',
                                                  'nanoseconds_since_epoch'], 12345)),
    'path outside the bag': lambda t: edited(t, _set(['files', 0, 'path'], '../base_0.mcap')),
    'absolute path': lambda t: edited(t, _set(['relative_file_paths'], ['/etc/passwd'])),
    'missing file': lambda t: edited(t, _set(['files', 0, 'path'], 'gone_0.mcap')),
    'no files': lambda t: edited(t, _set(['files'], [])),
    'null topics': lambda t: edited(t, _set(['topics_with_message_count'], None)),
    'count as text': lambda t: edited(t, _set(['message_count'], 'many')),
    'no version': lambda t: edited(t, lambda i: i.pop('version')),
    'not YAML': lambda t: t[:200] + '\n  - : [unclosed\n',
    'empty': lambda t: '',
    'a list': lambda t: '- 1\n- 2\n',
    'binary': lambda t: b'\x00\xff\xfe' * 100,
    'alias bomb': lambda t: 'a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a]\n'
                            'rosbag2_bagfile_information: [*b, *b, *b, *b, *b, *b]\n',
    'broken parameters': lambda t: edited(t, _set(['custom_data', 'crane_sim.parameters'],
                                                  '{not: [a params file')),
}


@pytest.mark.parametrize('edit', list(METADATA_EDITS))
def test_edited_metadata(base: dict, tmp_path: Path, edit: str) -> None:
    bag = tmp_path / 'bag'
    shutil.copytree(base['bag'], bag)
    text = (bag / 'metadata.yaml').read_text()
    new = METADATA_EDITS[edit](text)
    if isinstance(new, bytes):
        (bag / 'metadata.yaml').write_bytes(new)
    else:
        (bag / 'metadata.yaml').write_text(new)
    code, out, err = cli('bag', 'info', str(bag))
    assert_clear(code, err, f'info of {edit}')
    if edit.startswith('wrong'):
        assert code == 1 and 'Disagreements:' in out, f'info did not report {edit}'
    if 'path' in edit:
        assert code == 2 and 'leaves the bag folder' in err
    code, _, err = cli('bag', 'export', str(bag), '--csv', str(tmp_path / 'x.csv'))
    assert_clear(code, err, f'export of {edit}')
    if code == 0:
        assert (tmp_path / 'x.csv').read_text() == base['csv']
    code, _, err = cli('bag', 'recover', str(bag))
    assert_clear(code, err, f'recover of {edit}')
    if code == 0:
        result = bag.with_name('bag_recovered')
        if result.exists():
            assert read_all(result) == base['messages']


def another_robot(path: Path, params: str) -> Path:
    """A bag of an arm: joint_states of shoulder and elbow, with the other needed topics."""
    from crane_sim.bag.typestore import jazzy_typestore
    store = jazzy_typestore()
    t = store.types
    with BagWriter(path, custom_data={'crane_sim.parameters': params}) as bag:
        ids = {name: bag.add_topic(name, kind) for name, kind in (
            ('/joint_states', 'sensor_msgs/msg/JointState'),
            ('/load/odom', 'nav_msgs/msg/Odometry'),
            ('/load/hook', 'geometry_msgs/msg/PointStamped'))}
        for k in range(5):
            header = t['std_msgs/msg/Header'](
                stamp=t['builtin_interfaces/msg/Time'](sec=k, nanosec=0), frame_id='base')
            msgs = {
                '/joint_states': t['sensor_msgs/msg/JointState'](
                    header=header, name=['shoulder', 'elbow'], position=np.zeros(2),
                    velocity=np.zeros(2), effort=np.zeros(0)),
                '/load/odom': store.types['nav_msgs/msg/Odometry'](
                    header=header, child_frame_id='x',
                    pose=t['geometry_msgs/msg/PoseWithCovariance'](
                        pose=t['geometry_msgs/msg/Pose'](
                            position=t['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
                            orientation=t['geometry_msgs/msg/Quaternion'](
                                x=0.0, y=0.0, z=0.0, w=1.0)),
                        covariance=np.zeros(36)),
                    twist=t['geometry_msgs/msg/TwistWithCovariance'](
                        twist=t['geometry_msgs/msg/Twist'](
                            linear=t['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0),
                            angular=t['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)),
                        covariance=np.zeros(36))),
                '/load/hook': t['geometry_msgs/msg/PointStamped'](
                    header=header, point=t['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0)),
            }
            for name, msg in msgs.items():
                bag.write(ids[name], k * 1_000_000_000,
                          bytes(store.serialize_cdr(msg, msg.__msgtype__)))
    return path


def foreign_layouts(base: dict, root: Path) -> dict[str, Path]:
    params = read_metadata(base['bag']).custom_data['crane_sim.parameters']
    out = {'another robot': another_robot(root / 'arm', params)}
    (root / 'empty').mkdir()
    out['empty folder'] = root / 'empty'
    (root / 'no_mcap').mkdir()
    shutil.copy(base['bag'] / 'metadata.yaml', root / 'no_mcap' / 'metadata.yaml')
    out['metadata without .mcap'] = root / 'no_mcap'
    db3 = root / 'db3'
    db3.mkdir()
    with sqlite3.connect(db3 / 'db3_0.db3') as db:
        db.execute('CREATE TABLE messages (id INTEGER, data BLOB)')
    meta = read_metadata(base['bag'])
    write_metadata(db3, replace(meta, storage_identifier='sqlite3',
                                files=(replace(meta.files[0], path='db3_0.db3'),)))
    out['db3 bag'] = db3
    (root / 'text').mkdir()
    (root / 'text' / 'text_0.mcap').write_text('hello\n' * 100)
    out['not MCAP'] = root / 'text'
    (root / 'plain.txt').write_text('a file')
    out['a file, not a folder'] = root / 'plain.txt'
    out['nothing there'] = root / 'missing'
    return out


def test_foreign_layouts(base: dict, tmp_path: Path) -> None:
    for name, bag in foreign_layouts(base, tmp_path).items():
        for argv in (('bag', 'info', str(bag)),
                     ('bag', 'export', str(bag), '--csv', str(tmp_path / 'x.csv')),
                     ('plot', str(bag), '--output', str(tmp_path / 'fig')),
                     ('bag', 'recover', str(bag)), ('bag', 'repair', str(bag))):
            code, _, err = cli(*argv)
            assert_clear(code, err, f'{argv[:2]} of {name}')
            if argv[1] in ('export', str(bag)) or argv[0] == 'plot':
                assert code == 2, f'{argv[:2]} of {name} was accepted'
        if name == 'another robot':
            code, _, err = cli('bag', 'export', str(bag), '--csv', str(tmp_path / 'x.csv'))
            assert "not the crane's" in err and 'shoulder' in err


def replay(bag: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ['timeout', '-k', '5', '90', sys.executable, '-m', 'crane_sim.nodes.replay',
         '--ros-args', '-p', f'bag:={bag}', '-p', 'rate:=50.0'],
        env=env, capture_output=True, text=True, check=False)


def test_replay_of_damaged_bags(base: dict, tmp_path: Path, ros_env: dict[str, str]) -> None:
    """A corrupt chunk stops the replay with one error and exit 1 after what was readable;
    a bag that does not open is refused with exit 2; neither hangs."""
    data, (start, length, _) = base['data'], base['chunks'][len(base['chunks']) // 2]
    corrupt = tmp_path / 'corrupt'
    shutil.copytree(base['bag'], corrupt)
    at = start + length - 50
    (corrupt / base['name']).write_bytes(data[:at] + bytes([data[at] ^ 0x5A]) + data[at + 1:])
    result = replay(corrupt, ros_env)
    assert result.returncode == 1, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith('replay:')]
    assert len(errors) == 1 and 'corrupted' in errors[0] and 'Traceback' not in result.stderr
    truncated = tmp_path / 'truncated'
    shutil.copytree(base['bag'], truncated)
    (truncated / base['name']).write_bytes(data[:len(data) // 2])
    result = replay(truncated, ros_env)
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith('replay: ')
