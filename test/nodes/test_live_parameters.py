"""Live parameter changes through a real SetParameters client in another process: each value
is accepted exactly when the same value at start would be, and the node goes on stepping (a
real_time_factor of 1e-300 once killed crane_dynamics through an unbounded pacing wait)."""
from __future__ import annotations

from typing import Any

import pytest
from fuzz_cases import live_values
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_helpers import PAPER, Children, Observer, node_argv, stamp_ns
from rosgraph_msgs.msg import Clock

from crane_sim.errors import ParameterError
from crane_sim.model import schema
from crane_sim.model.schema import DYNAMICS_NODE
from crane_sim.nodes.dynamics import LIVE_PARAMETERS, checked
from crane_sim.params_file import node_parameters, read_params_files

NS = 1_000_000_000
_KIND = {'float': float, 'int': int, 'bool': bool, 'str': str}


@pytest.fixture
def observer(ros_env):  # type: ignore[no-untyped-def]
    obs = Observer(ros_env)
    yield obs
    obs.close()


def set_(observer: Observer, node: str, name: str, value: Any) -> Any:
    msg = Parameter(name, value=value).to_parameter_msg()
    req = SetParameters.Request(parameters=[msg])
    return observer.call(SetParameters, f'/{node}/set_parameters', req).results[0]


def accepted_at_start(spec: schema.ParamSpec, value: Any, file: dict[str, Any]) -> bool:
    """Whether crane_dynamics would start with value (rclpy's typing, then the one check)."""
    kind = _KIND[spec.kind]
    if type(value) is not kind:   # rclpy refuses another type, at start as when set
        return False
    flat = {s.name: file.get(s.name, s.default) for s in schema.DYNAMICS}
    own = {s.name: s.default for s in schema.DYNAMICS_NODE_ONLY}
    (own if spec.name in own else flat)[spec.name] = value
    try:
        checked(flat, own)
    except ParameterError:
        return False
    return True


def test_every_live_value_is_checked_as_at_start(ros_env, tmp_path, observer):  # type: ignore[no-untyped-def]  # noqa: E501
    file = node_parameters(read_params_files([PAPER]), DYNAMICS_NODE)
    specs = [s for s in schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY
             if s.name in LIVE_PARAMETERS and s.kind in _KIND]
    observer.subscribe('clock', Clock)
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('dynamics', node_argv('dynamics', '--params-file', str(PAPER),
                                                '-p', 'real_time_factor:=1.0'))
        observer.spin_until(lambda: observer.last('clock'), what='clock', children=[node])
        tried = 0
        for spec in specs:
            before = file.get(spec.name, spec.default)
            for label, value in live_values(spec):
                result = set_(observer, 'crane_dynamics', spec.name, value)
                expected = accepted_at_start(spec, value, file)
                assert result.successful == expected, (spec.name, label, value, result.reason)
                if not result.successful and type(value) is _KIND[spec.kind]:
                    assert spec.name in result.reason and 'allowed' in result.reason
                if result.successful:   # back to where it was, for the next value
                    assert set_(observer, 'crane_dynamics', spec.name, before).successful
                tried += 1
            assert node.alive(), node.output[-2000:]
        assert tried > 50
        # The slowest factor allowed: a step every 20 s of wall time, waited in slices, so a
        # new factor takes effect at once and the crane steps on.
        assert set_(observer, 'crane_dynamics', 'real_time_factor', 1e-3).successful
        assert set_(observer, 'crane_dynamics', 'real_time_factor', 1e-300).reason
        assert set_(observer, 'crane_dynamics', 'real_time_factor', 2.0).successful
        now = stamp_ns(observer.last('clock'))
        observer.spin_until(lambda: stamp_ns(observer.last('clock')) > now + NS // 2,
                            what='stepping at factor 2 again', children=[node])
        assert node.alive()
    assert 'Traceback' not in node.output


def test_a_node_whose_options_are_read_at_start_refuses_a_live_change(ros_env, tmp_path, observer):  # type: ignore[no-untyped-def]  # noqa: E501
    recorder = node_argv('recorder', '--params-file', str(PAPER.parent / 'recorder.yaml'),
                         '-p', f'output:={tmp_path / "bag"}')
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('recorder', recorder)
        for name, value in (('flush_period_s', 1e-300), ('output', '/proc/x'),
                            ('qos_depth', 5), ('compression', 'none')):
            result = set_(observer, 'recorder', name, value)
            assert not result.successful and 'read-only' in result.reason, (name, result)
        assert node.alive()
    assert 'Traceback' not in node.output


def test_control_profiles_checks_a_live_change_as_at_start(ros_env, tmp_path, observer):  # type: ignore[no-untyped-def]  # noqa: E501
    from crane_sim.nodes._ros import AT_START_ONLY
    from crane_sim.nodes.control_profiles import checked_cycle, crane_parameters
    crane = crane_parameters([str(PAPER)])
    file = node_parameters(read_params_files([PAPER]), 'control_profiles')
    flat = {s.name: file.get(s.name, s.default) for s in schema.CONTROL_PROFILES}
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('control', node_argv('control_profiles', '--params-file', str(PAPER)))
        for spec in schema.CONTROL_PROFILES:
            if spec.kind not in _KIND:
                continue
            for label, value in live_values(spec):
                result = set_(observer, 'control_profiles', spec.name, value)
                try:
                    ok = (type(value) is _KIND[spec.kind] and spec.name not in AT_START_ONLY
                          and bool(checked_cycle({**flat, spec.name: value}, crane)))
                except ParameterError:
                    ok = False
                assert result.successful == ok, (spec.name, label, value, result.reason)
                if ok:
                    assert set_(observer, 'control_profiles', spec.name, flat[spec.name]
                                ).successful
            assert node.alive(), node.output[-2000:]
    assert 'Traceback' not in node.output
