"""Offline bags: `crane-sim simulate` writes the contract's topics, read back independently."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import CONFIG
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from crane_sim.cli import main
from crane_sim.contract import JOINT_NAMES, STATE_TOPICS
from crane_sim.model.enums import Coupling
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate
from crane_sim.runs.trajectory import trajectory_from_bag

DURATION_S = 4.0


@pytest.fixture(scope='module')
def offline(tmp_path_factory):  # type: ignore[no-untyped-def]
    """A 4 s run of body 3, full coupling, through the CLI, and the same run in-process."""
    out = tmp_path_factory.mktemp('simulate')
    files = [CONFIG / 'paper_cycle.yaml', CONFIG / 'loads' / 'paper_body_3.yaml']
    rc = main(['simulate', *map(str, files), '--output', str(out), '--csv', '--duration',
               str(DURATION_S), '-p', 'load.coupling:=full'])
    assert rc == 0
    sc = load_scenario(files, overrides={'load.coupling': 'full'})
    return out, sc, simulate(sc.dynamics, sc.cycle, duration_s=DURATION_S)


def _mcap_messages(bag):  # type: ignore[no-untyped-def]
    (path,) = sorted(bag.glob('*.mcap'))
    with path.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            yield schema.name, channel.topic, message.log_time, decoded


def test_bag_has_every_contract_topic_once_per_step(offline):  # type: ignore[no-untyped-def]
    out, sc, run = offline
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    for schema, topic, _, _ in _mcap_messages(out / 'bag'):
        counts[topic] = counts.get(topic, 0) + 1
        types[topic] = schema
    steps = len(run.t_ns)
    assert steps == int(DURATION_S * sc.dynamics.rate_hz) + 1
    for topic in STATE_TOPICS:
        assert counts['/' + topic.name] == steps
        assert types['/' + topic.name] == topic.msgtype
    assert counts['/clock'] == steps
    # Diagnostics at 1 Hz of simulation time: 0, 1, 2, 3, 4 s.
    assert counts['/diagnostics'] == int(DURATION_S * sc.options.diagnostics_rate_hz) + 1


def test_mcap_reader_sees_the_run_values_at_their_times(offline):  # type: ignore[no-untyped-def]
    """The mcap library with mcap-ros2-support, not crane_sim's reader, decodes the bag:
    values equal the in-process run to float64 rounding (1e-12), stamps equal log times."""
    out, _, run = offline
    hook = {t: k for k, t in enumerate(run.t_ns)}
    seen = 0
    for _, topic, log_time, msg in _mcap_messages(out / 'bag'):
        if topic == '/load/hook':
            k = hook[log_time]
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert stamp == log_time
            assert msg.header.frame_id == 'world'
            got = [msg.point.x, msg.point.y, msg.point.z]
            np.testing.assert_allclose(got, run.vector('hook')[k], rtol=0, atol=1e-12)
            seen += 1
        elif topic == '/joint_states' and log_time == run.t_ns[-1]:
            assert list(msg.name) == list(JOINT_NAMES)
            assert msg.position[0] == pytest.approx(run['slew'][-1], abs=1e-12)
            assert msg.position[2] == pytest.approx(run['boom_angle'][-1], abs=1e-12)
        elif topic == '/rope/wrench':
            k = hook[log_time]
            force = np.array([msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z])
            assert np.linalg.norm(force) == pytest.approx(run['tension'][k], rel=1e-9, abs=1e-9)
    assert seen == len(run.t_ns)


def test_bag_reads_back_into_the_same_trajectory(offline):  # type: ignore[no-untyped-def]
    """Export rebuilds every section 7 quantity from the messages and the stored parameters;
    tension is re-evaluated from the state, so it agrees to the rounding of k e (1e-6 N)."""
    out, _, run = offline
    back, params = trajectory_from_bag(out / 'bag')
    assert params.load.coupling is Coupling.FULL
    np.testing.assert_array_equal(back.t_ns, run.t_ns)
    for name in ('hook_x', 'com_z', 'psi', 'theta', 'phi', 'sway_radial', 'energy', 'zeta',
                 'slew_accel', 'tip_vx'):
        np.testing.assert_allclose(back[name], run[name], rtol=1e-9, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(back['tension'], run['tension'], rtol=1e-9, atol=1e-6)
    csv = np.genfromtxt(out / 'trajectory.csv', delimiter=',', names=True)
    np.testing.assert_allclose(csv['hook_z'], run['hook_z'], rtol=1e-11)


def test_simulate_refuses_a_bad_parameter_with_its_name(tmp_path, capsys):  # type: ignore
    rc = main(['simulate', str(CONFIG / 'paper_cycle.yaml'), '--output', str(tmp_path),
               '-p', 'rope.stiffness_n_per_m:=-5.0'])
    err = capsys.readouterr().err
    assert rc == 2
    assert 'rope.stiffness_n_per_m = -5.0 N/m' in err
    assert 'allowed' in err and 'Traceback' not in err
    assert not (tmp_path / 'bag').exists()
