"""The crane on its outriggers in a bag (docs/interface.md): crane/outrigger_N/wrench,
crane/center_of_pressure and crane/load_moment, read back by mcap's own ROS 2 decoder (not
crane_sim's reader), against the run's output columns and against statics."""
from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest
from conftest import CONFIG
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from crane_sim import contract
from crane_sim.cli import main
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate
from crane_sim.runs.trajectory import trajectory_from_bag

DURATION_S = 6.0
FILES = [CONFIG / 'paper_cycle.yaml', CONFIG / 'loads' / 'paper_body_1.yaml']
NS = 1_000_000_000


def _messages(bag):  # type: ignore[no-untyped-def]
    (path,) = sorted(bag.glob('*.mcap'))
    with path.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            yield schema.name, channel.topic, message.log_time, decoded


def _simulated(out, *overrides: str):  # type: ignore[no-untyped-def]
    args = ['simulate', *map(str, FILES), '--output', str(out), '--duration', str(DURATION_S),
            '-p', 'load.coupling:=full']
    for item in overrides:
        args += ['-p', item]
    assert main(args) == 0
    return out / 'bag'


@pytest.fixture(scope='module')
def runs(tmp_path_factory):  # type: ignore[no-untyped-def]
    """6 s of the paper's cycle (body 1, full coupling; the slew starts at once) through
    crane-sim simulate, with the stability outputs on (the default) and off, and the same run
    in-process."""
    base = tmp_path_factory.mktemp('stability')
    on = _simulated(base / 'on')
    off = _simulated(base / 'off', 'stability.outputs:=false')
    sc = load_scenario(FILES, overrides={'load.coupling': 'full'})
    return on, off, sc, simulate(sc.dynamics, sc.cycle, duration_s=DURATION_S)


def test_pad_wrenches_cop_and_load_moment_are_the_run_columns(runs):  # type: ignore
    """Each step: pad N's wrench in frame outrigger_pad_N, force z = R_N exactly (the same
    float64), no other component; the centre of pressure at (cop_x, cop_y, 0) in world; the
    load moment's names and values as contract.LOAD_MOMENT_NAMES say."""
    on, _, _, run = runs
    index = {int(t): k for k, t in enumerate(run.t_ns)}
    seen: dict[str, int] = defaultdict(int)
    types = {t.name: t.msgtype for t in contract.STABILITY_TOPICS}
    for schema, topic, log_time, msg in _messages(on):
        name = topic.lstrip('/')
        if name not in types:
            continue
        assert schema == types[name], (schema, name)
        k = index[log_time]
        assert msg.header.stamp.sec * NS + msg.header.stamp.nanosec == log_time
        seen[name] += 1
        if name in [t.name for t in contract.OUTRIGGER_TOPICS]:
            n = int(name.split('_')[1].split('/')[0])
            assert msg.header.frame_id == f'outrigger_pad_{n}'
            force, torque = msg.wrench.force, msg.wrench.torque
            assert force.z == run[f'pad_force_{n}'][k]
            assert (force.x, force.y, torque.x, torque.y, torque.z) == (0.0,) * 5
        elif name == contract.CENTER_OF_PRESSURE.name:
            assert msg.header.frame_id == 'world'
            assert (msg.point.x, msg.point.y, msg.point.z) == (
                run['cop_x'][k], run['cop_y'][k], 0.0)
        else:
            assert list(msg.name) == list(contract.LOAD_MOMENT_NAMES)
            assert list(msg.position) == [run[c][k] for c in contract.LOAD_MOMENT_COLUMNS]
            assert list(msg.velocity) == [] and list(msg.effort) == []
    assert dict(seen) == {t.name: len(run.t_ns) for t in contract.STABILITY_TOPICS}
    # The run is not trivial: the slew's start moves the centre of pressure off the axis.
    assert np.ptp(run['cop_y']) > 1e-3 and np.ptp(run['pad_force_1']) > 1.0


def test_pad_forces_at_their_tf_frames_balance_the_centre_of_pressure(runs):  # type: ignore
    """Statics from the bag alone: at every step the pads carry W (support_load), and
    sum_j R_j p_j = (sum_j R_j) p, with p_j the pad frames' origins taken from /tf_static
    (world -> base_link -> outrigger_pad_j: fixed joints) and p from crane/center_of_pressure.
    Tolerance 1e-12 m on the moment over the load: the rounding of four products of about
    1.5 kN and 1.2 m."""
    on, _, _, run = runs
    pads: dict[int, list[float]] = {}
    cop: dict[int, tuple[float, float]] = {}
    fixed: dict[str, np.ndarray] = {}
    for _, topic, log_time, msg in _messages(on):
        if topic.startswith('/crane/outrigger_'):
            n = int(topic.split('_')[1].split('/')[0])
            pads.setdefault(log_time, [0.0] * 4)[n - 1] = msg.wrench.force.z
        elif topic == '/crane/center_of_pressure':
            cop[log_time] = (msg.point.x, msg.point.y)
        elif topic == '/tf_static':
            for tr in msg.transforms:
                p = tr.transform.translation
                fixed[tr.child_frame_id] = np.array([p.x, p.y, p.z])
    assert len(pads) == len(cop) == len(run.t_ns)
    base = fixed['base_link']
    worst = 0.0
    for t, forces in pads.items():
        total = sum(forces)
        assert total == pytest.approx(run['support_load'][int(np.searchsorted(run.t_ns, t))],
                                      rel=1e-12)
        moment = sum(f * (base + fixed[f'outrigger_pad_{n}'])[:2]
                     for n, f in enumerate(forces, start=1))
        worst = max(worst, float(np.abs(moment - total * np.array(cop[t])).max()) / total)
    assert worst < 1e-12, worst


def test_the_load_moment_indicator_is_in_the_diagnostics(runs):  # type: ignore
    """Each diagnostics message holds the crane's status first and the indicator's second,
    whose values are the load moment's at that step."""
    on, off, _, run = runs
    index = {int(t): k for k, t in enumerate(run.t_ns)}
    count = 0
    for _, topic, log_time, msg in _messages(on):
        if topic != '/diagnostics':
            continue
        crane, indicator = msg.status
        assert crane.name == 'crane_dynamics'
        assert indicator.name == contract.LOAD_MOMENT_STATUS
        values = {kv.key: kv.value for kv in indicator.values}
        k = index[log_time]
        assert float(values['utilisation']) == pytest.approx(run['utilisation'][k], rel=1e-8)
        assert float(values['tipping_margin_m']) == pytest.approx(run['tipping_margin'][k],
                                                                  rel=1e-8)
        assert values['critical_edge'] == contract.EDGE_NAMES[int(run['critical_edge'][k])]
        assert values['limiter_active'] == 'false' and values['tipped'] == 'no'
        # The paper's cycle stays far below the rated load: OK.
        assert indicator.level == contract.DIAGNOSTIC_OK
        count += 1
    assert count == int(DURATION_S) + 1
    assert all(len(msg.status) == 1 for _, topic, _, msg in _messages(off)
               if topic == '/diagnostics')


def test_stability_off_publishes_none_of_it_and_changes_nothing_else(runs):  # type: ignore
    """stability.outputs false: no crane/* topic; every other state topic carries the same
    values as with it on (the markers lose the outriggers' two)."""
    on, off, _, _ = runs
    by_topic: dict[str, dict[str, list]] = {'on': defaultdict(list), 'off': defaultdict(list)}
    for label, bag in (('on', on), ('off', off)):
        for _, topic, _time, msg in _messages(bag):
            if topic in ('/load/hook', '/rope/wrench', '/joint_states'):
                by_topic[label][topic].append(str(msg))
            elif topic == '/markers':
                by_topic[label][topic].append(len(msg.markers))
            else:
                by_topic[label][topic]
    assert not [t for t in by_topic['off'] if t.startswith('/crane/')]
    assert {t for t in by_topic['on'] if t.startswith('/crane/')} == {
        '/' + t.name for t in contract.STABILITY_TOPICS}
    for topic in ('/load/hook', '/rope/wrench', '/joint_states'):
        assert by_topic['on'][topic] == by_topic['off'][topic], topic
    assert {n for n in by_topic['on']['/markers']} == {n + 2 for n in by_topic['off']['/markers']}


def test_bag_export_rebuilds_the_stability_columns(runs, tmp_path):  # type: ignore
    """trajectory_from_bag (bag export, plot, metrics) re-evaluates the stability columns
    from the bag's state and stored parameters: they equal the run's to the rounding of the
    state's float64 round trip (1e-6 N on kN forces, 1e-9 m on the margin)."""
    on, _, _, run = runs
    back, params = trajectory_from_bag(on)
    assert params.stability.outputs
    for n in range(1, 5):
        np.testing.assert_allclose(back[f'pad_force_{n}'], run[f'pad_force_{n}'], rtol=0,
                                   atol=1e-6)
    for name, atol in (('tipping_margin', 1e-9), ('cop_x', 1e-9), ('cop_y', 1e-9),
                       ('utilisation', 1e-9), ('critical_edge', 0.0)):
        np.testing.assert_allclose(back[name], run[name], rtol=0, atol=atol, err_msg=name)
    csv = tmp_path / 'export.csv'
    assert main(['bag', 'export', str(on), '--csv', str(csv)]) == 0
    table = np.genfromtxt(csv, delimiter=',', names=True)
    for column in ('pad_force_1', 'pad_force_4', 'support_load', 'cop_x', 'tipping_margin',
                   'critical_edge', 'tipping_load', 'utilisation', 'pad_friction_x',
                   'limiter_active'):
        assert column in table.dtype.names, column
    np.testing.assert_allclose(table['pad_force_2'], run['pad_force_2'], rtol=1e-11)
