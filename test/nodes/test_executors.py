"""The nodes' parameter executor: EventsExecutor serving services, parameters and signals,
and an executor this rclpy lacks or does not know refused at start with the reason."""
from __future__ import annotations

import signal
import sys

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.parameter import Parameter
from ros_helpers import PAPER, Children, Observer, diag_values, node_argv
from std_srvs.srv import SetBool

from crane_sim.errors import ParameterError
from crane_sim.nodes import _ros


@pytest.fixture
def observer(ros_env):
    obs = Observer(ros_env)
    yield obs
    obs.close()


def set_parameter(observer: Observer, node: str, name: str, value) -> object:
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return observer.call(SetParameters, f'/{node}/set_parameters', req).results[0]


def test_events_executor_serves_services_parameters_and_stops_on_sigint(ros_env, tmp_path,
                                                                          observer):
    """crane_dynamics (paced, ~/pause) and control_profiles (simulation time, ticking on the
    crane's clock) on EventsExecutor: services and live parameters answered, executor refused
    live, both stop on SIGINT with exit code 0 (EventsExecutor.spin() alone would not)."""
    observer.subscribe('diagnostics', DiagnosticArray, depth=100)
    with Children(ros_env, tmp_path) as kids:
        dyn = kids.start('dynamics', node_argv(
            'dynamics', '--params-file', str(PAPER), '-p', 'real_time_factor:=1.0',
            '-p', 'diagnostics_rate_hz:=5.0', '-p', 'executor:=events'))
        ctl = kids.start('control', node_argv('control_profiles', '--params-file', str(PAPER),
                                              '-p', 'executor:=events'))
        both = [dyn, ctl]
        observer.spin_until(lambda: observer.last('diagnostics') is not None
                            and float(diag_values(observer.last('diagnostics'))
                                      ['commands_received']) > 10,
                            what='commands reaching the crane', children=both)
        assert observer.call(SetBool, '/crane_dynamics/pause', SetBool.Request(data=True)).success
        observer.spin_until(lambda: diag_values(observer.last('diagnostics'))['state']
                            == 'paused', what='paused', children=both)
        assert set_parameter(observer, 'crane_dynamics', 'real_time_factor', 2.0).successful
        assert set_parameter(observer, 'control_profiles', 'commands_ahead', 1).successful
        for node in ('crane_dynamics', 'control_profiles'):
            refused = set_parameter(observer, node, 'executor', 'single_threaded')
            assert not refused.successful
            assert "executor = 'single_threaded': read at start only" in refused.reason
        assert observer.call(SetBool, '/crane_dynamics/pause',
                             SetBool.Request(data=False)).success
        observer.spin_until(lambda: diag_values(observer.last('diagnostics'))['state']
                            == 'stepping', what='stepping again', children=both)
        for child in both:
            child.proc.send_signal(signal.SIGINT)
        for child in both:
            assert child.wait(30) == 0, child.output[-2000:]


def test_an_executor_not_known_is_refused_at_start(ros_env, tmp_path):
    with Children(ros_env, tmp_path) as kids:
        ctl = kids.start('control', node_argv('control_profiles', '--params-file', str(PAPER),
                                              '-p', 'executor:=multi_threaded'))
        assert ctl.wait() == 2
    assert "executor = 'multi_threaded'" in ctl.stderr
    assert "allowed: one of 'single_threaded', 'events'" in ctl.stderr


def test_an_executor_this_rclpy_lacks_is_refused_not_replaced(ros_env, monkeypatch):
    context = Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']), args=[])
    try:
        node = rclpy.create_node('executor_probe', context=context)
        monkeypatch.setitem(sys.modules, 'rclpy.experimental', None)   # as before Jazzy
        with pytest.raises(ParameterError, match='executor = .events.: this rclpy has no '
                           r'rclpy.experimental.EventsExecutor .*allowed: single_threaded'):
            _ros.make_executor(node, 'events')
        assert node.executor is None
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
