"""Through real processes: the bag `crane-sim run` records holds robot_description, and
yourdfpy's FK of it at the recorded joint_states equals the recorded /tf and boom/tip, and its
fixed joints the recorded /tf_static; replay
offers the description transient local, so a late subscriber (RViz, Foxglove) gets it."""
from __future__ import annotations

import sys
from pathlib import Path

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parents[1] / 'nodes'))
from ros_helpers import CONFIG, Children, Observer, node_argv, short_cycle  # noqa: E402
from urdf_check import compare_bag, load_urdf  # noqa: E402

from crane_sim.bag.reader import BagReader  # noqa: E402
from crane_sim.description.urdf import crane_urdf  # noqa: E402
from crane_sim.launcher import run_graph  # noqa: E402
from crane_sim.model.scenario import load_scenario  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_recorded_run_matches_yourdfpy_and_replays_latched(in_domain, tmp_path):  # type: ignore[no-untyped-def]  # noqa: E501
    files = short_cycle(tmp_path)
    lines: list[str] = []
    out = tmp_path / 'run'
    assert run_graph(files, out, log=lines.append).bag == out / 'bag', '\n'.join(lines)
    bag = out / 'bag'
    with BagReader(bag) as reader:
        topics = {t.name: t for t in reader.topics}
    description = topics['/robot_description']
    assert description.message_count == 1
    assert all(o['durability'] == 'transient_local' for o in description.offered_qos_profiles)
    params = load_scenario(files).dynamics
    result = compare_bag(bag, params.crane.cylinder_boom_distance_m)
    assert result.description == crane_urdf(params)
    assert result.steps == 201
    assert result.children == result.urdf_links
    # The fixed joints (read from the URDF by yourdfpy, whatever links it has) once on
    # /tf_static, latched; /tf only the moving ones.
    assert result.static_messages == 1
    assert result.fixed_links and result.static_children == result.fixed_links
    assert result.tf_children == result.urdf_links - result.fixed_links
    static = topics['/tf_static']
    assert all(o['durability'] == 'transient_local' for o in static.offered_qos_profiles)
    assert result.translation_m < 1e-9, result
    assert result.rotation < 1e-9, result
    assert result.tip_m < 1e-9, result
    assert result.cylinder_pins_m < 1e-9, result

    # Replay the bag: a subscriber that joins after robot_description went out still gets it.
    with Children(in_domain, tmp_path) as kids:
        observer = Observer(in_domain)
        try:
            first: list[String] = []
            observer.node.create_subscription(String, 'robot_description', first.append,
                                              LATCHED)
            replay = kids.start('replay', node_argv(
                'replay', '--params-file', str(CONFIG / 'replay.yaml'), '-p', f'bag:={bag}',
                '-p', 'exit_when_done:=false'))
            observer.spin_until(lambda: first, what='robot_description', children=[replay])
            late: list[String] = []
            observer.node.create_subscription(String, 'robot_description', late.append,
                                              LATCHED)
            observer.spin_until(lambda: late, what='robot_description, late',
                                children=[replay])
        finally:
            observer.close()
    assert late[0].data == first[0].data == result.description
    assert load_urdf(late[0].data).base_link == 'world'
