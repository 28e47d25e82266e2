"""control_profiles in a process of its own; and the lockstep graph against the offline run."""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from ros_helpers import PAPER, Children, Observer, node_argv, stamp_ns
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from crane_sim import contract
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import actuator_state
from crane_sim.model.schema import CONTROL_NODE, DYNAMICS_NODE
from crane_sim.model.system import simulate
from crane_sim.nodes import conversions
from crane_sim.params_file import node_parameters, read_params_files

NS = 1_000_000_000
STEP_NS = 20_000_000


@pytest.fixture
def observer(ros_env):
    obs = Observer(ros_env)
    yield obs
    obs.close()


def cycle_of(path) -> DutyCycle:
    return DutyCycle.from_parameters(node_parameters(read_params_files([path]), CONTROL_NODE))


class FakeCrane:
    """Publishes `clock` like a lockstep crane and waits for the command of each tick."""

    def __init__(self, observer: Observer, controller) -> None:
        self.observer, self.controller = observer, controller
        self.pub = observer.node.create_publisher(Clock, 'clock', 100)
        observer.subscribe('crane/command', JointState)
        observer.spin_until(lambda: self.pub.get_subscription_count() > 0, what='clock match',
                            children=[controller])

    def tick(self, t_ns: int) -> JointState:
        """Publish clock t_ns (again every 50 ms) until the command stamped t_ns + period."""
        seen = len(self.observer.messages['crane/command'])
        msg = conversions.build(Clock, {'clock': contract.stamp(t_ns)})

        def answered():
            # The command for this tick is stamped one period later (late answers to a clock
            # repeated for an earlier tick are not).
            new = [m for _, m in self.observer.messages['crane/command'][seen:]
                   if stamp_ns(m) == t_ns + STEP_NS]
            if not new:
                self.pub.publish(msg)   # the first one may precede the command's match
                return None
            return new[-1]
        # spin_until polls every 50 ms; a re-published clock is answered again (the contract).
        return self.observer.spin_until(answered, what=f'command after {t_ns} ns',
                                        children=[self.controller])


def test_commands_are_the_cycle_rates_at_the_next_tick(ros_env, tmp_path, observer):
    cycle = cycle_of(PAPER)
    with Children(ros_env, tmp_path) as kids:
        controller = kids.start('control', node_argv('control_profiles', '--params-file',
                                                     str(PAPER)))
        crane = FakeCrane(observer, controller)
        ticks = [k * STEP_NS for k in range(30)] + [int(9.96 * NS), int(9.98 * NS),
                                                   int(10.0 * NS), int(10.2 * NS)]
        for t in ticks:
            cmd = crane.tick(t)
            assert stamp_ns(cmd) == t + STEP_NS
            assert list(cmd.name) == list(contract.COMMAND_JOINTS)
            _, rates, _ = actuator_state(cycle, (0.0,) * 4, (t + STEP_NS) / NS)
            assert list(cmd.velocity) == pytest.approx(list(rates), abs=1e-15), t
        # The clock going back (the crane was reset) restarts the cycle there.
        cmd = crane.tick(0)
        assert stamp_ns(cmd) == STEP_NS
        assert cmd.velocity[0] == pytest.approx(0.2 * 0.02 / 0.5)
        # A clock again at the same time is answered again with the same command.
        n = len(observer.messages['crane/command'])
        crane.pub.publish(conversions.build(Clock, {'clock': contract.stamp(0)}))
        observer.spin_until(lambda: len(observer.messages['crane/command']) > n,
                            what='repeated command', children=[controller])
        assert stamp_ns(observer.last('crane/command')) == STEP_NS


def test_commands_ahead_are_sent_once_each_before_their_tick(ros_env, tmp_path, observer):
    """commands_ahead 2: the first tick sends the commands of the next three ticks, every
    later tick one more; the same stamps and rates as without (the cycle at each stamp)."""
    cycle = cycle_of(PAPER)
    with Children(ros_env, tmp_path) as kids:
        controller = kids.start('control', node_argv('control_profiles', '--params-file',
                                                     str(PAPER), '-p', 'commands_ahead:=2'))
        crane = FakeCrane(observer, controller)
        crane.tick(0)   # publishes the clock until the first command is heard
        observer.spin_until(lambda: {STEP_NS, 2 * STEP_NS, 3 * STEP_NS} <= {
            stamp_ns(m) for _, m in observer.messages['crane/command']},
            what='the first three commands', children=[controller])
        for k in range(1, 6):
            crane.pub.publish(conversions.build(Clock, {'clock': contract.stamp(k * STEP_NS)}))
            observer.spin_until(lambda k=k: (k + 3) * STEP_NS in {
                stamp_ns(m) for _, m in observer.messages['crane/command']},
                what=f'the command after tick {k}', children=[controller])
        # Answers to the clock of t = 0 repeated before the first command was heard resend the
        # first three; every later command is sent once, on the tick commands_ahead before.
        later = [stamp_ns(m) for _, m in observer.messages['crane/command']
                 if stamp_ns(m) > 3 * STEP_NS]
        assert later == [(k + 3) * STEP_NS for k in range(1, 6)]
        for _, m in observer.messages['crane/command']:
            _, rates, _ = actuator_state(cycle, (0.0,) * 4, stamp_ns(m) / NS)
            assert list(m.velocity) == pytest.approx(list(rates), abs=1e-15)


@pytest.mark.parametrize('repeat', [True, False])
def test_repeat_starts_the_cycle_again(ros_env, tmp_path, observer, repeat):
    params = tmp_path / 'cycle.yaml'
    params.write_text(
        '/**/control_profiles:\n  ros__parameters:\n    cycle_duration_s: 2.0\n'
        f'    repeat: {str(repeat).lower()}\n'
        '    slew: {start_s: [0.0], stop_s: [1.5], peak_velocity: [0.2]}\n')
    with Children(ros_env, tmp_path) as kids:
        controller = kids.start('control', node_argv('control_profiles', '--params-file',
                                                     str(params)))
        crane = FakeCrane(observer, controller)
        first = crane.tick(0).velocity[0]
        assert first == pytest.approx(0.2 * 0.02 / 0.5)
        after_end = crane.tick(2 * NS).velocity[0]   # the command for t = 2.02 s
        assert after_end == (pytest.approx(first) if repeat else 0.0)


def test_bad_cycle_file_stops_the_node_with_a_clear_error(ros_env, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/control_profiles:\n  ros__parameters:\n'
                   '    slew: {start_s: [0.0, 5.0], stop_s: [2.0], peak_velocity: [0.1]}\n')
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('control', node_argv('control_profiles', '--params-file', str(bad)))
        assert node.wait() == 2
    assert 'Traceback' not in node.stderr
    assert 'slew.start_s' in node.stderr and '2, 1, 1 elements' in node.stderr


@pytest.mark.parametrize('case, reason', [
    ('particle', "load.model = 'particle' sways in one mode"),
    ('no crane', 'no crane_dynamics section'),
])
def test_a_shaper_the_load_cannot_take_stops_the_node_with_the_reason(ros_env, tmp_path,
                                                                       case, reason):
    """zvd2 needs the rigid body's two modes; any shaper needs the crane's parameters."""
    if case == 'particle':
        extra = tmp_path / 'particle.yaml'
        extra.write_text('/**/crane_dynamics:\n  ros__parameters:\n    load: {model: particle}\n')
        argv = ['--params-file', str(PAPER), '--params-file', str(extra), '-p', 'shaper:=zvd2']
    else:
        extra = tmp_path / 'cycle.yaml'
        extra.write_text('/**/control_profiles:\n  ros__parameters:\n    shaper: zvd\n')
        argv = ['--params-file', str(extra)]
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('control', node_argv('control_profiles', *argv))
        assert node.wait() == 2
    assert 'Traceback' not in node.stderr
    assert 'parameter shaper = ' in node.stderr and reason in node.stderr


@pytest.mark.parametrize('executor, ahead', [('single_threaded', 0), ('events', 0),
                                             ('single_threaded', 1), ('events', 2)])
def test_lockstep_through_ros_equals_the_offline_run(ros_env, tmp_path, observer, executor,
                                                     ahead):
    """The paper's cycle through the real graph, as fast as it goes, against simulate(): with
    either executor (both nodes), the commands on the tick before their stamp or ahead."""
    hook = observer.subscribe('load/hook', PointStamped, depth=5000)
    observer.subscribe('diagnostics', DiagnosticArray, depth=100)
    with Children(ros_env, tmp_path) as kids:
        dyn = kids.start('dynamics', node_argv(
            'dynamics', '--params-file', str(PAPER), '-p', 'lockstep:=true',
            '-p', 'real_time_factor:=0.0', '-p', 'stop_at_s:=50.0', '-p',
            f'executor:={executor}'))
        # The crane waits for its first command: start the controller once we listen.
        observer.spin_until(lambda: hook.get_publisher_count() > 0, what='load/hook match',
                            children=[dyn])
        ctl = kids.start('control', node_argv('control_profiles', '--params-file', str(PAPER),
                                              '-p', f'executor:={executor}',
                                              '-p', f'commands_ahead:={ahead}'))

        def at_the_end() -> bool:
            last = observer.last('diagnostics')
            return last is not None and 'stop_at_s' in last.status[0].message
        observer.spin_until(at_the_end, timeout=120, what='the end of the cycle',
                            children=[dyn, ctl])
        expected = 2501
        observer.spin_until(lambda: len(observer.messages['load/hook']) >= expected,
                            what='every hook message', children=[dyn, ctl])
    hooks = {stamp_ns(m): (m.point.x, m.point.y, m.point.z)
             for _, m in observer.messages['load/hook']}
    sections = read_params_files([PAPER])
    params = DynamicsParams.from_parameters(node_parameters(sections, DYNAMICS_NODE))
    cycle = DutyCycle.from_parameters(node_parameters(sections, CONTROL_NODE))
    deviations = {}
    for method in ('fixed_step', 'adaptive'):
        run = simulate(params, cycle, method=method)
        assert sorted(hooks) == [int(t) for t in run.t_ns]
        ros = np.array([hooks[int(t)] for t in run.t_ns])
        deviations[method] = float(np.max(np.linalg.norm(ros - run.vector('hook'), axis=1)))
    print(f'hook deviation ROS vs offline: {deviations}')
    assert deviations['fixed_step'] < 1e-9      # the same arithmetic: rounding only
    assert deviations['adaptive'] < 1e-3        # the target: under 1 mm
