"""crane_sim.launcher.run_graph (`crane-sim run`): the graph of processes, and the launch file."""
from __future__ import annotations

import importlib
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from ros_helpers import PAPER, REPO, Observer, diag_values, short_cycle

from crane_sim.bag.reader import BagReader
from crane_sim.errors import ParameterError
from crane_sim.launcher import LaunchError, check_bag, node_command, run_graph, stop_process
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate
from crane_sim.runs.trajectory import trajectory_from_bag


def test_run_records_every_message_of_the_crane(in_domain, tmp_path):
    lines: list[str] = []
    out = tmp_path / 'run'
    result = run_graph(short_cycle(tmp_path), out, log=lines.append)
    assert result.steps == 200 and result.bag == out / 'bag', lines
    assert any('cycle done: 200 steps' in line for line in lines), lines
    assert any('every message of the crane recorded' in line for line in lines), lines
    with BagReader(out / 'bag') as reader:
        counts = {t.name: t.message_count for t in reader.topics}
    for topic in ('/joint_states', '/load/hook', '/load/odom', '/markers', '/rope/wrench'):
        assert counts[topic] == 201, (topic, counts)
    assert counts['/clock'] >= 201
    assert (out / 'logs' / 'crane_dynamics.log').read_text()
    # The bag is on simulation time and carries the run's parameters: it reads back, with no
    # params file, into the offline fixed-step run (the lockstep ROS run equals it to rounding;
    # 1e-9 m leaves room for the bag's float64 round trip).
    with BagReader(out / 'bag') as reader:
        # Log times are the recorder's receipt times on its own copy of the simulation clock,
        # which may still read the previous step when a step's last messages arrive.
        assert reader.start_time_ns <= 1_000_000_000
        assert 4_000_000_000 - 20_000_000 <= reader.end_time_ns <= 4_000_000_000
        # The crane is held until the recorder hears the controller: every step's command
        # (stamped with the end of its step, 20 ms to 4 s) is in the bag.
        stamps = set()
        for msg in reader.messages(topics=['/crane/command']):
            stamp = reader.deserialize(msg.cdr, msg.msgtype).header.stamp
            stamps.add(stamp.sec * 1_000_000_000 + stamp.nanosec)
    assert {k * 20_000_000 for k in range(1, 201)} <= stamps
    run, params = trajectory_from_bag(out / 'bag')
    scenario = load_scenario(short_cycle(tmp_path))
    offline = simulate(scenario.dynamics, scenario.cycle, method='fixed_step')
    assert params == scenario.dynamics
    np.testing.assert_array_equal(run.t_ns, offline.t_ns)
    np.testing.assert_allclose(run.vector('hook'), offline.vector('hook'), rtol=0, atol=1e-9)
    # The check sees a message the crane published and the bag does not hold.
    final = {'steps': '210', 'rate_hz': '50', 'diagnostics_rate_hz': '1',
             'published joint_states': '211'}
    _, problems = check_bag(out / 'bag', final)
    assert any(p.startswith('/joint_states: the crane published 211, the bag holds 201')
               for p in problems), problems


def test_bad_parameters_refused_before_anything_starts(in_domain, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/crane_dynamics:\n  ros__parameters:\n    substeps: 0\n')
    with pytest.raises(ParameterError, match='substeps.*allowed'):
        run_graph([PAPER, bad], tmp_path / 'run', log=print)
    assert not (tmp_path / 'run' / 'logs').exists()


def test_a_node_that_dies_fails_the_run(in_domain, tmp_path):
    bad = tmp_path / 'recorder.yaml'
    bad.write_text('/**/recorder:\n  ros__parameters:\n    compression: rar\n')
    with pytest.raises(LaunchError) as failed:
        run_graph(short_cycle(tmp_path), tmp_path / 'run', recorder_params=bad, log=print)
    message = str(failed.value)
    assert message.startswith('recorder exited with 2 while waiting for') and '\n' not in message
    log = (tmp_path / 'run' / 'logs' / 'recorder.log').read_text().strip().splitlines()
    assert f': {log[-1]} (log: ' in message and 'recorder.log' in message, message


def _crane_at(observer: Observer, sim_s: float) -> bool:
    """Whether the crane's diagnostics say it has simulated sim_s seconds."""
    for _, msg in observer.messages['diagnostics'][-5:]:
        if msg.status[0].name == 'crane_dynamics' and float(
                diag_values(msg).get('sim_time_s', 0.0)) >= sim_s:
            return True
    return False


def _pids_with(argument: str) -> list[int]:
    """Processes whose command line holds argument (one unique to this test)."""
    pids = []
    for proc in Path('/proc').iterdir():
        try:
            argv = (proc / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if argument.encode() in argv:
            pids.append(int(proc.name))
    return pids


def test_a_recorder_killed_mid_run_stops_the_run(in_domain, tmp_path):
    out = tmp_path / 'run'
    recorder_arg = f'output:={out / "bag"}'
    killed: list[int] = []
    observer = Observer(in_domain, 'killer')
    observer.subscribe('diagnostics', DiagnosticArray)

    def kill_the_recorder() -> None:
        # Once the crane has run a second, kill the recorder this run started (its output
        # argument is this test's own folder).
        observer.spin_until(lambda: _crane_at(observer, 1.0), 120.0, 'the crane at 1 s')
        for pid in _pids_with(recorder_arg):
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    killer = threading.Thread(target=kill_the_recorder)
    killer.start()
    try:
        with pytest.raises(LaunchError) as failed:
            run_graph(short_cycle(tmp_path), out, real_time_factor=1.0, log=print)
    finally:
        killer.join(130.0)
        observer.close()
    assert len(killed) == 1
    message = str(failed.value)
    assert message.startswith('recorder exited with -9 while waiting for the end of the cycle')
    assert '\n' not in message and 'recorder.log' in message
    # The run stopped there: no node of it is left running, and no parameters were stored.
    assert not _pids_with(str(tmp_path / 'short.yaml'))
    assert not (out / 'figures').exists()


def test_crane_sim_run_stops_on_recorder_error_with_one_line(ros_env, tmp_path):
    """ERROR on the recorder's diagnostics (what it publishes on a full disk) stops the run:
    the CLI says why on one line and exits 1. The ERROR is published here, in the recorder's
    name, while the crane runs."""
    observer = Observer(ros_env, 'recorder_double')
    observer.subscribe('diagnostics', DiagnosticArray)
    pub = observer.node.create_publisher(DiagnosticArray, 'diagnostics', 10)
    reason = 'cannot write the bag: [Errno 28] No space left on device'
    cli = subprocess.Popen(
        [sys.executable, '-m', 'crane_sim.cli', 'run', *map(str, short_cycle(tmp_path)),
         '--output', str(tmp_path / 'run'), '--real-time-factor', '1.0'],
        env=ros_env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        observer.spin_until(lambda: _crane_at(observer, 0.5), 120.0, 'the crane at 0.5 s')
        observer.spin_until(lambda: any(
            info.node_name == 'crane_sim_launcher'
            for info in observer.node.get_subscriptions_info_by_topic('/diagnostics')),
            what='the launcher listening')
        msg = DiagnosticArray()
        msg.status = [DiagnosticStatus(level=DiagnosticStatus.ERROR, name='recorder',
                                       message=reason, hardware_id='crane_sim')]
        pub.publish(msg)
        _, err = cli.communicate(timeout=120.0)
    finally:
        stop_process(cli)
        observer.close()
    assert cli.returncode == 1, err
    assert 'Traceback' not in err
    errors = [line for line in err.splitlines() if 'error' in line.lower()]
    assert len(errors) == 1 and errors == err.strip().splitlines()[-1:], err
    assert errors[0].startswith(f'crane-sim: error: the recorder failed: {reason} (the run was '
                                'stopped after about '), err
    assert not _pids_with(str(tmp_path / 'short.yaml'))


def test_a_full_disk_under_the_recorder_stops_the_run(in_domain, tmp_path):
    """The run's folder on a 64 KiB tmpfs: the bag fills it during the run, the recorder
    fails, and the run stops with the reason (skipped where no tmpfs can be mounted)."""
    disk = tmp_path / 'disk'
    disk.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=64k', 'tmpfs', str(disk)],
                             capture_output=True, text=True, check=False)
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {mounted.stderr.strip() or mounted.returncode}')
    # Uncompressed (about 0.2 MB per simulated second) and paced at real time, so the chunks
    # the recorder flushes every second fill the disk during the 4 s cycle.
    recorder = tmp_path / 'recorder.yaml'
    recorder.write_text((REPO / 'config' / 'recorder.yaml').read_text().replace(
        'compression: zstd', 'compression: none'))
    try:
        with pytest.raises(LaunchError) as failed:
            run_graph(short_cycle(tmp_path), disk / 'run', real_time_factor=1.0,
                      recorder_params=recorder, log=print)
    finally:
        subprocess.run(['umount', '-l', str(disk)], check=False)
    # Stopped during the cycle, on one line naming the recorder. Its reason (No space left on
    # device) is in the message where the recorder says it on diagnostics (its ERROR status);
    # its log cannot hold it: the log is on the full disk too.
    message = str(failed.value)
    assert message.startswith(('recorder exited with 1 while waiting for the end of the cycle',
                               'the recorder failed: ')), message
    assert '\n' not in message
    assert '\n' not in message
    assert not _pids_with(str(tmp_path / 'short.yaml'))


def test_namespace_pushes_every_node_and_the_clock():
    argv = node_command('control_profiles', [PAPER], namespace='/crane1')
    assert argv[argv.index('--ros-args') + 1:] == [
        '--params-file', str(PAPER), '-r', '__ns:=/crane1', '-r', '/clock:=clock']


def _launch_available() -> bool:
    try:
        launch = importlib.import_module('launch')
        importlib.import_module('launch_ros')
    except ImportError:
        return False
    # The repository's own launch/ folder imports as an empty namespace package.
    return hasattr(launch, 'LaunchDescription')


@pytest.mark.skipif(not _launch_available(),
                    reason='ROS 2 `launch` and `launch_ros` do not import here (not on PyPI); '
                           'crane-sim run (crane_sim.launcher) is the tested path')
def test_launch_file_describes_the_graph():  # pragma: no cover - needs a ROS install
    from launch.launch_description_sources import get_launch_description_from_python_launch_file
    os.environ.setdefault('AMENT_PREFIX_PATH', '')
    path = REPO / 'launch' / 'crane_sim.launch.py'
    description = get_launch_description_from_python_launch_file(str(path))
    nodes = [e for e in description.entities if type(e).__name__ == 'Node']
    assert {n.node_executable for n in nodes} == {'dynamics', 'control_profiles', 'recorder',
                                                   'rviz2'}


def test_shaped_run_through_ros_is_the_offline_shaped_run(in_domain, tmp_path):
    """control_profiles shapes the cycle with the implementation offline runs use: with
    --shaper zvd the lockstep ROS run equals the offline fixed-step run to rounding and the
    adaptive one within 1 mm at the hook (the shaper's impulses fall on the command grid)."""
    lines: list[str] = []
    out = tmp_path / 'run'
    files = short_cycle(tmp_path)
    shaper = {'shaper': 'zvd'}
    assert run_graph(files, out, log=lines.append, control_overrides=shaper).bag == out / 'bag', \
        '\n'.join(lines)
    assert 'shaper zvd' in (out / 'logs' / 'control_profiles.log').read_text()
    run, _ = trajectory_from_bag(out / 'bag')
    scenario = load_scenario(files, control_overrides=shaper)
    assert scenario.cycle.duration_s > 6.0   # the shaped pulses end later than the 4 s cycle
    np.testing.assert_array_equal(run.t_ns, simulate(scenario.dynamics, scenario.cycle).t_ns)
    fixed = simulate(scenario.dynamics, scenario.cycle, method='fixed_step')
    np.testing.assert_allclose(run.vector('hook'), fixed.vector('hook'), rtol=0, atol=1e-9)
    adaptive = simulate(scenario.dynamics, scenario.cycle, method='adaptive')
    assert np.abs(run.vector('hook') - adaptive.vector('hook')).max() < 1e-3
    unshaped = load_scenario(files)
    raw = simulate(unshaped.dynamics, unshaped.cycle, duration_s=scenario.cycle.duration_s)
    assert np.abs(raw.vector('hook') - adaptive.vector('hook')).max() > 1e-2   # shaped indeed
