"""The antisway_controller node through the real ROS graph (crane-sim run --commander): the
feedback controller and a user's controller equal their offline runs at the hook, and a
controller that returns NaN stops the run with the reason, the crane not moved by it; another
commander on crane/command stops the node, naming it."""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
from ros_helpers import REPO, Children, Observer, node_argv
from sensor_msgs.msg import JointState

from crane_sim.control.loop import closed_loop, controller_settings
from crane_sim.launcher import LaunchError, run_graph
from crane_sim.model.scenario import load_scenario
from crane_sim.runs.trajectory import trajectory_from_bag

GUST = REPO / 'config' / 'benchmarks' / 'gust_during_slew.yaml'
SHORT = """/**/control_profiles:
  ros__parameters:
    cycle_duration_s: 3.0
    slew:
      start_s: [0.0]
      stop_s: [2.0]
      peak_velocity: [0.2]
/**/crane_dynamics:
  ros__parameters:
    wind:
      gust_start_s: 1.0
"""
USER = '''
import math

import numpy as np

from crane_sim.control.interface import parameter


class Damper:
    """The reference's rates, the slew's plus gain times the tangential sway."""

    def __init__(self, setup):
        self.gain = 1.0

    def command(self, m):
        rates = np.array(m.reference_next.rate)
        rates[0] += self.gain * m.sway[1]
        return rates


class Broken(Damper):
    """Damper until t = 1 s, then NaN."""

    def command(self, m):
        return [math.nan] * 4 if m.t_s >= 1.0 else Damper.command(self, m)


class Gained(Damper):
    """Damper with its gain a parameter of its own: user_controllers.gain."""

    PARAMETERS = (parameter('gain', 1.0, 'rad/s per rad', 'slew rate per rad of sway', 0.0,
                            10.0),)

    def __init__(self, setup):
        self.gain = setup.settings.num('user_controllers.gain')
'''


def files(tmp_path: Path) -> list[Path]:
    short = tmp_path / 'short.yaml'
    short.write_text(SHORT)
    return [GUST, short]


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    folder = tmp_path / 'user'
    folder.mkdir()
    (folder / 'user_controllers.py').write_text(USER)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join(
        [str(folder)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    return folder


NOISY = {'noise.seed': 3, 'noise.sway_std_rad': 1e-3, 'noise.sway_rate_std_rad_per_s': 1e-3,
         'noise.position_std': 1e-4, 'noise.rate_std': 1e-4, 'noise.hook_std_m': 1e-3,
         'delay_periods': 2}


@pytest.mark.parametrize('commander, over', [
    ('feedback', {}), ('user_controllers:Damper', {}), ('feedback', NOISY),
    ('user_controllers:Gained', {'user_controllers.gain': 2.5})])
def test_the_ros_run_of_a_controller_is_its_offline_run(in_domain, tmp_path, user_module,
                                                        commander, over):
    # The node measures from the topics the numbers the offline loop takes from the model's
    # row (float64 all the way) and draws the same seeded noise in the same order, so the runs
    # agree to rounding; the requirement (no noise, no delay) is 1e-9 m at the hook.
    params = files(tmp_path)
    out = tmp_path / 'run'
    result = run_graph(params, out, log=print, commander=commander,
                       controller_overrides=over)
    assert result.steps == 150
    scenario = load_scenario(params)
    offline = closed_loop(scenario, controller_settings(params, {'controller': commander,
                                                                 **over}))
    ros, _ = trajectory_from_bag(out / 'bag')
    assert np.array_equal(ros.t_ns, offline.t_ns)
    assert np.max(np.abs(ros['slew_rate'])) > 0.1             # it moved
    assert np.max(np.abs(ros.vector('hook') - offline.vector('hook'))) < 1e-9


def test_a_controller_returning_nan_stops_the_ros_run_with_the_reason(in_domain, tmp_path,
                                                                      user_module):
    with pytest.raises(LaunchError) as caught:
        run_graph(files(tmp_path), tmp_path / 'run', log=print,
                  commander='user_controllers:Broken', timeout_s=120.0)
    text = str(caught.value)
    assert "the controller failed: controller 'user_controllers:Broken' returned slew " \
           'rate nan at t = 1.000 s' in text, text
    log_path = tmp_path / 'run' / 'logs' / 'antisway_controller.log'
    assert f'(traceback: {log_path})' in text
    log = log_path.read_text()
    assert 'holding: no more commands' in log
    assert 'Traceback (most recent call last)' in log and 'in checked_command' in log


def test_another_commander_stops_the_node_naming_it(ros_env, tmp_path):
    # One commander at a time: a second publisher of crane/command (here the test's own node)
    # is found at the first command, or a simulated second after, and the node stops with
    # exit code 2 naming it. The crane is lockstep: it steps only on the node's commands.
    observer = Observer(ros_env, 'second_commander')
    try:
        observer.node.create_publisher(JointState, 'crane/command', 10)
        args = [a for f in files(tmp_path) for a in ('--params-file', str(f))]
        with Children(ros_env, tmp_path) as kids:
            # wait_for_subscribers 1 (the node, docs/ros.md "Feedback controllers"): without
            # it the crane would publish its initial state once this test's publisher matched,
            # perhaps before the node subscribed, and the node would never command.
            crane = kids.start('dynamics', node_argv('dynamics', *args, '-p', 'lockstep:=true',
                                                     '-p', 'real_time_factor:=0.0',
                                                     '-p', 'wait_for_subscribers:=1'))
            node = kids.start('antisway', node_argv('antisway_controller', *args))
            observer.spin_until(lambda: not node.alive(), timeout=120,
                                what='antisway_controller to stop', children=[crane])
            assert node.wait() == 2, node.output[-3000:]
    finally:
        observer.close()
    # The other publisher by name once discovery has it (it may not have yet: said so).
    said = re.search(r'another commander publishes crane/command \((.*)\): one commander at '
                     r'a time; stopping', node.stderr)
    assert said and said[1] in ('/second_commander', 'a node not yet discovered by name'), \
        node.output[-3000:]
