"""The feedback controller of docs/ros.md (docs/examples/feedback_controller.py) against
crane_dynamics in lockstep, each in a process of its own: every command stamped t_{k+1} is the
controller's law applied to the joint_states stamped t_k, the crane follows it, and keep-alive
clocks come only after the crane has waited RECLOCK_PERIOD_S for a command."""
from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_helpers import CONFIG, REPO, Children, Observer, diag_values, node_argv, stamp_ns
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from crane_sim.launcher import _cpu_seconds
from crane_sim.model.drives import limit_rates

EXAMPLE = REPO / 'docs' / 'examples' / 'feedback_controller.py'
STEP_NS = 20_000_000
NS = 1_000_000_000
STOP_S = 6.0
TARGET, GAIN, MAX_RATE, MAX_ACCEL = 0.5, 1.0, 0.2, 0.4   # the example's defaults


@pytest.fixture
def observer(ros_env):
    obs = Observer(ros_env)
    yield obs
    obs.close()


def law(slew: float, rate: float) -> float:
    """The example's control law, written out again: the command for t_{k+1} from the slew
    angle at t_k and the rate last commanded."""
    wanted = np.clip(GAIN * (TARGET - slew), -MAX_RATE, MAX_RATE)
    limits = np.array([MAX_ACCEL, np.inf, np.inf, np.inf])
    return float(limit_rates(np.array([rate, 0, 0, 0]), np.array([wanted, 0, 0, 0]),
                             STEP_NS / NS, limits)[0])


def test_the_documented_feedback_controller_runs_in_lockstep(ros_env, tmp_path, observer):
    subscriptions = {topic: observer.subscribe(topic, cls, depth=1000) for topic, cls in (
        ('joint_states', JointState), ('crane/command', JointState), ('clock', Clock),
        ('diagnostics', DiagnosticArray))}
    with Children(ros_env, tmp_path) as kids:
        # The controller first, and matched to this observer's crane/command subscription
        # before the crane starts: its first command (stamped t_1) is published as soon as the
        # initial state arrives, and a subscription matched later would miss it.
        controller = kids.start('controller', [sys.executable, str(EXAMPLE)])
        observer.spin_until(lambda: subscriptions['crane/command'].get_publisher_count() >= 1,
                            timeout=120.0, what="the controller's crane/command publisher",
                            children=[controller])
        # wait_for_subscribers 2: the controller and this observer get the initial state.
        crane = kids.start('dynamics', node_argv(
            'dynamics', '--params-file', str(CONFIG / 'antisway_demo.yaml'), '-p',
            'lockstep:=true', '-p', 'real_time_factor:=0.0', '-p', 'wait_for_subscribers:=2',
            '-p', f'stop_at_s:={STOP_S}', '-p', 'diagnostics_rate_hz:=5.0'))
        observer.spin_until(
            lambda: diag_values(observer.last('diagnostics')).get('state') == 'paused',
            timeout=120.0, what=f'the crane paused at stop_at_s = {STOP_S}',
            children=[crane, controller])
        final = diag_values(observer.last('diagnostics'))
        # The pause may overtake the last steps' states and commands on the way here (a fast
        # crane; they come from two processes on connections of their own).
        steps = round(STOP_S * NS / STEP_NS)
        observer.spin_until(lambda: all(len({stamp_ns(m) for _, m in observer.messages[t]})
                                        >= steps for t in ('joint_states', 'crane/command'))
                            and len({stamp_ns(m) for _, m in
                                     observer.messages['joint_states']}) > steps,
                            what='every joint_states and command', children=[crane, controller])
    states = {stamp_ns(m): m for _, m in observer.messages['joint_states']}
    commands: dict[int, JointState] = {}
    for _, m in observer.messages['crane/command']:
        commands.setdefault(stamp_ns(m), m)
    assert sorted(states) == [k * STEP_NS for k in range(steps + 1)]   # t = 0 included
    rate = 0.0
    for k in range(steps):
        t = k * STEP_NS
        slew = states[t].position[list(states[t].name).index('slew')]
        rate = law(slew, rate)
        # The command stamped t_{k+1} is the law of the state stamped t_k, to the bit...
        assert list(commands[t + STEP_NS].velocity) == [rate], t
        # ... and the crane follows it: its slew rate at t_{k+1} is that command (to the
        # rounding of v + a dt, with which the crane reports the rate at the end of a step).
        assert states[t + STEP_NS].velocity[0] == pytest.approx(rate, abs=1e-15), t
    slew_end = states[steps * STEP_NS].position[0]
    # A first-order approach (time constant 1/GAIN = 1 s) after 2 s at the largest rate: the
    # error left at 6 s is about 0.1 rad * exp(-3.5) = 3e-3 rad.
    assert abs(slew_end - TARGET) < 1e-2, slew_end
    assert final['commands_rejected'] == '0' and final['commands_limited'] == '0'
    # Keep-alive clocks: a clock repeated with the same time only after the crane waited
    # RECLOCK_PERIOD_S (0.1 s) for a command; arrival times here blur that by the delivery
    # jitter, hence 0.05 s.
    clocks = observer.messages['clock']
    gaps = [b[0] - a[0] for a, b in zip(clocks, clocks[1:]) if stamp_ns(a[1]) == stamp_ns(b[1])]
    assert all(gap >= 0.05 for gap in gaps), gaps
    # Diagnostics say what the crane did: stepping (with its wait for commands), then paused
    # at stop_at_s with the last real figures, not zeros.
    statuses = [m.status[0] for _, m in observer.messages['diagnostics']]
    assert any(s.message.startswith('stepping (lockstep; waiting ') for s in statuses)
    assert statuses[-1].message == f'paused at t = {STOP_S:.3f} s (reached stop_at_s = 6 s)'
    assert float(final['step_cost_ms_mean']) > 0.0 and float(final['achieved_rate_hz']) > 0.0
    assert not math.isnan(float(final['command_wait_ms_mean']))


def idle(pid: int) -> Callable[[], bool]:
    """A condition: the process has used no CPU (under 5 ms) over the last 0.3 s or more, so
    it has taken every message waiting for it (as crane-sim run lets its recorder drain)."""
    last = [_cpu_seconds(pid), time.monotonic()]

    def check() -> bool:
        if time.monotonic() - last[1] < 0.3:
            return False
        now = _cpu_seconds(pid)
        quiet = now is not None and last[0] is not None and now - last[0] < 0.005
        last[:] = [now, time.monotonic()]
        return quiet
    return check


def test_a_hand_started_graph_records_everything_with_the_parameters(ros_env, tmp_path,
                                                                     observer):
    """The crane, the feedback controller and the recorder started by hand, as docs/ros.md
    shows: with wait_for_subscribers 2 on the crane (the controller and the recorder on
    joint_states) and on the controller (the crane and the recorder on crane/command) the bag
    holds the initial state and every command from the first, and the crane's parameters,
    asked by the recorder, so that metrics and export need no --params."""
    from crane_sim.bag.reader import BagReader
    from crane_sim.report import metrics
    from crane_sim.runs.trajectory import (
        PARAMETERS_KEY,
        PARAMETERS_SHA256_KEY,
        parameters_digest,
        trajectory_from_bag,
    )

    observer.subscribe('diagnostics', DiagnosticArray, depth=100)
    bag = tmp_path / 'bag'
    stop_s = 2.0
    with Children(ros_env, tmp_path) as kids:
        recorder = kids.start('recorder', node_argv(
            'recorder', '--params-file', str(CONFIG / 'recorder.yaml'), '-p', f'output:={bag}'))
        crane = kids.start('dynamics', node_argv(
            'dynamics', '--params-file', str(CONFIG / 'antisway_demo.yaml'), '-p',
            'lockstep:=true', '-p', 'real_time_factor:=0.0', '-p', 'wait_for_subscribers:=2',
            '-p', f'stop_at_s:={stop_s}', '-p', 'load.mass_kg:=60.0'))
        controller = kids.start('controller', [sys.executable, str(EXAMPLE), '--ros-args', '-p',
                                               'wait_for_subscribers:=2'])
        observer.spin_until(
            lambda: diag_values(observer.last('diagnostics')).get('state') == 'paused',
            timeout=120.0, what='the crane paused', children=[crane, controller, recorder])
        observer.spin_until(lambda: 'storing the parameters of /crane_dynamics'
                            in recorder.output, what='the parameters asked',
                            children=[recorder])
        observer.spin_until(idle(recorder.proc.pid), what='the recorder to take every message',
                            children=[recorder])
        assert recorder.stop() == 0
    steps = round(stop_s * NS / STEP_NS)
    with BagReader(bag) as reader:
        stored = reader.metadata.custom_data[PARAMETERS_KEY]
        digest = reader.metadata.custom_data[PARAMETERS_SHA256_KEY]   # the recorder's too
        stamps: dict[str, set[int]] = {'/joint_states': set(), '/crane/command': set()}
        for msg in reader.messages(topics=list(stamps)):
            stamps[msg.topic].add(stamp_ns(reader.deserialize(msg.cdr, msg.msgtype)))
    assert stamps['/joint_states'] >= {k * STEP_NS for k in range(steps + 1)}
    assert stamps['/crane/command'] >= {k * STEP_NS for k in range(1, steps + 1)}
    assert 'mass_kg: 60.0' in stored and 'lockstep: true' in stored
    assert digest == parameters_digest(stored)
    run, params = trajectory_from_bag(bag)
    assert params.load.mass_kg == 60.0 and run.t_ns[0] == 0
    signals = metrics.signals_from_bag(bag)
    assert signals.missing == () and signals.load.mass_kg == 60.0
    report = metrics.sway_metrics(signals, windows=[(0.0, stop_s)])
    assert report.windows[0].dynamic_factor is not None
