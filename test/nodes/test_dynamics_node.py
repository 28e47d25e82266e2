"""crane_dynamics in a process of its own, observed from this one over loopback DDS."""
from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from faulty_dynamics import FAULTS
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_helpers import PAPER, Children, Observer, diag_level, diag_values, node_argv, stamp_ns
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from crane_sim import contract
from crane_sim.description.urdf import crane_description
from crane_sim.model.scenario import load_scenario
from crane_sim.nodes import conversions

try:
    from tf2_msgs.msg import TFMessage
except ImportError:  # the node runs without it; /tf is then not checked
    TFMessage = None

NS = 1_000_000_000
STEP_NS = 20_000_000  # rate_hz 50 in config/paper_cycle.yaml


@pytest.fixture
def observer(ros_env):
    obs = Observer(ros_env)
    yield obs
    obs.close()


def dynamics(*ros_args: str) -> list[str]:
    return node_argv('dynamics', '--params-file', str(PAPER), *ros_args)


def command(**rates: float) -> JointState:
    return conversions.build(JointState, {'name': list(rates),
                                          'velocity': [float(v) for v in rates.values()]})


def test_every_contract_topic_with_types_rates_and_stamps(ros_env, tmp_path, observer):
    topics = [(t.name, conversions.msg_class(t.msgtype)) for t in contract.STATE_TOPICS]
    topics += [('clock', Clock), ('diagnostics', DiagnosticArray)]
    if TFMessage is not None:
        topics.append(('/tf', TFMessage))
    for name, cls in topics:
        observer.subscribe(name, cls)
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('dynamics', dynamics('-p', 'real_time_factor:=1.0'))
        n = 60  # 1.2 s of simulation at 50 Hz, paced to the wall clock
        observer.spin_until(
            lambda: all(len(observer.messages[name]) >= n for name, _ in topics if
                        name != 'diagnostics') and observer.messages['diagnostics'],
            what='every topic', children=[node])
        # The types offered on the graph are the contract's.
        graph = dict(observer.node.get_topic_names_and_types())
        for t in contract.STATE_TOPICS + (contract.CLOCK, contract.DIAGNOSTICS):
            assert graph['/' + t.name] == [t.msgtype]
        if TFMessage is not None:
            assert graph['/tf'] == ['tf2_msgs/msg/TFMessage']
        else:
            assert '/tf' not in graph
        assert node.alive()

    clock = [stamp_ns(m) for _, m in observer.messages['clock']]
    assert clock[:n] == [clock[0] + k * STEP_NS for k in range(n)]
    # Every state topic is stamped with simulation time, on the step grid, frame world.
    for name, _ in topics:
        if name in ('clock', 'diagnostics'):
            continue
        msgs = [m for _, m in observer.messages[name]]
        if name == 'markers':
            stamps = [stamp_ns(m.markers[0]) for m in msgs]
            frames = {mk.header.frame_id for m in msgs for mk in m.markers}
        elif name == '/tf':
            stamps = [stamp_ns(m.transforms[0]) for m in msgs]
            frames = {tr.header.frame_id for m in msgs for tr in m.transforms
                      if tr.child_frame_id == 'load'}
            # /tf: the moving joints (the fixed ones are on /tf_static), and the load.
            moving = {j.child for j in crane_description(load_scenario([PAPER]).dynamics).joints
                      if j.kind != 'fixed'}
            assert {tr.child_frame_id for tr in msgs[0].transforms} == moving | {'load'}
        else:
            stamps = [stamp_ns(m) for m in msgs]
            frames = {m.header.frame_id for m in msgs}
        assert frames == {'world'}, name
        assert all(s % STEP_NS == 0 for s in stamps), name
        assert all(b - a == STEP_NS for a, b in zip(stamps, stamps[1:])), name
    # Rates: paced at real_time_factor 1, 50 messages per wall second.
    wall = [w for w, _ in observer.messages['joint_states']]
    rate = (len(wall) - 1) / (wall[-1] - wall[0])
    assert 40.0 < rate < 60.0, rate
    joints = observer.last('joint_states')
    assert list(joints.name) == list(contract.JOINT_NAMES)
    assert len(joints.position) == len(joints.velocity) == len(contract.JOINT_NAMES)
    assert observer.last('load/odom').child_frame_id == 'load'
    assert len(observer.last('markers').markers) == 4 + 2   # + the outriggers' lines and p
    values = diag_values(observer.last('diagnostics'))
    for key in ('achieved_rate_hz', 'real_time_factor', 'step_cost_ms_mean', 'energy_j',
                'limits_reached', 'state'):
        assert key in values
    assert observer.last('diagnostics').status[0].level == bytes([contract.DIAGNOSTIC_OK])


def test_fixed_joints_on_tf_static_once_latched(ros_env, tmp_path, observer):
    # As robot_state_publisher: every fixed joint of the URDF the crane publishes, once, on
    # /tf_static (transient local, reliable, depth 1), which a subscriber that joins late gets.
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from crane_sim.description.urdf import CraneDescription
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    descriptions: list = []
    observer.node.create_subscription(String, 'robot_description', descriptions.append, latched)
    observer.subscribe('/tf', TFMessage)
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('dynamics', dynamics('-p', 'real_time_factor:=1.0'))
        observer.spin_until(lambda: descriptions, what='robot_description', children=[node])
        observer.spin_until(lambda: observer.node.count_publishers('/tf_static'),
                            what='the /tf_static publisher', children=[node])
        (offer,) = observer.node.get_publishers_info_by_topic('/tf_static')
        assert offer.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        statics: list = []
        observer.node.create_subscription(TFMessage, '/tf_static', statics.append, latched)
        observer.spin_until(lambda: statics, what='/tf_static, late', children=[node])
        observer.spin_until(lambda: len(observer.messages['/tf']) > 5, what='/tf',
                            children=[node])
        assert len(statics) == 1   # once
    urdf = CraneDescription.from_urdf(descriptions[-1].data)
    fixed = {(j.parent, j.child) for j in urdf.joints if j.kind == 'fixed'}
    assert fixed and {(tr.header.frame_id, tr.child_frame_id)
                      for tr in statics[0].transforms} == fixed
    assert not fixed & {(tr.header.frame_id, tr.child_frame_id)
                        for tr in observer.last('/tf').transforms}


def start_commanded_crane(kids: Children, observer: Observer, pub: Any,
                          argv: list[str] | None = None) -> Any:
    """A paced crane with 10 Hz diagnostics, publishing, and listening to pub's commands."""
    node = kids.start('dynamics', (argv or dynamics()) + [
        '-p', 'real_time_factor:=1.0', '-p', 'diagnostics_rate_hz:=10.0'])
    observer.spin_until(lambda: observer.last('joint_states'), what='joint_states',
                        children=[node])
    observer.spin_until(lambda: pub.get_subscription_count() > 0, what='command match')
    return node


def _slew_rate(observer: Observer) -> float:
    return observer.last('joint_states').velocity[0]


def test_bad_commands_refused_and_last_good_held(ros_env, tmp_path, observer):
    observer.subscribe('joint_states', JointState, depth=10)
    observer.subscribe('diagnostics', DiagnosticArray, depth=10)
    pub = observer.node.create_publisher(JointState, 'crane/command', 10)
    with Children(ros_env, tmp_path) as kids:
        node = start_commanded_crane(kids, observer, pub)
        pub.publish(command(slew=0.1, winch=0.0))
        observer.spin_until(lambda: abs(_slew_rate(observer) - 0.1) < 1e-12,
                            what='the good command in force', children=[node])
        bad = [command(boom_angle=0.1),                                    # unknown joint
               command(slew=math.nan),                                     # NaN
               command(slew=math.inf),                                     # infinity
               conversions.build(JointState, {'name': ['slew', 'winch'], 'velocity': [0.3]}),
               command(winch=-5.0),                          # beyond max_rate.winch_m_per_s 1
               command(slew=0.1, luff_cylinder=0.25)]        # beyond 0.2 m/s
        for msg in bad:
            pub.publish(msg)
        observer.spin_until(
            lambda: diag_values(observer.last('diagnostics')).get('commands_rejected') == '6',
            what='six rejections', children=[node])
        count = len(observer.messages['joint_states'])
        observer.spin_until(lambda: len(observer.messages['joint_states']) > count + 10,
                            what='more steps', children=[node])
        assert all(abs(m.velocity[0] - 0.1) < 1e-12
                   for _, m in observer.messages['joint_states'][count:])
        assert node.alive()
    log = node.output
    assert "unknown joint 'boom_angle'" in log
    assert 'nan' in log and 'inf' in log
    assert '2 names but 1 velocities' in log
    assert ("command velocity of 'winch' is -5.0 m/s, beyond the largest rate of the actuator; "
            'allowed: |v| <= 1 m/s (max_rate.winch_m_per_s)') in log
    assert "'luff_cylinder' is 0.25 m/s" in log and 'max_rate.luff_cylinder_m_per_s' in log
    assert 'the last good command stays in force' in log


def test_a_command_beyond_max_accel_ramps_at_the_limit(ros_env, tmp_path, observer):
    """The issue's command: slew 0 to 0.27 rad/s within one 20 ms step (13.5 rad/s^2). The
    drive ramps at max_accel.slew_rad_per_s2 = 1 rad/s^2 (0.02 rad/s a step: 13 limited steps,
    then 0.27), the diagnostics count them, and the log warns once (they take 0.26 s)."""
    observer.subscribe('joint_states', JointState, depth=1000)
    observer.subscribe('diagnostics', DiagnosticArray, depth=100)
    pub = observer.node.create_publisher(JointState, 'crane/command', 10)
    with Children(ros_env, tmp_path) as kids:
        node = start_commanded_crane(kids, observer, pub)
        count = len(observer.messages['joint_states'])
        pub.publish(command(slew=0.27))
        observer.spin_until(lambda: abs(_slew_rate(observer) - 0.27) < 1e-12,
                            what='the slew at 0.27 rad/s', children=[node])
        observer.spin_until(
            lambda: diag_values(observer.last('diagnostics')).get('commands_limited') == '13',
            what='13 limited steps in diagnostics', children=[node])
    rates = [m.velocity[0] for _, m in observer.messages['joint_states'][count:]]
    ramp = [r for r in rates if 1e-12 < r < 0.27 - 1e-12]
    assert ramp == pytest.approx([0.02 * k for k in range(1, 14)], abs=1e-12)
    assert max(b - a for a, b in zip(rates, rates[1:])) <= 0.02 + 1e-12
    warnings = [line for line in node.output.splitlines()
                if 'beyond max_accel.slew_rad_per_s2 = 1 rad/s^2: the drive ramps' in line]
    assert len(warnings) == 1, warnings
    assert 'asks slew for 0.27 rad/s from 0 rad/s within 0.02 s (13.5 rad/s^2)' in warnings[0]


def test_pause_and_reset(ros_env, tmp_path, observer):
    observer.subscribe('clock', Clock, depth=100)
    observer.subscribe('diagnostics', DiagnosticArray, depth=10)
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('dynamics', dynamics('-p', 'real_time_factor:=2.0',
                                               '-p', 'diagnostics_rate_hz:=20.0'))
        observer.spin_until(lambda: len(observer.messages['clock']) > 20, what='clock',
                            children=[node])
        reply = observer.call(SetBool, '/crane_dynamics/pause', SetBool.Request(data=True))
        assert reply.success, reply.message
        # Paused: diagnostics keep coming (on the wall clock), simulation time stands still.
        observer.spin_until(lambda: diag_values(observer.last('diagnostics')).get('state')
                            == 'paused', what='paused state', children=[node])
        held = observer.last('clock')
        n_diag = len(observer.messages['diagnostics'])
        observer.spin_until(lambda: len(observer.messages['diagnostics']) >= n_diag + 3,
                            what='diagnostics while paused', children=[node])
        assert stamp_ns(observer.last('clock')) == stamp_ns(held)
        paused_at = diag_values(observer.last('diagnostics'))['sim_time_s']
        assert float(paused_at) == pytest.approx(stamp_ns(held) / NS)

        reply = observer.call(SetBool, '/crane_dynamics/pause', SetBool.Request(data=False))
        assert reply.success
        observer.spin_until(lambda: stamp_ns(observer.last('clock')) > stamp_ns(held) + STEP_NS,
                            what='running again', children=[node])

        before = len(observer.messages['clock'])
        reply = observer.call(Trigger, '/crane_dynamics/reset', Trigger.Request())
        assert reply.success and 't = 0' in reply.message
        observer.spin_until(
            lambda: any(stamp_ns(m) < 5 * STEP_NS for _, m in observer.messages['clock'][before:]),
            what='clock back at 0', children=[node])
        assert node.alive()


def test_runtime_parameters_validated(ros_env, tmp_path, observer):
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('dynamics', dynamics('-p', 'real_time_factor:=1.0'))

        def set_(name: str, value: object):
            param = Parameter(name, value=value).to_parameter_msg()
            req = SetParameters.Request(parameters=[param])
            return observer.call(SetParameters, '/crane_dynamics/set_parameters', req).results[0]

        refused = set_('real_time_factor', -1.0)
        assert not refused.successful
        assert 'real_time_factor' in refused.reason and '-1.0' in refused.reason
        refused = set_('rope.model', 'chain')
        assert not refused.successful and "'elastic', 'rigid'" in refused.reason
        refused = set_('rope.stiffness_n_per_m', 2.0e5)
        assert not refused.successful and 'needs a reset' in refused.reason
        assert set_('real_time_factor', 3.0).successful   # takes effect at once
        reply = observer.call(SetBool, '/crane_dynamics/pause', SetBool.Request(data=True))
        assert reply.success
        assert set_('rope.stiffness_n_per_m', 2.0e5).successful   # while paused
        reply = observer.call(Trigger, '/crane_dynamics/reset', Trigger.Request())
        assert reply.success and 'applied rope.stiffness_n_per_m' in reply.message
        # Sets that pass every range but from which the model cannot start (what ~/reset would
        # build fails: a singular inertia of a 1e-200 m box; an integer overflow of the step of
        # a 1e-300 Hz rate) are refused when set, with the reason; ~/reset still works.
        assert observer.call(SetBool, '/crane_dynamics/pause', SetBool.Request(data=True)).success
        for name, value in [('load.size_m', [1e-200, 1e-200, 1e-200]), ('rate_hz', 1e-300)]:
            refused = set_(name, value)
            assert not refused.successful and name in refused.reason, (name, refused.reason)
        refused = set_('max_rate.winch_m_per_s', -1.0)
        assert not refused.successful and 'max_rate.winch_m_per_s' in refused.reason
        assert 'm/s' in refused.reason and 'allowed' in refused.reason
        assert set_('lockstep_warn_after_s', 2.0).successful   # node-only: at once
        reply = observer.call(Trigger, '/crane_dynamics/reset', Trigger.Request())
        assert reply.success and 'applied' not in reply.message
        assert node.alive()
    assert 'takes effect at the next ~/reset' in node.output


def test_the_node_survives_every_failure_class(ros_env, tmp_path, observer):
    """Each numerical failure inside a step (FAULTS, injected into the model: see
    faulty_dynamics.py) is a model failure: ERROR with the reason, the node up, ~/reset
    brings it back."""
    observer.subscribe('diagnostics', DiagnosticArray, depth=100)
    observer.subscribe('joint_states', JointState, depth=1000)
    pub = observer.node.create_publisher(JointState, 'crane/command', 10)
    faulty = [sys.executable, str(Path(__file__).with_name('faulty_dynamics.py')),
              '--ros-args', '--params-file', str(PAPER)]
    with Children(ros_env, tmp_path) as kids:
        node = start_commanded_crane(kids, observer, pub, faulty)
        for rate, text in FAULTS.items():
            pub.publish(command(telescope=rate))
            observer.spin_until(lambda: diag_level(observer.last('diagnostics'))
                                == contract.DIAGNOSTIC_ERROR, what=f'ERROR on {text}',
                                children=[node])
            status = observer.last('diagnostics').status[0]
            assert text in status.message and 'Traceback' not in status.message, status.message
            assert '\n' not in status.message
            # Command zero, see the node hold it (diagnostics go on while failed), reset.
            received = int(float(diag_values(observer.last('diagnostics'))['commands_received']))
            pub.publish(command(telescope=0.0))
            observer.spin_until(lambda n=received: int(float(diag_values(observer.last(
                'diagnostics'))['commands_received'])) > n, what='the zero command',
                children=[node])
            reply = observer.call(Trigger, '/crane_dynamics/reset', Trigger.Request())
            assert reply.success, reply.message
            count = len(observer.messages['joint_states'])
            observer.spin_until(lambda n=count: len(observer.messages['joint_states']) > n + 5,
                                what=f'running after reset from {text}', children=[node])
            assert diag_level(observer.last('diagnostics')) != contract.DIAGNOSTIC_ERROR
        assert node.alive()
    log = node.output
    assert 'Traceback' not in log
    assert log.count('model failure: ') == len(FAULTS), log


def test_a_lockstep_crane_without_commands_warns(ros_env, tmp_path, observer):
    observer.subscribe('diagnostics', DiagnosticArray, depth=100)
    observer.subscribe('clock', Clock, depth=100)
    pub = observer.node.create_publisher(JointState, 'crane/command', 10)
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('dynamics', dynamics('-p', 'lockstep:=true', '-p',
                                               'lockstep_warn_after_s:=1.0', '-p',
                                               'diagnostics_rate_hz:=10.0'))
        observer.spin_until(lambda: diag_level(observer.last('diagnostics'))
                            == contract.DIAGNOSTIC_WARN, what='WARN', children=[node])
        status = observer.last('diagnostics').status[0]
        assert status.message.startswith('waiting ')
        assert 'ms at t = 0.000 s for crane/command' in status.message
        assert 'lockstep_warn_after_s = 1 s' in status.message
        values = diag_values(observer.last('diagnostics'))
        assert values['state'] == 'waiting for command'
        assert float(values['command_wait_s']) > 1.0
        assert float(status.message.split()[1]) >= 1000.0   # 'waiting N ms'
        # A command: the crane steps, and the warning is gone.
        observer.spin_until(lambda: pub.get_subscription_count() > 0, what='command match')
        msg = command(slew=0.0)
        msg.header.stamp.nanosec = STEP_NS
        pub.publish(msg)
        observer.spin_until(lambda: any(stamp_ns(m) == STEP_NS
                                        for _, m in observer.messages['clock']),
                            what='the step', children=[node])
        n = len(observer.messages['diagnostics'])
        observer.spin_until(lambda: len(observer.messages['diagnostics']) > n, what='diagnostics',
                            children=[node])
        assert any(m.status[0].level[0] == contract.DIAGNOSTIC_OK
                   for _, m in observer.messages['diagnostics'][n - 1:])
        assert node.alive()


@pytest.mark.parametrize('yaml_text, expect', [
    ('rope:\n      stiffness_n_per_m: -5.0\n', ['rope.stiffness_n_per_m', '-5.0', 'N/m', '(0, ']),
    ('rate_hz: 50\n', ['rate_hz', '50', 'write a double']),
    ('rope:\n      stiffnes_n_per_m: 1.0\n', ['unknown parameter rope.stiffnes_n_per_m']),
])
def test_bad_parameter_file_stops_the_node_with_a_clear_error(ros_env, tmp_path, yaml_text,
                                                              expect):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/crane_dynamics:\n  ros__parameters:\n    ' + yaml_text)
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('dynamics', dynamics('--params-file', str(bad)))
        assert node.wait() == 2
    err = node.stderr
    assert 'Traceback' not in err
    assert err.startswith('error: crane_dynamics') or 'error: parameter' in err, err
    for text in expect:
        assert text in err, err


def test_model_failure_keeps_the_node_up_and_reporting(ros_env, tmp_path, observer):
    observer.subscribe('diagnostics', DiagnosticArray, depth=10)
    observer.subscribe('joint_states', JointState, depth=1000)
    pub = observer.node.create_publisher(JointState, 'crane/command', 10)
    with Children(ros_env, tmp_path) as kids:
        node = start_commanded_crane(kids, observer, pub)
        pub.publish(command(winch=-0.9))   # hauls the rope in past its 0.30 m limit
        observer.spin_until(lambda: diag_level(observer.last('diagnostics'))
                            == contract.DIAGNOSTIC_ERROR, what='ERROR',
                            children=[node])
        status = observer.last('diagnostics').status[0]
        assert 'winch' in status.message and 'past its limit' in status.message
        # No more state once failed, but diagnostics keep coming and the node is up.
        count = len(observer.messages['joint_states'])
        n_diag = len(observer.messages['diagnostics'])
        observer.spin_until(lambda: len(observer.messages['diagnostics']) >= n_diag + 3,
                            what='diagnostics after the failure', children=[node])
        assert len(observer.messages['joint_states']) == count
        last = observer.last('joint_states')
        assert last.position[4] >= 0.30 - 1e-9 and all(map(math.isfinite, last.position))
        reply = observer.call(SetBool, '/crane_dynamics/pause', SetBool.Request(data=False))
        assert not reply.success and 'reset' in reply.message
        # ~/reset brings it back (the bad command is still the latest: command zero first).
        pub.publish(command(winch=0.0))
        reply = observer.call(Trigger, '/crane_dynamics/reset', Trigger.Request())
        assert reply.success
        observer.spin_until(lambda: len(observer.messages['joint_states']) > count + 5,
                            what='running after reset', children=[node])
        assert node.alive()
    assert 'model failure: winch commanded' in node.output and 'past its limit' in node.output


def test_runs_without_tf2_msgs(ros_env, tmp_path, observer):
    """PyPI has no tf2_msgs wheel: where it does not import, the node runs without /tf."""
    hide = tmp_path / 'hide' / 'tf2_msgs'
    hide.mkdir(parents=True)
    (hide / '__init__.py').write_text("raise ImportError('tf2_msgs hidden by the test')\n")
    env = dict(ros_env, PYTHONPATH=f'{hide.parent}:{ros_env.get("PYTHONPATH", "")}')
    observer.subscribe('joint_states', JointState, depth=10)
    with Children(env, tmp_path) as kids:
        node = kids.start('dynamics', dynamics('-p', 'real_time_factor:=1.0'))
        observer.spin_until(lambda: len(observer.messages['joint_states']) > 5,
                            what='joint_states', children=[node])
        assert '/tf' not in dict(observer.node.get_topic_names_and_types())
    assert 'tf2_msgs does not import here: /tf is not broadcast' in node.output


def test_paced_lockstep_reports_the_pacing_wait_apart_from_the_command_wait(
        ros_env, tmp_path, observer):
    # A lockstep crane paced at real time with control_profiles answering every clock: the
    # command is there within a few ms of the clock, and the rest of each 20 ms period is the
    # pace's wait (issue 26: it was reported as 18.49 ms a step waiting for crane/command).
    observer.subscribe('diagnostics', DiagnosticArray, depth=100)
    with Children(ros_env, tmp_path) as kids:
        crane = kids.start('dynamics', dynamics('-p', 'lockstep:=true', '-p',
                                                'real_time_factor:=1.0', '-p',
                                                'diagnostics_rate_hz:=2.0'))
        profiles = kids.start('profiles', node_argv('control_profiles', '--params-file',
                                                    str(PAPER)))

        def stepping() -> Any:
            last = observer.last('diagnostics')
            values = diag_values(last) if last else {}
            # A window of steps well after the start (the first has the commander's start).
            return (values.get('state') == 'stepping' and float(values['sim_time_s']) > 3.0
                    and last)
        observer.spin_until(stepping, what='3 s of paced lockstep steps',
                            children=[crane, profiles])
        last = stepping()
    values = diag_values(last)
    period_ms = STEP_NS / 1e6
    command_ms, pace_ms = float(values['command_wait_ms_mean']), float(
        values['pacing_wait_ms_mean'])
    # The commander's answer takes a DDS round trip and a callback: about 1 ms on a quiet
    # machine, 6 to 8 ms at a load average of 18 on 2 cores (measured); the pace fills the rest
    # of the period less the step's own cost. Before, the whole wait (18.49 ms) was reported
    # as the command's and there was no pacing figure.
    # At a load average above 20 the crane falls behind its pace (steps of 6 ms, periods of
    # 22.5 ms, measured) and then has little or no pace to wait for: the pacing wait is checked
    # where the window kept the pace.
    figures = {k: values[k] for k in ('command_wait_ms_mean', 'pacing_wait_ms_mean',
                                      'step_cost_ms_mean', 'step_period_ms_p50',
                                      'real_time_factor')}
    assert command_ms < 0.5 * period_ms, figures
    assert pace_ms >= 0.0, figures
    if float(values['real_time_factor']) >= 0.97:
        assert pace_ms > max(0.3 * period_ms, command_ms), figures
    message = last.status[0].message
    assert message.startswith('stepping (lockstep; waiting ') and 'for the pace)' in message, \
        message
