"""The paper's experiment: report table and figures from the real runs."""
from __future__ import annotations

import re

import pytest

from crane_sim.cli import main


@pytest.fixture(scope='module')
def paper(tmp_path_factory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp('paper')
    assert main(['paper', '--output', str(out)]) == 0
    return out


def test_report_table_tests_the_papers_conclusion(paper):  # type: ignore[no-untyped-def]
    text = (paper / 'report.md').read_text()
    row = r'^\| (one_way|full) \| (\d-\d) \| ([0-9.e+-]+) \| ([0-9.]+) \| ([0-9.]+) \|$'
    rows = re.findall(row, text, re.M)
    assert len(rows) == 6
    gaps = {(c, pair): float(d) for c, pair, d, _, _ in rows}
    # one_way: the hook moves as the particle does whatever the body, so the three hook
    # trajectories agree to integration noise (1e-9 m at rtol 1e-9, 50 s).
    assert max(v for (c, _), v in gaps.items() if c == 'one_way') < 1e-9
    # full: the bodies pull the hook about; the difference is of centimetres at least.
    assert min(v for (c, _), v in gaps.items() if c == 'full') > 1e-2
    # Attitudes differ between the bodies at 50 s in both models.
    assert all(float(at50) > 1.0 for *_, at50 in rows)
    assert 'What it shows' in text


def test_figures_and_bags_exist(paper):  # type: ignore[no-untyped-def]
    pngs = sorted(p.name for p in (paper / 'figures').glob('*.png'))
    for coupling in ('one_way', 'full'):
        for kind in ('trajectory', 'bryant_angles', 'sway', 'tension'):
            assert f'{coupling}_{kind}.png' in pngs
    assert 'hook_difference.png' in pngs
    for png in (paper / 'figures').glob('*.png'):
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert png.stat().st_size > 20_000
    bags = sorted(p.name for p in (paper / 'bags').iterdir())
    assert bags == [f'{c}_body{b}' for c in ('full', 'one_way') for b in (1, 2, 3)]
    assert all((paper / 'bags' / b / 'metadata.yaml').is_file() for b in bags)
