"""The trajectory controller in a process of its own, driven by rclpy's own ActionClient (this
process) as control_msgs defines FollowJointTrajectory: goals that succeed and goals that
earn each result code, preemption, cancel, the topic interface, forward commands; and the
paper's duty cycle sent as a trajectory through `crane-sim run` against the offline run."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance, JointTrajectoryControllerState
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile
from ros_helpers import CONFIG, PAPER, Children, Observer, node_argv, stamp_ns
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from crane_sim.runtime.trajectory import JOINTS, NS, ResultCode

DEMO = CONFIG / 'antisway_demo.yaml'
CONTROLLER = CONFIG / 'trajectory_controller.yaml'
ACTION = '/crane_trajectory_controller/follow_joint_trajectory'
Q0 = [0.0, 1.3692771582990166, 2.0, 1.5]
MAX_ACCEL = np.array([1.0, 0.4, 1.0, 2.0])   # the schema's max_accel.* defaults
STEP_S = 0.02
CRANE_HEARD = "the crane's joint_states arrive"
"""The controller's log line once the crane's state has arrived: goals are taken from then."""


@pytest.fixture
def observer(ros_env):
    obs = Observer(ros_env)
    yield obs
    obs.close()


def point(q, t_s, v=None) -> JointTrajectoryPoint:
    p = JointTrajectoryPoint()
    p.positions = [float(x) for x in q]
    if v is not None:
        p.velocities = [float(x) for x in v]
    p.time_from_start.sec, p.time_from_start.nanosec = divmod(int(round(t_s * NS)), NS)
    return p


def goal_of(points, names=JOINTS, **fields) -> FollowJointTrajectory.Goal:
    g = FollowJointTrajectory.Goal()
    g.trajectory.joint_names = list(names)
    g.trajectory.points = list(points)
    for key, value in fields.items():
        setattr(g, key, value)
    return g


def move(by, t_s, q0=Q0):
    return [point(np.add(q0, by), t_s, [0.0] * 4)]


class Client:
    """rclpy's ActionClient on the observer's node."""

    def __init__(self, observer: Observer, children) -> None:
        self.observer, self.children = observer, children
        # A deep feedback queue: the observer spins slowly on a loaded machine (100 a second).
        self.client = ActionClient(observer.node, FollowJointTrajectory, ACTION,
                                   feedback_sub_qos_profile=QoSProfile(depth=1000))
        observer.spin_until(self.client.server_is_ready, what='the action server',
                            children=children)
        # server_is_ready is its services; the feedback comes on a topic discovered apart.
        observer.spin_until(lambda: observer.node.count_publishers(f'{ACTION}/_action/feedback'),
                            what="the action server's feedback", children=children)
        self.feedback: list = []

    def send(self, goal, accepted=True):
        future = self.client.send_goal_async(goal, feedback_callback=self.feedback.append)
        self.observer.spin_until(future.done, what='the goal response', children=self.children)
        handle = future.result()
        assert accepted is None or handle.accepted == accepted
        return handle

    def result(self, handle, timeout=90.0):
        future = handle.get_result_async()
        self.observer.spin_until(future.done, timeout=timeout, what='the result',
                                 children=self.children)
        return future.result()


@pytest.fixture
def graph(ros_env, tmp_path, observer, request):
    """crane_dynamics (lockstep, paced at twice real time) and the trajectory controller (its
    extra ROS arguments: the test's parametrized `controller_args`, if any)."""
    extra = getattr(request, 'param', ())
    observer.subscribe('joint_states', JointState, depth=10000)
    observer.subscribe('crane/command', JointState, depth=10000)
    observer.subscribe('/crane_trajectory_controller/controller_state',
                       JointTrajectoryControllerState, depth=10000)
    with Children(ros_env, tmp_path) as kids:
        dyn = kids.start('dynamics', node_argv(
            'dynamics', '--params-file', str(DEMO), '-p', 'lockstep:=true',
            '-p', 'real_time_factor:=2.0'))
        ctl = kids.start('controller', node_argv(
            'trajectory_controller', '--params-file', str(DEMO), '--params-file',
            str(CONTROLLER), *extra))
        client = Client(observer, [dyn, ctl])
        # The tests read the crane's state: wait until this observer hears it (its
        # subscription may match the crane's publisher after the action server is ready).
        observer.spin_until(lambda: observer.last('joint_states') is not None,
                            what='the first joint_states', children=[dyn, ctl])
        wait_for_log(ctl, CRANE_HEARD, observer, [dyn, ctl])   # no goal is taken before
        yield client, [dyn, ctl]


@pytest.mark.parametrize('graph', [('-p', 'invalid_goals:=abort')], indirect=True)
def test_goals_earn_the_codes_control_msgs_defines(graph, observer):
    """With invalid_goals: abort, every invalid goal is accepted, then aborted with its code."""
    client, children = graph
    handle = client.send(goal_of(move([0.3, 0.05, 0.1, 0.2], 3.0)))
    response = client.result(handle)
    assert response.result.error_code == ResultCode.SUCCESSFUL, response.result.error_string
    assert 'Goal successfully reached' in response.result.error_string
    # Feedback every step; at the goal the crane is within 1e-4 of it (feed-forward only:
    # the rates the crane ramps between, sampled at 50 Hz, integrate the cubic to O(dt^2)).
    stamps = [stamp_ns(f.feedback) for f in client.feedback]
    assert len(stamps) >= 0.9 * 3.0 / STEP_S   # the last may come after the result
    assert set(np.diff(stamps)) == {int(STEP_S * NS)}
    assert max(abs(e) for e in client.feedback[-1].feedback.error.positions) < 1e-4
    observer.spin_until(lambda: observer.last('joint_states') is not None
                        and abs(observer.last('joint_states').position[0] - 0.3) < 1e-4,
                        what='the crane at the goal', children=children)
    states = observer.messages['/crane_trajectory_controller/controller_state']
    assert states and list(states[-1][1].joint_names) == list(JOINTS)

    here = list(np.add(Q0, [0.3, 0.05, 0.1, 0.2]))
    old = goal_of(move([0.1, 0, 0, 0], 1.0, here))
    old.trajectory.header.stamp.sec = 1
    bad = {
        ResultCode.INVALID_JOINTS: (goal_of(move([0.1, 0, 0, 0], 1.0, here),
                                            names=['slew', 'luff_cylinder', 'jib', 'winch']),
                                    "unknown joint 'jib'"),
        ResultCode.OLD_HEADER_TIMESTAMP: (old, 'before now'),
    }
    invalid = [
        (goal_of([point([math.nan, *here[1:]], 1.0)]), 'nan'),
        (goal_of([point(here, 2.0), point(here, 1.0)]), 'strictly increasing'),
        (goal_of([point(here, 1.0 + k * 0.001) for k in range(100_000)]), 'at most 10000'),
        (goal_of(move([0, 0, 1.5, 0], 20.0, here)), "'telescope' would pass its limit"),
        (goal_of(move([2.0, 0, 0, 0], 1.0, here)), "'slew' would move at"),
    ]
    cases = [(code, g, words) for code, (g, words) in bad.items()] + [
        (ResultCode.INVALID_GOAL, g, words) for g, words in invalid]
    for code, g, words in cases:
        response = client.result(client.send(g))
        assert response.result.error_code == code, response.result.error_string
        assert words in response.result.error_string

    tight = [JointTolerance(name='slew', position=1e-12)]
    response = client.result(client.send(goal_of(move([0.2, 0, 0, 0], 2.0, here),
                                                 path_tolerance=tight)))
    assert response.result.error_code == ResultCode.PATH_TOLERANCE_VIOLATED
    assert "'slew'" in response.result.error_string
    # The path abort stopped the crane mid-way: a goal from where it holds now.
    observer.spin_until(lambda: abs(observer.last('joint_states').velocity[0]) < 1e-12,
                        what='the crane stopped', children=children)
    now = [observer.last('joint_states').position[i] for i in (0, 1, 3, 4)]
    g = goal_of(move([0.2, 0, 0, 0], 2.0, now), goal_tolerance=tight)
    g.goal_time_tolerance.nanosec = 100_000_000
    response = client.result(client.send(g))
    assert response.result.error_code == ResultCode.GOAL_TOLERANCE_VIOLATED
    assert 'goal_time_tolerance' in response.result.error_string
    assert all(child.alive() for child in children)


def test_preemption_cancel_topic_and_forward_commands(graph, observer):
    client, children = graph
    first = client.send(goal_of(move([1.0, 0, 0, 0], 10.0)))
    observer.spin_until(lambda: len(client.feedback) > 10, what='feedback',
                        children=children)
    second = client.send(goal_of(move([-0.5, 0, 0, 0], 10.0)))
    response = client.result(first)
    assert response.result.error_code == ResultCode.INVALID_GOAL
    assert 'preempted' in response.result.error_string
    count = len(client.feedback)
    observer.spin_until(lambda: len(client.feedback) > count + 50, what='feedback of the second',
                        children=children)
    seen = len(observer.messages['crane/command'])
    cancel = second.cancel_goal_async()
    observer.spin_until(cancel.done, what='the cancel response', children=children)
    response = client.result(second)
    assert response.status == 5, response   # action_msgs/GoalStatus CANCELED

    def braked() -> bool:   # the result may come before the brake's last command arrives
        sent = observer.messages['crane/command'][seen:]
        return bool(sent) and not any(max(sent, key=lambda e: stamp_ns(e[1]))[1].velocity)
    observer.spin_until(braked, what='the crane braked to rest after the cancel',
                        children=children)
    commands = sorted((stamp_ns(m), list(m.velocity)) for _, m in
                      observer.messages['crane/command'][seen:])
    rates = np.array([r for _, r in dict(commands).items()])
    assert not rates[-1].any()
    assert np.all(np.abs(np.diff(rates, axis=0)) <= MAX_ACCEL * STEP_S * (1 + 1e-9))

    # The topic: a trajectory moves the crane, an empty one stops it.
    pub = observer.node.create_publisher(JointTrajectory,
                                         '/crane_trajectory_controller/joint_trajectory', 10)
    observer.spin_until(lambda: pub.get_subscription_count() > 0, what='topic match',
                        children=children)
    traj = JointTrajectory()
    traj.joint_names = list(JOINTS)
    here = [observer.last('joint_states').position[i] for i in (0, 1, 3, 4)]
    traj.points = move([0.0, 0.0, 0.0, 0.3], 20.0, here)
    pub.publish(traj)
    observer.spin_until(lambda: observer.last('joint_states').velocity[4] > 0.005,
                        what='the winch moving', children=children)
    pub.publish(JointTrajectory())
    observer.spin_until(lambda: observer.last('joint_states').velocity[4] == 0.0,
                        what='the winch stopped', children=children)

    # Forward commands: a good one drives the crane, every bad one is refused, the node lives.
    fwd = observer.node.create_publisher(Float64MultiArray, 'crane_velocity_controller/commands',
                                         10)
    observer.spin_until(lambda: fwd.get_subscription_count() > 0, what='forward match',
                        children=children)
    third = client.send(goal_of(move([0.3, 0, 0, 0], 20.0, here)))
    observer.spin_until(lambda: len(client.feedback) > count + 200, timeout=90,
                        what='feedback of the third', children=children)
    fwd.publish(Float64MultiArray(data=[0.0, 0.0, 0.05, 0.0]))
    response = client.result(third)
    assert response.result.error_code == ResultCode.INVALID_GOAL
    assert 'forward command' in response.result.error_string
    observer.spin_until(lambda: abs(observer.last('joint_states').velocity[3] - 0.05) < 1e-12,
                        what='the telescope at the forward rate', children=children)
    for data in ([0.1], [0.0] * 5, [math.nan, 0, 0, 0], [0, math.inf, 0, 0], [9.0, 0, 0, 0]):
        fwd.publish(Float64MultiArray(data=data))
    fwd.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0]))
    observer.spin_until(lambda: observer.last('joint_states').velocity[3] == 0.0,
                        what='the telescope stopped by the last good command',
                        children=children)
    assert max(abs(m.velocity[0]) for _, m in observer.messages['crane/command']) <= 0.5
    assert all(child.alive() for child in children)


def test_the_paper_cycle_as_a_trajectory_runs_as_control_profiles(in_domain, tmp_path):
    """crane-sim run --commander trajectory with the paper's cycle written as a trajectory:
    the hook within 1e-6 m of the offline fixed-step run of the cycle."""
    from crane_sim.bag.reader import BagReader
    from crane_sim.launcher import run_graph
    from crane_sim.model.scenario import load_scenario
    from crane_sim.model.system import simulate
    result = run_graph([PAPER], tmp_path / 'run', commander='trajectory', plot=False,
                       trajectory=CONFIG / 'trajectories' / 'paper_cycle.yaml', log=print)
    hooks = {}
    with BagReader(result.bag) as reader:
        for msg in reader.messages(topics=['/load/hook']):
            m = reader.deserialize(msg.cdr, msg.msgtype)
            hooks[stamp_ns(m)] = (m.point.x, m.point.y, m.point.z)
        # The controller's state is recorded by default in a trajectory run (issue 26).
        states = [reader.deserialize(msg.cdr, msg.msgtype) for msg in reader.messages(
            topics=['/crane_trajectory_controller/controller_state'])]
    assert len(states) > 0.9 * len(hooks), (len(states), len(hooks))
    assert list(states[-1].joint_names) == list(JOINTS)
    scenario = load_scenario([PAPER])
    run = simulate(scenario.dynamics, scenario.cycle, method='fixed_step')
    assert sorted(hooks) == [int(t) for t in run.t_ns]
    ros = np.array([hooks[int(t)] for t in run.t_ns])
    deviation = float(np.max(np.linalg.norm(ros - run.vector('hook'), axis=1)))
    print(f'hook deviation, trajectory through ROS vs the cycle offline: {deviation:.3g} m')
    assert deviation < 1e-6


values = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-0.5, 0.5),
                   st.sampled_from([1e308, -1e308, 5e-324, 0.0]))
arrays = st.lists(values, max_size=6)
stamps = st.tuples(st.one_of(st.just(0), st.integers(-2 ** 31, 2 ** 31 - 1)),
                   st.integers(0, 2 ** 32 - 1))


@st.composite
def trajectories(draw):
    msg = JointTrajectory()
    msg.joint_names = draw(st.one_of(st.just(list(JOINTS)), st.lists(st.sampled_from(
        list(JOINTS) + ['jib', 'boom_angle', '']), max_size=6)))
    msg.header.stamp.sec, msg.header.stamp.nanosec = draw(st.one_of(st.just((0, 0)), stamps))
    for _ in range(draw(st.integers(0, 5))):
        p = JointTrajectoryPoint()
        p.positions = draw(st.one_of(arrays, st.lists(st.floats(-0.2, 0.2), min_size=4,
                                                      max_size=4).map(
            lambda d: list(np.add(Q0, d)))))
        p.velocities = draw(st.one_of(st.just([]), arrays))
        p.accelerations = draw(st.one_of(st.just([]), arrays))
        p.time_from_start.sec, p.time_from_start.nanosec = draw(st.one_of(
            st.tuples(st.integers(0, 20), st.integers(0, 999_999_999)), stamps))
        msg.points.append(p)
    return msg


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(st.tuples(st.sampled_from(['goal', 'topic', 'forward']), trajectories(),
                          st.lists(values, max_size=6)), min_size=1, max_size=3))
def test_generated_goals_and_messages_get_a_code_or_a_warning_and_never_pass_a_limit(
        graph, observer, inputs):
    """Whatever arrives on the action, the topic or the forward commands: each goal ends
    with one of control_msgs' codes and an error_string, the node lives, and no command
    exceeds a rate limit."""
    client, children = graph
    pubs = getattr(observer, 'fuzz_pubs', None)
    if pubs is None:
        pubs = observer.fuzz_pubs = (
            observer.node.create_publisher(JointTrajectory,
                                           '/crane_trajectory_controller/joint_trajectory', 10),
            observer.node.create_publisher(Float64MultiArray,
                                           'crane_velocity_controller/commands', 10))
    handles = []
    for kind, traj, data in inputs:
        if kind == 'goal':
            g = FollowJointTrajectory.Goal()
            g.trajectory = traj
            handle = client.send(g, accepted=None)   # an invalid goal is rejected at once
            if handle.accepted:
                handles.append(handle)
        elif kind == 'topic':
            pubs[0].publish(traj)
        else:
            pubs[1].publish(Float64MultiArray(data=data))
    pubs[0].publish(JointTrajectory())   # an empty trajectory: preempts whatever runs, holds
    for handle in handles:
        response = client.result(handle)
        assert response.result.error_code in {int(c) for c in ResultCode}
        assert response.result.error_string
    limits = np.array([0.5, 0.2, 0.5, 1.0])
    assert all(np.all(np.abs(m.velocity) <= limits)
               for _, m in observer.messages['crane/command'])
    assert all(child.alive() for child in children)


def test_a_second_commander_is_refused_with_a_clear_error(ros_env, tmp_path, observer):
    from rosgraph_msgs.msg import Clock

    from crane_sim import contract
    from crane_sim.nodes import conversions
    clock = observer.node.create_publisher(Clock, 'clock', 10)
    with Children(ros_env, tmp_path) as kids:
        kids.start('profiles', node_argv('control_profiles', '--params-file', str(PAPER)))
        ctl = kids.start('controller', node_argv(
            'trajectory_controller', '--params-file', str(PAPER), '--params-file',
            str(CONTROLLER)))
        t = [0]

        def exited() -> bool:
            t[0] += 20_000_000
            clock.publish(conversions.build(Clock, {'clock': contract.stamp(t[0])}))
            return not ctl.alive()
        observer.spin_until(exited, what='the second commander to stop')
        assert ctl.wait() == 2
        assert 'another commander publishes crane/command' in ctl.stderr
        assert 'one commander at a time' in ctl.stderr


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=12), st.lists(st.text(max_size=9), max_size=7),
       st.lists(st.floats(), max_size=7), st.lists(st.floats(), max_size=7),
       st.binary(max_size=64))
def test_joint_states_read_from_their_bytes_as_rclpy_reads_them(frame, names, position,
                                                                  velocity, garbage):
    """The controller reads joint_states' CDR itself (a tenth of rclpy's cost): it gets what
    rclpy's deserialization gets, and bytes of anything else are refused, not raised."""
    from rclpy.serialization import deserialize_message, serialize_message

    from crane_sim.nodes.trajectory_controller import TrajectoryController, joint_state_arrays
    msg = JointState(name=names, position=position, velocity=velocity)
    msg.header.frame_id = frame
    data = serialize_message(msg)
    got = joint_state_arrays(data)
    back = deserialize_message(data, JointState)
    assert got[0] == list(back.name)
    assert np.array_equal(got[1], back.position, equal_nan=True)
    assert np.array_equal(got[2], back.velocity, equal_nan=True)
    assert TrajectoryController._decoded(garbage) is None


def wait_for_log(child, words, observer, children):
    observer.spin_until(lambda: words in child.output, what=f'the log line {words!r}',
                        children=children)


def test_invalid_goals_are_rejected_at_goal_time_as_jazzy_does(graph, observer):
    """By default (invalid_goals: reject) a goal that fails its checks gets accepted = False,
    and the controller's log names why; a good goal after them is accepted and succeeds."""
    client, children = graph
    ctl = children[1]
    cases = [(goal_of(move([0.1, 0, 0, 0], 1.0), names=['slew', 'luff_cylinder', 'jib',
                                                        'winch']),
              "goal rejected: INVALID_JOINTS: unknown joint 'jib'"),
             (goal_of([point([math.nan, *Q0[1:]], 1.0)]), 'goal rejected: INVALID_GOAL: point 0'),
             (goal_of(move([2.0, 0, 0, 0], 1.0)), "goal rejected: INVALID_GOAL: joint 'slew' "
                                                  'would move at')]
    for g, words in cases:
        client.send(g, accepted=False)
        wait_for_log(ctl, words, observer, children)
    response = client.result(client.send(goal_of(move([0.1, 0, 0, 0], 2.0))))
    assert response.result.error_code == ResultCode.SUCCESSFUL, response.result.error_string


def test_no_goal_before_the_crane_and_none_kept_when_it_stops(ros_env, tmp_path, observer):
    """Started without a crane, the controller says it waits for it and rejects goals; a crane
    started later is held where it starts (no stale goal moves it); a goal whose crane stops
    is aborted after state_timeout, naming why, and goals are rejected until it is back."""
    observer.subscribe('joint_states', JointState, depth=10000)
    observer.subscribe('crane/command', JointState, depth=10000)
    with Children(ros_env, tmp_path) as kids:
        ctl = kids.start('controller', node_argv(
            'trajectory_controller', '--params-file', str(DEMO), '--params-file',
            str(CONTROLLER), '-p', 'state_timeout:=1.0'))
        client = Client(observer, [ctl])
        wait_for_log(ctl, 'waiting for the crane: no joint_states yet', observer, [ctl])
        client.send(goal_of(move([0.3, 0, 0, 0], 3.0)), accepted=False)
        wait_for_log(ctl, 'goal rejected: no joint_states from the crane yet', observer, [ctl])

        dyn = kids.start('dynamics', node_argv(
            'dynamics', '--params-file', str(DEMO), '-p', 'lockstep:=true',
            '-p', 'real_time_factor:=2.0'))
        observer.spin_until(lambda: observer.messages['joint_states']
                            and stamp_ns(observer.last('joint_states')) > 3 * NS,
                            what='3 s of the crane', children=[dyn, ctl])
        wait_for_log(ctl, CRANE_HEARD, observer, [dyn, ctl])
        assert all(not any(m.velocity) for _, m in observer.messages['crane/command'])
        assert observer.last('joint_states').position[0] == Q0[0]

        handle = client.send(goal_of(move([0.5, 0, 0, 0], 20.0)))
        observer.spin_until(lambda: len(client.feedback) > 10, what='feedback',
                            children=[dyn, ctl])
        dyn.stop()
        response = client.result(handle)
        assert response.result.error_code == ResultCode.INVALID_GOAL
        assert "the crane's joint_states stopping" in response.result.error_string
        assert 'state_timeout 1 s' in response.result.error_string
        client.send(goal_of(move([0.1, 0, 0, 0], 3.0)), accepted=False)
        wait_for_log(ctl, 'goal rejected: no joint_states from the crane for', observer, [ctl])
        assert ctl.alive()


TWO_POINTS = [[0.15, 0.025, 0.025, 0.025], [0.3, 0.05, 0.05, 0.05]]
"""The issue's goal: all four joints, half way at 4 s, there at 8 s (rad, m)."""
GOAL_TOLERANCE = np.array([0.005, 0.002, 0.005, 0.005])
"""config/trajectory_controller.yaml's constraints.<joint>.goal, rad or m."""


def two_point_goal(q0, scale_s=1.0):
    return goal_of([point(np.add(q0, TWO_POINTS[0]), 4.0 * scale_s, [0.05, 0.01, 0.01, 0.01]),
                    point(np.add(q0, TWO_POINTS[1]), 8.0 * scale_s, [0.0] * 4)])


@pytest.mark.parametrize('pace', ['real_time_factor:=4.0', 'real_time_factor:=0.5',
                                  'lockstep:=true'])
def test_goals_follow_the_crane_clock_at_any_pace(pace, ros_env, tmp_path, observer):
    """Free running at 4 and 0.5 times real time, and lockstep (as fast as it goes): the goal
    takes its 8 s of crane time (4 s at 0.5), ends SUCCESSFUL with the crane within
    config/trajectory_controller.yaml's goal tolerances of the target; a crane slower than the
    controller believes (its own max_accel of the slew 0.002 rad/s^2) cannot follow: its goal is
    GOAL_TOLERANCE_VIOLATED, not SUCCESSFUL."""
    scale = 0.5 if pace.endswith('0.5') else 1.0
    observer.subscribe('joint_states', JointState, depth=10000)
    for slow in (False, True):
        folder = tmp_path / ('slow' if slow else 'crane')
        folder.mkdir()
        with Children(ros_env, folder) as kids:
            crane = ['-p', 'max_accel.slew_rad_per_s2:=0.002'] if slow else []
            dyn = kids.start('dynamics', node_argv('dynamics', '--params-file', str(DEMO),
                                                   '-p', pace, *crane))
            ctl = kids.start('controller', node_argv(
                'trajectory_controller', '--params-file', str(DEMO), '--params-file',
                str(CONTROLLER)))
            client = Client(observer, [dyn, ctl])
            observer.spin_until(lambda: observer.last('joint_states') is not None,
                                what='the first joint_states', children=[dyn, ctl])
            wait_for_log(ctl, CRANE_HEARD, observer, [dyn, ctl])
            handle = client.send(two_point_goal(Q0, scale))
            response = client.result(handle)
            text = response.result.error_string
            if slow:
                assert response.result.error_code == ResultCode.GOAL_TOLERANCE_VIOLATED, text
                assert "'slew'" in text
                continue
            assert response.result.error_code == ResultCode.SUCCESSFUL, text
            stamps = [stamp_ns(f.feedback) for f in client.feedback]
            took = (stamps[-1] - stamps[0]) / NS
            assert 8.0 * scale - 0.1 < took < 8.0 * scale + 2.5, took   # + goal_time 2 s
            here = observer.last('joint_states').position
            reached = np.array([here[i] for i in (0, 1, 3, 4)])
            error = np.abs(reached - np.add(Q0, TWO_POINTS[1]))
            print(f'{pace}: goal {took:.3f} s of crane time, final errors {error}')
            # Within the goal tolerance when it succeeded, and then stopped from below the
            # stopped velocity tolerance (0.01) at max_accel (>= 0.4): 0.01^2 / 0.8 more.
            assert np.all(error <= GOAL_TOLERANCE + 1.25e-4), error
        observer.messages['joint_states'].clear()


def test_forward_commands_meet_the_limits_counted_and_named(ros_env, tmp_path, observer):
    """A forward command that drives the winch to its stroke limit is held there, counted on
    diagnostics (limit_stops) and named in the log; refused commands are counted
    (forward_commands_refused) and the throttled log says how many a line stands for;
    cmd_timeout stops and holds when the commands stop."""
    from diagnostic_msgs.msg import DiagnosticArray
    observer.subscribe('joint_states', JointState, depth=10000)
    observer.subscribe('diagnostics', DiagnosticArray, depth=10000)
    with Children(ros_env, tmp_path) as kids:
        dyn = kids.start('dynamics', node_argv('dynamics', '--params-file', str(DEMO), '-p',
                                               'lockstep:=true', '-p', 'real_time_factor:=4.0'))
        ctl = kids.start('controller', node_argv(
            'trajectory_controller', '--params-file', str(DEMO), '--params-file',
            str(CONTROLLER), '-p', 'cmd_timeout:=0.5'))
        children = [dyn, ctl]
        fwd = observer.node.create_publisher(Float64MultiArray,
                                             'crane_velocity_controller/commands', 10)
        observer.spin_until(lambda: fwd.get_subscription_count() > 0
                            and observer.last('joint_states') is not None,
                            what='forward match', children=children)

        def controller_diagnostics():
            for _, msg in reversed(observer.messages['diagnostics']):
                for status in msg.status:
                    if status.name == 'crane_trajectory_controller':
                        return {v.key: v.value for v in status.values}
            return {}
        # The winch pays out at 1 m/s, resent every 0.1 s: held at its stroke limit.
        high = 3.0   # crane.winch_limits_m's upper end in config/antisway_demo.yaml, m

        def winch_held():
            fwd.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, 1.0]))
            state = observer.last('joint_states')
            return state.velocity[4] == 0.0 and state.position[4] > high - 0.01
        observer.spin_until(winch_held, what='the winch held at its limit', children=children)
        assert observer.last('joint_states').position[4] <= high + 1e-9
        wait_for_log(ctl, 'winch held at its position limit', observer, children)
        observer.spin_until(lambda: float(controller_diagnostics().get('limit_stops', 0)) >= 1,
                            what='limit_stops on diagnostics', children=children)
        for _ in range(5):
            fwd.publish(Float64MultiArray(data=[math.nan, 0.0, 0.0, 0.0]))
        observer.spin_until(lambda: float(controller_diagnostics().get(
            'forward_commands_refused', 0)) == 5, what='5 refusals counted', children=children)
        assert "crane_velocity_controller/commands refused: rate of 'slew' is nan" in ctl.output

        def refused_again():   # until a line stands for the refusals inside its throttle
            fwd.publish(Float64MultiArray(data=[math.nan, 0.0, 0.0, 0.0]))
            return 'this line stands for' in ctl.output
        observer.spin_until(refused_again, what='a throttled line with its count',
                            children=children)
        # One command, then none: cmd_timeout stops the slew 0.5 s of crane time later.
        fwd.publish(Float64MultiArray(data=[0.1, 0.0, 0.0, 0.0]))
        observer.spin_until(lambda: observer.last('joint_states').velocity[0] > 0.05,
                            what='the slew moving', children=children)
        observer.spin_until(lambda: observer.last('joint_states').velocity[0] == 0.0,
                            what='the slew stopped by cmd_timeout', children=children)
        wait_for_log(ctl, 'cmd_timeout 0.5 s', observer, children)
        assert all(child.alive() for child in children)


def test_the_example_client_and_trajectory_send_against_a_real_crane(ros_env, tmp_path,
                                                                     observer):
    """docs/examples/follow_joint_trajectory.py, run as the docs show, moves the crane where it
    asks (SUCCESSFUL, exit 0); `crane-sim trajectory send` prints the crane's clock and the time
    into the trajectory, and its --timeout bounds the wait for a server that is not there."""
    import subprocess
    import sys

    from ros_helpers import REPO
    observer.subscribe('joint_states', JointState, depth=10000)
    cli = [sys.executable, '-m', 'crane_sim.cli', 'trajectory', 'send']
    # No controller in this domain yet: --timeout 2 ends the wait for the server.
    lonely = subprocess.run([*cli, str(CONFIG / 'trajectories' / 'four_joints.yaml'),
                             '--timeout', '2'], env=ros_env, capture_output=True, text=True,
                            timeout=60)
    assert lonely.returncode == 1
    assert 'no action server /crane_trajectory_controller/follow_joint_trajectory within 2 s ' \
           '(--timeout)' in lonely.stderr, lonely.stderr
    with Children(ros_env, tmp_path) as kids:
        dyn = kids.start('dynamics', node_argv('dynamics', '--params-file', str(DEMO), '-p',
                                               'lockstep:=true', '-p', 'real_time_factor:=2.0'))
        ctl = kids.start('controller', node_argv(
            'trajectory_controller', '--params-file', str(DEMO), '--params-file',
            str(CONTROLLER)))
        children = [dyn, ctl]
        observer.spin_until(lambda: observer.last('joint_states') is not None,
                            what='the first joint_states', children=children)
        wait_for_log(ctl, CRANE_HEARD, observer, children)
        example = kids.start('example', [sys.executable, str(REPO / 'docs' / 'examples' /
                                                         'follow_joint_trajectory.py'),
                                         '--ros-args', '-p', 'move:=[0.3, 0.05, 0.1, 0.2]',
                                         '-p', 'duration_s:=3.0'])
        observer.spin_until(lambda: not example.alive(), timeout=120,
                            what='the example client to finish', children=children)
        assert example.wait() == 0, example.output
        assert 'result: error_code 0: Goal successfully reached' in example.output
        assert 's into the trajectory' in example.output
        here = observer.last('joint_states').position
        reached = np.array([here[i] for i in (0, 1, 3, 4)])
        assert np.all(np.abs(reached - np.add(Q0, [0.3, 0.05, 0.1, 0.2])) <= GOAL_TOLERANCE
                      + 1.25e-4), reached

        goal = tmp_path / 'back.yaml'
        goal.write_text(yaml.safe_dump({'joint_names': list(JOINTS), 'points': [
            {'positions': [float(x) for x in Q0], 'velocities': [0.0] * 4,
             'time_from_start': 3.0}]}))
        sent = subprocess.run([*cli, str(goal), '--timeout', '120'], env=ros_env,
                              capture_output=True, text=True, timeout=180)
        assert sent.returncode == 0, sent.stdout + sent.stderr
        assert 'result: SUCCESSFUL (0)' in sent.stdout
        lines = [line for line in sent.stdout.splitlines() if 'crane clock' in line]
        assert lines and 's into the trajectory' in lines[0], sent.stdout
        into = [float(line.split(',')[1].split()[0]) for line in lines]
        assert into == sorted(into) and 0.0 <= into[0] < 3.0 + 2.0, into
