"""The shipped RViz config and Foxglove layout: they parse, and name only the contract's topics
(and fields those topics' types have)."""
from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import yaml

from crane_sim import contract
from crane_sim.bag.typestore import jazzy_typestore

REPO = Path(__file__).resolve().parents[2]
RVIZ = REPO / 'config' / 'rviz' / 'crane_sim.rviz'
FOXGLOVE = REPO / 'config' / 'foxglove' / 'crane_sim_layout.json'
CONTRACT = {('/' + t.name.lstrip('/')): t.msgtype for t in contract.STATE_TOPICS + (
    contract.CLOCK, contract.DIAGNOSTICS, contract.TF, contract.ROBOT_DESCRIPTION)
    + contract.STABILITY_TOPICS}


def _walk(node: Any, key: str | None = None) -> Any:
    """(key, value) of every mapping entry, depth first."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield k, v
            yield from _walk(v, k)
    elif isinstance(node, list):
        for item in node:
            yield from _walk(item, key)


def _has_field_path(msgtype: str, path: list[str]) -> bool:
    store = jazzy_typestore()
    for name in path:
        name = name.split('[')[0]   # position[1]: an element of the array position
        fields = dict(store.fielddefs[msgtype][1])
        if name not in fields:
            return False
        kind, detail = fields[name]
        msgtype = detail if isinstance(detail, str) else msgtype
    return True


def test_rviz_config_shows_the_crane_tf_and_markers_in_world() -> None:
    config = yaml.safe_load(RVIZ.read_text())
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'world'
    displays = {d['Class']: d for d in manager['Displays']}
    assert {'rviz_default_plugins/RobotModel', 'rviz_default_plugins/TF',
            'rviz_default_plugins/MarkerArray'} <= set(displays)
    robot = displays['rviz_default_plugins/RobotModel']
    assert robot['Description Source'] == 'Topic'
    # robot_description is published once: only a transient-local subscription gets it.
    assert robot['Description Topic']['Durability Policy'] == 'Transient Local'
    assert robot['Description Topic']['Reliability Policy'] == 'Reliable'
    topics = [v['Value'] for k, v in _walk(manager['Displays'])
              if k.endswith('Topic') and isinstance(v, dict)]
    pads = ['/' + t.name for t in contract.OUTRIGGER_TOPICS]
    assert sorted(topics) == sorted(['/markers', '/robot_description',
                                     '/' + contract.CENTER_OF_PRESSURE.name, *pads])
    for topic in topics:
        assert topic in CONTRACT, topic
    assert CONTRACT['/markers'] == 'visualization_msgs/msg/MarkerArray'


def test_rviz_config_draws_each_pad_wrench_in_its_frame() -> None:
    """A Wrench display per outrigger pad, on its topic (WrenchStamped, whose frame is the pad's
    URDF link), and a PointStamped display of the centre of pressure."""
    displays = yaml.safe_load(RVIZ.read_text())['Visualization Manager']['Displays']
    wrenches = [d for d in displays if d['Class'] == 'rviz_default_plugins/Wrench']
    assert [d['Topic']['Value'] for d in wrenches] == [
        '/' + t.name for t in contract.OUTRIGGER_TOPICS]
    for display in wrenches:
        assert CONTRACT[display['Topic']['Value']] == 'geometry_msgs/msg/WrenchStamped'
        # 1.5 kN a pad: an arrow of about half a metre, neither lost nor through the boom.
        assert 0.2 < 1500 * display['Force Arrow Scale'] < 1.0
    points = [d for d in displays if d['Class'] == 'rviz_default_plugins/PointStamped']
    assert [d['Topic']['Value'] for d in points] == ['/' + contract.CENTER_OF_PRESSURE.name]


def test_foxglove_layout_names_contract_topics_and_fields() -> None:
    layout = json.loads(FOXGLOVE.read_text())
    panels = layout['configById']
    kinds = sorted(pid.split('!')[0] for pid in panels)
    assert kinds == ['3D', 'DiagnosticStatusPanel', 'DiagnosticSummary', 'Plot', 'Plot',
                     'Plot', 'Plot']
    # The layout tree places exactly the configured panels.
    placed = [v for k, v in _walk(layout['layout']) if k in ('first', 'second')
              and isinstance(v, str)]
    assert sorted(placed) == sorted(panels)
    three_d = panels['3D!crane']
    urdf = next(layer for layer in three_d['layers'].values()
                if layer['layerId'] == 'foxglove.Urdf')
    assert urdf['sourceType'] == 'topic' and urdf['topic'] == '/robot_description'
    assert three_d['followTf'] == 'world'
    named = [urdf['topic'], *three_d['topics']]
    named += [p['topicToRender'] for p in panels.values() if 'topicToRender' in p]
    paths = [path['value'] for p in panels.values() for path in p.get('paths', [])]
    assert any(p.startswith('/load/sway.') for p in paths)
    assert any(p.startswith('/rope/wrench.') for p in paths)
    for path in paths:
        match = re.fullmatch(r'(/[a-z0-9_/]+)\.([a-z_.]+(?:\[\d\])?)', path)
        assert match, path
        topic, fields = match.groups()
        assert topic in CONTRACT, topic
        assert _has_field_path(CONTRACT[topic], fields.split('.')), path
        named.append(topic)
    for topic in named:
        assert topic in CONTRACT, topic
    assert panels['DiagnosticStatusPanel!crane']['selectedName'] == 'crane_dynamics'


def test_foxglove_layout_plots_the_pad_forces_and_the_margin() -> None:
    """The pads' plot holds R_1..R_4 (force z of each pad's wrench), the margin plot the
    elements of crane/load_moment that its names say are d and u; the 3D panel shows the
    markers' outriggers namespace (the pads' force lines: Foxglove's 3D panel draws no
    WrenchStamped)."""
    panels = json.loads(FOXGLOVE.read_text())['configById']
    pads = [p['value'] for p in panels['Plot!pads']['paths']]
    assert pads == [f'/{t.name}.wrench.force.z' for t in contract.OUTRIGGER_TOPICS]
    names = contract.LOAD_MOMENT_NAMES
    margin = {p['label']: p['value'] for p in panels['Plot!margin']['paths']}
    topic = '/' + contract.LOAD_MOMENT.name
    assert margin['margin d, m'] == f'{topic}.position[{names.index("tipping_margin_m")}]'
    assert margin['utilisation u'] == f'{topic}.position[{names.index("utilisation")}]'
    markers = panels['3D!crane']['topics']['/markers']
    assert markers['namespaces']['outriggers']['visible'] is True
