"""The crane's URDF (crane_sim.description) read by yourdfpy, an independent URDF library:
its forward kinematics equals what crane_sim publishes, offline and in-process."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from urdf_check import compare_bag, load_urdf  # noqa: E402

from crane_sim.cli import main  # noqa: E402
from crane_sim.contract import JOINT_NAMES, ContractMessages  # noqa: E402
from crane_sim.description.kinematics import (  # noqa: E402
    ForwardKinematics,
    crane_joint_positions,
)
from crane_sim.description.urdf import (  # noqa: E402
    MIN_SIZE_M,
    MOVING_JOINTS,
    CraneDescription,
    DescriptionError,
    crane_description,
)
from crane_sim.model.scenario import load_scenario  # noqa: E402
from crane_sim.model.system import simulate  # noqa: E402
from crane_sim.runs.offline import write_trajectory_bag  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / 'config' / 'paper_cycle.yaml'
FK_TOLERANCE_M = 1e-9
"""The issue's bound; float64 rounding of a few rotations about 3 m gives about 1e-15 m."""


@pytest.fixture(scope='module')
def params():  # type: ignore[no-untyped-def]
    return load_scenario([PAPER]).dynamics


def test_offline_bag_tf_and_tip_equal_yourdfpy_fk(tmp_path, params):  # type: ignore[no-untyped-def]
    """A 25 s offline run (slew, luffing cylinder and telescope move): every /tf and /tf_static
    joint transform, boom/tip and the cylinder's upper pin equal yourdfpy's FK to 1e-9 m."""
    sc = load_scenario([PAPER])
    run = simulate(sc.dynamics, sc.cycle, duration_s=25.0, method='fixed_step')
    bag = write_trajectory_bag(tmp_path / 'bag', sc.dynamics, run)
    result = compare_bag(bag, params.crane.cylinder_boom_distance_m)
    assert result.steps == len(run.t_ns)
    assert result.children == result.urdf_links   # /tf and /tf_static: every crane link
    # The fixed joints as yourdfpy reads them from the URDF, once on /tf_static; /tf the rest.
    assert result.static_messages == 1 and result.static_children == result.fixed_links
    assert result.tf_children == result.urdf_links - result.fixed_links
    assert result.translation_m < FK_TOLERANCE_M, result
    assert result.rotation < FK_TOLERANCE_M, result
    assert result.tip_m < FK_TOLERANCE_M, result
    assert result.cylinder_pins_m < FK_TOLERANCE_M, result
    # The run moved every joint (else agreement at one pose would prove little).
    for column in ('slew', 'luff_cylinder', 'telescope'):
        assert np.ptp(run[column]) > 0.1, column


def test_urdf_joints_are_the_contract_names(params):  # type: ignore[no-untyped-def]
    urdf = load_urdf(crane_description(params).to_urdf())
    assert set(urdf.actuated_joint_names) == set(MOVING_JOINTS)
    assert set(MOVING_JOINTS) <= set(JOINT_NAMES)
    assert set(JOINT_NAMES) - set(MOVING_JOINTS) == {'winch'}   # the rope: no rigid link
    assert urdf.base_link == 'world'
    assert 'base_link' in urdf.link_map   # REP 105


def test_frame_prefix_names_every_link(params):  # type: ignore[no-untyped-def]
    desc = crane_description(params, 'crane1/')
    assert all(link.name.startswith('crane1/') for link in desc.links)
    assert [j.name for j in desc.joints] == [j.name for j in crane_description(params).joints]
    urdf = load_urdf(desc.to_urdf())
    assert urdf.base_link == 'crane1/world'
    contract = ContractMessages(params, 'crane1/')
    row = simulate(params, load_scenario([PAPER]).cycle, duration_s=0.1).table[-1]
    frames = {tr['child_frame_id'] for tr in contract.transforms(0, row)['transforms']}
    static = {tr['child_frame_id'] for tr in contract.static_transforms(0)['transforms']}
    fixed = {j.child for j in urdf.robot.joints if j.type == 'fixed'}   # yourdfpy's reading
    assert static == fixed and 'crane1/base_link' in static
    assert frames == {link.name for link in desc.links} - {'crane1/world'} - fixed | {
        'crane1/load'}


def test_cylinder_joints_follow_the_pin_triangle(params):  # type: ignore[no-untyped-def]
    """At any boom angle the rod's end (s along the barrel from the base pin A) lands on the
    boom's pin at d; the tilt's rate is the derivative of the tilt (central difference)."""
    crane = params.crane
    fk = ForwardKinematics(crane_description(params))
    for alpha_deg in (-10.0, 20.0, 52.0, 75.0):
        alpha = math.radians(alpha_deg)
        poses = fk.link_poses(crane_joint_positions(crane, 0.3, crane.cylinder_length(alpha),
                                                    alpha, 2.4))
        pin = poses['boom'] @ np.array([crane.cylinder_boom_distance_m, 0, 0, 1.0])
        assert np.abs(poses['luff_cylinder_rod'][:3, 3] - pin[:3]).max() < 1e-12
        h = 1e-6
        numeric = (crane.cylinder_tilt(alpha + h) - crane.cylinder_tilt(alpha - h)) / (2 * h)
        assert crane.cylinder_tilt_rate(alpha, 1.0) == pytest.approx(numeric, rel=1e-8)


def test_urdf_round_trips_and_sizes_are_valid(params):  # type: ignore[no-untyped-def]
    desc = crane_description(params)
    assert CraneDescription.from_urdf(desc.to_urdf()) == desc
    sizes = [v for link in desc.links for vis in link.visuals for v in vis.size]
    assert min(sizes) >= MIN_SIZE_M


def test_a_heel_below_the_ground_still_gives_valid_geometry(params):  # type: ignore[no-untyped-def]
    import dataclasses
    crane = dataclasses.replace(params.crane, heel_pivot_m=(-0.2, 0.0, -0.5))
    desc = crane_description(dataclasses.replace(params, crane=crane))
    sizes = [v for link in desc.links for vis in link.visuals for v in vis.size]
    assert min(sizes) >= MIN_SIZE_M
    load_urdf(desc.to_urdf())   # yourdfpy accepts it


@pytest.mark.parametrize('text, words', [
    ('not xml <', 'not XML'),
    ('<launch/>', 'not <robot>'),
    ('<robot name="r"><link name="a"/></robot>', 'no joints'),
    ('<robot><joint name="j" type="fixed"><parent link="a"/></joint></robot>', 'unreadable'),
])
def test_a_bad_description_is_a_one_line_error(text, words):  # type: ignore[no-untyped-def]
    with pytest.raises(DescriptionError, match=words) as err:
        CraneDescription.from_urdf(text)
    assert '\n' not in str(err.value)


def test_cli_urdf_prints_the_description(capsys, params):  # type: ignore[no-untyped-def]
    assert main(['urdf', str(PAPER), '-p', 'frame_prefix:=c2/']) == 0
    text = capsys.readouterr().out
    assert load_urdf(text).base_link == 'c2/world'


@pytest.mark.parametrize('pad_x, pad_y', [(1.20, 0.90), (1.55, 1.10)])
def test_outrigger_pads_stand_at_the_rectangle_on_the_ground(params, pad_x, pad_y):  # type: ignore[no-untyped-def]
    """yourdfpy's FK: outrigger_pad_1..4 at (+-x_o, +-y_o, 0) in world, numbered 1 (+, +),
    2 (-, +), 3 (-, -), 4 (+, -), axes parallel to world's, children of the carrier (they do
    not slew: the same at any slew); each pad's disc rests on the ground (its lowest point at
    z = 0). Tolerance 1e-12 m: one translation, no rotation."""
    import dataclasses
    stability = dataclasses.replace(params.stability, pad_x_m=pad_x, pad_y_m=pad_y)
    desc = crane_description(dataclasses.replace(params, stability=stability), 'c2/')
    urdf = load_urdf(desc.to_urdf())
    joints = {j.child: j for j in desc.joints}
    signs = ((1, 1), (-1, 1), (-1, -1), (1, -1))
    for slew in (0.0, 1.3, -2.9):
        urdf.update_cfg({name: (slew if name == 'slew' else urdf.cfg[i])
                         for i, name in enumerate(urdf.actuated_joint_names)})
        for n, (sx, sy) in enumerate(signs, start=1):
            pad = f'c2/outrigger_pad_{n}'
            assert joints[pad].parent == 'c2/base_link' and joints[pad].kind == 'fixed'
            pose = urdf.get_transform(pad, 'c2/world')
            np.testing.assert_allclose(pose[:3, 3], [sx * pad_x, sy * pad_y, 0.0], atol=1e-12)
            np.testing.assert_allclose(pose[:3, :3], np.eye(3), atol=1e-12)
    for n in range(1, 5):
        disc = desc.link(f'c2/outrigger_pad_{n}').visuals[0]
        assert disc.shape == 'cylinder'
        assert disc.xyz[2] - disc.size[1] / 2 == pytest.approx(0.0, abs=1e-15)
    # The carrier's outrigger beams reach the pads.
    beams = [v for v in desc.link('c2/base_link').visuals[1:]]
    assert sorted(round(v.xyz[0], 12) for v in beams) == [-pad_x, pad_x]
    assert all(v.size[1] == pytest.approx(2 * pad_y) for v in beams)
