"""crane_dynamics with four slings and wind (config/scenarios/four_slings_crosswind.yaml):
the extra topics and markers, and the live wind on topic `wind` while fresh."""
from __future__ import annotations

import pytest
from geometry_msgs.msg import Vector3Stamped
from ros_helpers import PAPER, Children, Observer, node_argv

from crane_sim import contract
from crane_sim.nodes import conversions

FILE = PAPER.parent / 'scenarios' / 'four_slings_crosswind.yaml'


@pytest.fixture
def observer(ros_env):
    obs = Observer(ros_env)
    yield obs
    obs.close()


def test_four_slings_and_live_wind(ros_env, tmp_path, observer):
    extra = contract.SLING_TOPICS + (contract.HOOK_BLOCK, contract.DRAG)
    for t in extra + (contract.STATE_TOPICS[-1],):
        observer.subscribe(t.name, conversions.msg_class(t.msgtype))
    wind_pub = observer.node.create_publisher(Vector3Stamped, contract.WIND.name, 10)
    # Still air configured, so the drag comes from the live wind alone; 0.5 s freshness.
    args = ('--params-file', str(FILE), '-p', 'real_time_factor:=1.0',
            '-p', 'wind.mean_speed_m_per_s:=0.0', '-p', 'wind.gust_speed_m_per_s:=0.0',
            '-p', 'wind.live_timeout_s:=0.5', '-p', 'initial_load.eta_m:=0.0')
    with Children(ros_env, tmp_path) as kids:
        node = kids.start('dynamics', node_argv('dynamics', *args))
        observer.spin_until(lambda: all(observer.messages[t.name] for t in extra),
                            what='the four-sling and drag topics', children=[node])
        graph = dict(observer.node.get_topic_names_and_types())
        for t in extra:
            assert graph['/' + t.name] == [t.msgtype]
        # Hanging below the tip, started with every line unstretched: after the first bounce
        # (2 s; it decays at about 5/s) the slings hold the load up, about m g together.
        first = contract.SLING_TOPICS[0].name
        observer.spin_until(lambda: len(observer.messages[first]) > 100, what='2 s of steps',
                            children=[node])
        lift = sum(observer.last(t.name).wrench.force.z for t in contract.SLING_TOPICS)
        assert 0.8 * 50 * 9.81 < lift < 1.2 * 50 * 9.81
        assert abs(observer.last(contract.DRAG.name).wrench.force.x) < 1.0
        assert len(observer.last('markers').markers) == 7 + 2   # + the outriggers'

        def drag_x() -> float:
            return observer.last(contract.DRAG.name).wrench.force.x

        msg = Vector3Stamped()
        msg.header.frame_id = 'world'
        msg.vector.x = 10.0

        def blowing() -> bool:
            wind_pub.publish(msg)
            return drag_x() > 10.0
        # 10 m/s along +x on the 0.5 m cube's face: 1/2 rho C_d A W^2 = 16 N.
        observer.spin_until(blowing, what='drag from the live wind', children=[node])
        assert drag_x() < 20.0
        # Messages stop: after 0.5 s of simulation time the configured still air is back.
        observer.spin_until(lambda: abs(drag_x()) < 1.0, what='the live wind going stale',
                            children=[node])
        assert node.alive()
