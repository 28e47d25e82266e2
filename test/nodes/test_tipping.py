"""The crane tips through ROS (config/scenarios/heavy_lift_over_side.yaml, without the
limiter): crane_dynamics stops at the tipping step with one error line and exit code 1, and
`crane-sim run` (separate processes and --composed) ends with the bag closed, readable and
complete up to the step at which `crane-sim simulate` tips. Everything runs as a user runs it:
the executables in subprocesses."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ros_helpers import CONFIG, REPO, Children, node_argv

from crane_sim import contract
from crane_sim.bag.reader import BagReader

HEAVY = CONFIG / 'scenarios' / 'heavy_lift_over_side.yaml'
NS = 1_000_000_000
TIPPING = re.compile(r'the crane tips at t = (\d+\.\d{3}) s about edge (\d-\d) \(pads (\d) '
                     r'and (\d)\): the centre of pressure is (\d+\.\d{4}) m outside the '
                     r'support rectangle')


def _cli(env: dict[str, str], *args: str, timeout: float = 600.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'crane_sim.cli', *args], env=env, cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def _error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if 'error' in line.lower()]


@pytest.fixture(scope='module')
def offline(tmp_path_factory):  # type: ignore[no-untyped-def]
    """crane-sim simulate of the heavy lift: its one tipping line, and the time it names."""
    out = tmp_path_factory.mktemp('heavy_offline')
    done = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'simulate', str(HEAVY),
                           '--output', str(out)], cwd=REPO, capture_output=True, text=True,
                          timeout=600.0)
    assert done.returncode == 1, done.stderr
    match = TIPPING.search(done.stderr)
    assert match, done.stderr
    return match, out


def _stamps(reader: BagReader, topic: str) -> list[int]:
    out = []
    for msg in reader.messages(topics=[topic]):
        stamp = reader.deserialize(msg.cdr, msg.msgtype).header.stamp
        out.append(stamp.sec * NS + stamp.nanosec)
    return out


def _check_tipped_bag(bag: Path, t_tip_s: float) -> None:
    """The bag reads, ends at the tipping step on every state topic, and its last load moment
    is outside the rectangle, its last diagnostics say tipped."""
    t_tip = int(round(t_tip_s * NS))
    with BagReader(bag) as reader:
        names = {t.name for t in reader.topics}
        for topic in ('/joint_states', '/load/hook', '/crane/outrigger_1/wrench',
                      '/crane/load_moment'):
            stamps = _stamps(reader, topic)
            assert stamps[-1] == t_tip, (topic, stamps[-3:], t_tip)
            assert len(stamps) == len(set(stamps)) == t_tip // (NS // 50) + 1, topic
        *_, last = reader.messages(topics=['/crane/load_moment'])
        moment = reader.deserialize(last.cdr, last.msgtype)
        margin = moment.position[contract.LOAD_MOMENT_NAMES.index('tipping_margin_m')]
        assert margin < 0.0
        assert moment.position[contract.LOAD_MOMENT_NAMES.index('critical_edge')] == 1.0
        *_, diag = reader.messages(topics=['/diagnostics'])
        status = reader.deserialize(diag.cdr, diag.msgtype).status
        crane = {kv.key: kv.value for kv in status[0].values}
        assert crane['state'] == 'tipped', crane
        assert status[1].name == contract.LOAD_MOMENT_STATUS
        assert status[1].level in (contract.DIAGNOSTIC_ERROR, bytes([contract.DIAGNOSTIC_ERROR]))
    assert '/crane/center_of_pressure' in names


@pytest.mark.parametrize('composed', [False, True], ids=['processes', 'composed'])
def test_crane_sim_run_tips_where_simulate_does(ros_env, tmp_path, offline, composed):  # type: ignore
    """crane-sim run: exit 1, one error line, the tipping line of crane-sim simulate to the
    character (the same step, edge and distance outside to 0.1 mm: lockstep RK4 is the
    offline fixed-step run); the bag complete up to that step (checked by the launcher
    against the crane's counts, and here stamp by stamp) and readable."""
    match, _ = offline
    out = tmp_path / 'run'
    done = _cli(ros_env, 'run', str(HEAVY), '--output', str(out),
                *(['--composed'] if composed else []))
    assert done.returncode == 1, done.stderr
    assert 'Traceback' not in done.stderr
    errors = _error_lines(done.stderr)
    assert errors == [f'crane-sim: error: {match.group(0)}'], done.stderr
    assert 'every message of the crane recorded' in done.stderr, done.stderr
    _check_tipped_bag(out / 'bag', float(match.group(1)))
    assert (out / 'figures' / 'run_stability.png').is_file()
    log = (out / 'logs' / ('composed.log' if composed else 'crane_dynamics.log')).read_text()
    said = [line for line in log.splitlines() if 'error' in line.lower() or TIPPING.search(line)]
    assert said == [f'{"composed" if composed else "error"}: {match.group(0)}'], log


def test_crane_dynamics_exits_1_with_one_error_line(ros_env, tmp_path, offline):  # type: ignore
    """The node alone with control_profiles, as a user starts them: crane_dynamics exits by
    itself with code 1 and one line on stderr, the tipping line; the commander is left
    waiting (stopped here)."""
    match, _ = offline
    with Children(ros_env, tmp_path) as kids:
        crane = kids.start('dynamics', node_argv('dynamics', '--params-file', str(HEAVY),
                                                 '-p', 'lockstep:=true'))
        kids.start('control_profiles', node_argv('control_profiles', '--params-file',
                                                 str(HEAVY)))
        code = crane.wait(300.0)
        err = crane.stderr
    assert code == 1, err
    assert _error_lines(err) == [f'error: {match.group(0)}'], err
    assert 'Traceback' not in err


def test_simulate_keeps_every_row_up_to_the_tipping_step(offline):  # type: ignore
    """crane-sim simulate's own bag ends at the tipping step too (the host the others are
    compared with), with the same topics as a ROS run's."""
    match, out = offline
    _check_tipped_bag(out / 'bag', float(match.group(1)))
    assert np.isclose(float(match.group(1)), 27.59, atol=0.011), match.group(0)
    assert (match.group(2), match.group(3), match.group(4)) == ('1-2', '1', '2')


def test_the_limiter_through_ros_stands_and_says_what_it_cut(ros_env, tmp_path):  # type: ignore
    """The heavy lift with the load moment limiter on, through crane-sim run: exit 0, the
    crane stands (every margin in the bag positive), the bag's diagnostics carry the load
    moment indicator at ERROR while the limiter cuts the slew, saying so; and the run is
    crane-sim simulate's with the limiter (the same commands through the same limiter, lockstep
    RK4 = the offline stepped run): the final slew agrees to 1e-9 rad."""
    limited = tmp_path / 'limiter.yaml'
    limited.write_text('/**/crane_dynamics:\n  ros__parameters:\n    stability:\n'
                       '      limiter: true\n')
    out = tmp_path / 'run'
    done = _cli(ros_env, 'run', str(HEAVY), str(limited), '--output', str(out))
    assert done.returncode == 0, done.stderr
    assert not _error_lines(done.stderr), done.stderr
    offline = tmp_path / 'offline'
    simulated = _cli(ros_env, 'simulate', str(HEAVY), str(limited), '--output', str(offline))
    assert simulated.returncode == 0, simulated.stderr
    levels, cuts, margins, slews = [], [], [], {}
    for bag, label in ((out / 'bag', 'ros'), (offline / 'bag', 'offline')):
        with BagReader(bag) as reader:
            for msg in reader.messages(topics=['/diagnostics', '/crane/load_moment',
                                               '/joint_states']):
                decoded = reader.deserialize(msg.cdr, msg.msgtype)
                if msg.topic == '/joint_states':
                    slews[label] = decoded.position[0]
                elif label == 'offline':
                    continue
                elif msg.topic == '/crane/load_moment':
                    margins.append(decoded.position[1])
                else:
                    indicator = decoded.status[1]
                    levels.append(indicator.level)
                    values = {kv.key: kv.value for kv in indicator.values}
                    if values['limiter_cut'] != 'none':
                        cuts.append((indicator.message, values['limiter_cut']))
    assert min(margins) > 0.0
    assert cuts and all('slew' in cut for _, cut in cuts), cuts
    assert all(message.startswith('limiter cut slew') for message, _ in cuts), cuts
    error = contract.DIAGNOSTIC_ERROR
    assert sum(level in (error, bytes([error])) for level in levels) == len(cuts)
    # Stopped near 60.9 deg (docs/model.md), as offline.
    assert abs(np.degrees(slews['ros']) - 60.9) < 0.5, slews
    assert abs(slews['ros'] - slews['offline']) < 1e-9, slews
