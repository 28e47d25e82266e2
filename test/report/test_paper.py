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


def test_beyond_the_paper(paper):  # type: ignore[no-untyped-def]
    text = (paper / 'report.md').read_text()
    assert '## Beyond the paper' in text
    turns = float(re.search(r'body 3 turns about the vertical by up to ([0-9.]+) turns',
                            text).group(1))
    slung = float(re.search(r'its yaw stays within ([0-9.]+) deg', text).group(1))
    assert turns > 2.0 and slung < 90.0
    rows = re.findall(r'^\| (one hook-up point|four slings) \| (\d+) \| (\d+) \| ([0-9.-]+) \| '
                      r'([0-9.-]+) \| ([0-9.]+) \|$', text, re.M)
    assert [r[0] for r in rows] == ['one hook-up point', 'four slings']
    for _, hook, _, lean, gust, drag in rows:
        # The wind moves the hook (by centimetres at least), leans the rope downwind, more in
        # the gust, with a drag of tens of newtons.
        assert int(hook) > 10 and 0.0 < float(lean) < float(gust) and 20.0 < float(drag) < 200.0
    for name in ('beyond_yaw_body3', 'beyond_hook_paths', 'beyond_crosswind',
                 'beyond_crosswind_lean'):
        png = paper / 'figures' / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert f'({png.relative_to(paper)})' in text
