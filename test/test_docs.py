"""The docs stand on their own: links resolve inside the repository, nothing points outside it,
the parameter tables match the schema, and the interface page names every topic of the code."""
from __future__ import annotations

import re
import subprocess
import sys
import unicodedata
from pathlib import Path

import pytest
from conftest import REPO

from crane_sim import contract, param_docs

PAGES = sorted([REPO / 'README.md', *(REPO / 'docs').glob('*.md')])

# Built from pieces so that this file does not match itself.
OUTSIDE = ('..' + '/shared', '/work' + '/shared', 'crane_model' + '.md',
           'ros_interface' + '.md')
"""Pointers to the specs the project was written from, which are not in the repository."""

_LINK = re.compile(r'!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
_REFERENCE = re.compile(r'^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+"[^"]*")?\s*$', re.MULTILINE)
_FENCE = re.compile(r'^(```|~~~).*?^\1', re.MULTILINE | re.DOTALL)
_CODE = re.compile(r'`[^`\n]*`')


def _prose(text: str) -> str:
    """Markdown without fenced code blocks and inline code, where links do not count."""
    return _CODE.sub('', _FENCE.sub('', text))


def links(text: str) -> list[str]:
    """Every link target of a Markdown text (inline, image and reference links)."""
    prose = _prose(text)
    return _LINK.findall(prose) + _REFERENCE.findall(prose)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: inline markup dropped, lower case, punctuation removed
    (hyphens and underscores kept), each space a hyphen."""
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)    # a link: its text
    text = re.sub(r'<[^>]+>', '', text).replace('`', '').replace('*', '')
    text = text.strip().lower()
    kept = ''.join(ch for ch in text if ch in ' -_' or unicodedata.category(ch)[0] in 'LN')
    return kept.replace(' ', '-')


def anchors(text: str) -> set[str]:
    """The anchors GitHub gives a page's headings (a repeated heading gets -1, -2, ...)."""
    seen: dict[str, int] = {}
    out = set()
    for line in _FENCE.sub('', text).splitlines():
        match = re.match(r'^\s{0,3}#{1,6}\s+(.*?)\s*#*\s*$', line)
        if not match:
            continue
        base = slug(match.group(1))
        count = seen.get(base, 0)
        seen[base] = count + 1
        out.add(base if count == 0 else f'{base}-{count}')
    return out


def test_slug_follows_github() -> None:
    assert slug('7. What a run reports') == '7-what-a-run-reports'
    assert slug('crane-sim run (crane_sim.launcher.run_graph)') == \
        'crane-sim-run-crane_simlauncherrun_graph'
    assert slug('Defaults: 50 Hz with 20 RK4 substeps') == 'defaults-50-hz-with-20-rk4-substeps'
    assert slug('The `metrics` command') == 'the-metrics-command'
    assert anchors('# A\n## A\n```\n# not a heading\n```\n## A') == {'a', 'a-1', 'a-2'}


def test_link_parser_finds_every_kind() -> None:
    text = ('See [a](docs/a.md#x), ![fig](f.png "t") and [b][r].\n\n[r]: other.md\n'
            '`[not](a_link.md)`\n```\n[nor](this.md)\n```\n')
    assert sorted(links(text)) == ['docs/a.md#x', 'f.png', 'other.md']


@pytest.mark.parametrize('page', PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_resolve_inside_the_repository(page: Path) -> None:
    text = page.read_text()
    broken = []
    for target in links(text):
        if re.match(r'^[a-z][a-z0-9+.-]*:', target, re.IGNORECASE):   # http:, mailto:, ...
            continue
        path, _, anchor = target.partition('#')
        resolved = (page.parent / path).resolve() if path else page
        if REPO.resolve() not in (resolved, *resolved.parents):
            broken.append(f'{target}: outside the repository')
        elif not resolved.exists():
            broken.append(f'{target}: no such file')
        elif anchor and resolved.suffix == '.md' and anchor not in anchors(
                resolved.read_text()):
            broken.append(f'{target}: no heading with anchor #{anchor} in {resolved.name}')
    assert not broken, f'{page.name}: ' + '; '.join(broken)


def _repository_files() -> list[Path]:
    """The files of the repository: tracked and untracked-but-not-ignored ones (git), or every
    file outside hidden folders and build output."""
    try:
        out = subprocess.run(['git', 'ls-files', '-z', '--cached', '--others',
                              '--exclude-standard'], cwd=REPO, capture_output=True,
                             check=True).stdout
        return [REPO / name for name in out.decode().split('\0') if name]
    except (OSError, subprocess.CalledProcessError):
        skip = {'build', 'install', 'log', 'results', '__pycache__'}
        return [p for p in REPO.rglob('*') if p.is_file()
                and not any(part.startswith('.') or part in skip
                            for part in p.relative_to(REPO).parts)]


def test_no_file_points_outside_the_repository() -> None:
    found = []
    for path in _repository_files():
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError):    # binary, or deleted since git listed it
            continue
        for number, line in enumerate(text.splitlines(), 1):
            hits = [p for p in OUTSIDE if p in line]
            if hits:
                found.append(f'{path.relative_to(REPO)}:{number}: {hits[0]}')
    assert not found, '\n'.join(found)


def test_parameter_tables_are_up_to_date() -> None:
    text = param_docs.DOC.read_text()
    assert param_docs.updated(text) == text, 'run: python -m crane_sim.param_docs'
    for _, specs in param_docs.tables():
        for spec in specs:
            assert f'| `{spec.name}` |' in text


def test_param_docs_check_command() -> None:
    """The --check mode the lead runs after a merge: 0 when up to date, 1 when stale."""
    fresh = subprocess.run([sys.executable, '-m', 'crane_sim.param_docs', '--check'],
                           cwd=REPO, capture_output=True, text=True)
    assert fresh.returncode == 0, fresh.stderr


def test_param_docs_rewrites_a_stale_page(tmp_path: Path) -> None:
    page = tmp_path / 'page.md'
    page.write_text(f'# P\n\n{param_docs.BEGIN}\nold\n{param_docs.END}\n\ntail\n')
    assert param_docs.main(['--doc', str(page), '--check']) == 1
    assert param_docs.main(['--doc', str(page)]) == 0
    assert param_docs.main(['--doc', str(page), '--check']) == 0
    text = page.read_text()
    assert '\nold\n' not in text and text.endswith('tail\n') and '| `rate_hz` |' in text
    page.write_text('no markers')
    assert param_docs.main(['--doc', str(page)]) == 2


def test_interface_page_names_every_topic_and_service() -> None:
    text = (REPO / 'docs' / 'interface.md').read_text()
    topics = [t.name for t in contract.STATE_TOPICS] + [
        contract.CLOCK.name, contract.DIAGNOSTICS.name, contract.TF.name, contract.COMMAND.name]
    for name in topics:
        assert f'| `{name}` |' in text, name
    for joint in contract.JOINT_NAMES:
        assert f'`{joint}`' in text, joint
    for service in ('~/reset', '~/pause', '~/resume', '~/split'):
        assert service in text, service


def test_fmu_variables_table_is_up_to_date() -> None:
    """docs/fmu.md's variables table is crane_sim.fmu.variables' (python -m
    crane_sim.param_docs), with a row for every FMU variable."""
    from crane_sim.fmu.variables import inputs, outputs, parameters
    text = param_docs.FMU_DOC.read_text()
    assert param_docs.updated(text, param_docs.FMU_BEGIN, param_docs.FMU_END) == text, \
        'run: python -m crane_sim.param_docs'
    for v in parameters() + inputs(False) + outputs():
        assert f'| `{v.name}` |' in text, v.name


_EXAMPLE = re.compile(r'<!-- BEGIN EXAMPLE (\S+) -->\n```python\n(.*?)```\n<!-- END EXAMPLE -->',
                      re.DOTALL)


def test_examples_shown_in_the_docs_are_the_files_the_tests_run() -> None:
    """A page that shows an example file (between BEGIN EXAMPLE and END EXAMPLE markers) shows
    it as it is; test/nodes/test_feedback_example.py runs the file."""
    shown = {name: code for page in PAGES for name, code in _EXAMPLE.findall(page.read_text())}
    assert 'docs/examples/feedback_controller.py' in shown
    for name, code in shown.items():
        assert code == (REPO / name).read_text(), f'{name}: the page shows another version'
