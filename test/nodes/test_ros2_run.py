"""`ros2 run crane_sim EXE` compatibility, after a real colcon build of the package.

There is no `ros2` command here; `ros2 run` resolves
os.path.join(get_package_prefix(PKG), 'lib', PKG, EXE) with ament_index_python and executes
it, which is exactly what these tests do, in the environment of the built install/setup.bash.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from ros_helpers import Children, Observer, stamp_ns
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from crane_sim import contract

EXECUTABLES = ('dynamics', 'control_profiles', 'recorder', 'replay')
REPO = Path(__file__).resolve().parents[2]
COMPILE_DEADLINE_S = 300.0
"""Deadline of a first step of the installed copy, which compiles the model first, s."""


@pytest.fixture(scope='module')
def install(tmp_path_factory) -> dict[str, str]:
    """colcon build of crane_sim into a temporary folder; the environment of its setup.bash."""
    if shutil.which('colcon') is None:
        pytest.skip('colcon is not installed (requirements-dev.txt: colcon-common-extensions)')
    base = tmp_path_factory.mktemp('colcon')
    build = subprocess.run(
        ['colcon', '--log-base', str(base / 'log'), 'build', '--base-paths', str(REPO),
         '--packages-select', 'crane_sim', '--build-base', str(base / 'build'),
         '--install-base', str(base / 'install')],
        cwd=base, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    venv = os.environ.get('VIRTUAL_ENV', '')
    script = (f'set +u; export AMENT_PREFIX_PATH="{venv}"; '
              f'. "{base}/install/setup.bash"; env -0')
    env_out = subprocess.run(['bash', '-c', script], capture_output=True, check=True,
                             timeout=60).stdout.decode()
    env = dict(item.split('=', 1) for item in env_out.split('\0') if '=' in item)
    env['_install_base'] = str(base / 'install')
    return env


def ros2_run_path(env: dict[str, str], executable: str) -> str:
    """What `ros2 run crane_sim EXECUTABLE` executes, resolved as ros2run does."""
    from ament_index_python.packages import get_package_prefix
    saved = os.environ.get('AMENT_PREFIX_PATH')
    os.environ['AMENT_PREFIX_PATH'] = env['AMENT_PREFIX_PATH']
    try:
        return os.path.join(get_package_prefix('crane_sim'), 'lib', 'crane_sim', executable)
    finally:
        if saved is None:
            del os.environ['AMENT_PREFIX_PATH']
        else:
            os.environ['AMENT_PREFIX_PATH'] = saved


def child_env(install: dict[str, str], ros_env: dict[str, str]) -> dict[str, str]:
    env = dict(install)
    env.pop('_install_base')
    env.update(ROS_DOMAIN_ID=ros_env['ROS_DOMAIN_ID'], ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    return env


def shared_config(install: dict[str, str]) -> Path:
    return Path(install['_install_base']) / 'crane_sim' / 'share' / 'crane_sim' / 'config'


def test_every_executable_resolves_as_ros2_run_does(install):
    for exe in EXECUTABLES:
        path = ros2_run_path(install, exe)
        assert path.startswith(install['_install_base']), path
        assert os.path.isfile(path) and os.access(path, os.X_OK), path
    assert (shared_config(install) / 'paper_cycle.yaml').is_file()


def test_executables_start_and_publish(install, ros_env, tmp_path):
    env = child_env(install, ros_env)
    config = shared_config(install)
    observer = Observer(ros_env)
    joints = observer.subscribe('joint_states', JointState)
    observer.subscribe('crane/command', JointState)
    bag = tmp_path / 'bag'
    try:
        with Children(env, tmp_path) as kids:
            rec = kids.start('recorder', [
                ros2_run_path(install, 'recorder'), '--ros-args', '--params-file',
                str(config / 'recorder.yaml'), '-p', f'output:={bag}'])
            dyn = kids.start('dynamics', [
                ros2_run_path(install, 'dynamics'), '--ros-args', '--params-file',
                str(config / 'paper_cycle.yaml'), '-p', 'rate_hz:=25.0'])
            ctl = kids.start('control', [
                ros2_run_path(install, 'control_profiles'), '--ros-args', '--params-file',
                str(config / 'paper_cycle.yaml')])
            every = [rec, dyn, ctl]
            # The installed copy compiles the model afresh (numba caches by source path):
            # 45 to 88 s of it seen on a loaded machine, hence the deadline.
            observer.spin_until(lambda: len(observer.messages['joint_states']) > 10
                                and len(observer.messages['crane/command']) > 10,
                                timeout=COMPILE_DEADLINE_S,
                                what='joint_states and crane/command', children=every)
            # -p rate_hz:=25.0 over the params file's 50 Hz: a 40 ms step.
            stamps = [stamp_ns(m) for _, m in observer.messages['joint_states']]
            gaps = {b - a for a, b in zip(stamps, stamps[1:])}
            # Multiples of 40 ms, 40 ms itself among them (a message the observer missed on a
            # loaded machine shows as an 80 ms gap, not as a failure of the rate).
            assert min(gaps) == 40_000_000 and all(g % 40_000_000 == 0 for g in gaps), gaps
            observer.spin_until(lambda: 'recorder' in observer.node.get_node_names(),
                                what='the recorder', children=every)
            assert joints.get_publisher_count() == 1
        assert (bag / 'metadata.yaml').is_file()
        observer.messages.clear()
        with Children(env, tmp_path) as kids:
            # The bag spans a second or so of simulation time: loop it, so the observer's
            # discovery of the replay's publishers, however slow, does not decide the test.
            replay = kids.start('replay', [
                ros2_run_path(install, 'replay'), '--ros-args', '--params-file',
                str(config / 'replay.yaml'), '-p', f'bag:={bag}', '-p', 'loop:=true',
                '-p', 'exit_when_done:=false'])
            observer.spin_until(lambda: len(observer.messages['joint_states']) > 5,
                                what='replayed joint_states', children=[replay])
    finally:
        observer.close()


def test_p_refuses_an_integer_for_a_double(install, ros_env, tmp_path):
    with Children(child_env(install, ros_env), tmp_path) as kids:
        dyn = kids.start('dynamics', [ros2_run_path(install, 'dynamics'), '--ros-args',
                                      '-p', 'rate_hz:=25'])
        assert dyn.wait() == 2
    assert 'rate_hz' in dyn.stderr and 'write a double' in dyn.stderr
    assert 'Traceback' not in dyn.stderr


def test_two_cranes_under_two_namespaces_without_crosstalk(install, ros_env, tmp_path):
    env = child_env(install, ros_env)
    config = shared_config(install) / 'paper_cycle.yaml'
    observer = Observer(ros_env)
    for ns in ('crane1', 'crane2'):
        observer.subscribe(f'/{ns}/joint_states', JointState)
        observer.subscribe(f'/{ns}/crane/command', JointState)
        observer.subscribe(f'/{ns}/clock', Clock)
    observer.subscribe('/clock', Clock)
    try:
        with Children(env, tmp_path) as kids:
            every = []
            for ns, rate in (('crane1', '50.0'), ('crane2', '25.0')):
                remap = ['-r', f'__ns:=/{ns}', '-r', '/clock:=clock']
                every.append(kids.start(f'dyn_{ns}', [
                    ros2_run_path(install, 'dynamics'), '--ros-args', '--params-file',
                    str(config), *remap, '-p', f'rate_hz:={rate}',
                    '-p', f'frame_prefix:={ns}/']))   # the two cranes share /tf
                every.append(kids.start(f'ctl_{ns}', [
                    ros2_run_path(install, 'control_profiles'), '--ros-args', '--params-file',
                    str(config), *remap]))
            observer.spin_until(
                lambda: all(len(observer.messages[f'/{ns}/{t}']) > 20
                            for ns in ('crane1', 'crane2')
                            for t in ('joint_states', 'crane/command')),
                timeout=COMPILE_DEADLINE_S, what='both cranes', children=every)
            graph = observer.node
            for ns in ('crane1', 'crane2'):
                for topic in ('joint_states', 'crane/command', 'clock'):
                    infos = graph.get_publishers_info_by_topic(f'/{ns}/{topic}')
                    assert {i.node_namespace for i in infos} == {f'/{ns}'}, (ns, topic)
                    assert len(infos) == 1
            assert graph.get_publishers_info_by_topic('/clock') == []
            assert graph.get_publishers_info_by_topic('/crane/command') == []
    finally:
        observer.close()
    assert not observer.messages['/clock']
    for ns, step in (('crane1', 20_000_000), ('crane2', 40_000_000)):
        stamps = [stamp_ns(m) for _, m in observer.messages[f'/{ns}/joint_states']]
        gaps = {b - a for a, b in zip(stamps, stamps[1:])}
        assert min(gaps) == step and all(g % step == 0 for g in gaps), (ns, gaps)
        # Each controller ticks on its own crane's clock: a command one controller period
        # (20 ms) after a step of its crane, so crane2's commands sit at 20 ms + k 40 ms; a
        # tick on crane1's clock would show as a command on the 40 ms grid itself. (Checked
        # on the grid, not against the clock messages seen here: the observer may miss one.)
        commands = [stamp_ns(m) for _, m in observer.messages[f'/{ns}/crane/command']]
        odd = [c for c in commands if (c - 20_000_000) % step]
        assert not odd, (ns, odd[:5], commands[:5])
        names = {tuple(m.name) for _, m in observer.messages[f'/{ns}/crane/command']}
        assert names == {tuple(contract.COMMAND_JOINTS)}
