"""Every command that writes checks its output first: a path it cannot write is one line that
says why, exit status 2, no traceback, and nothing written (crane_sim.output_path)."""
from __future__ import annotations

import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import REPO, small_tmpfs

from crane_sim.bag.writer import BagWriter
from crane_sim.cli import main
from crane_sim.errors import OutputError
from crane_sim.output_path import check_output
from crane_sim.runs.offline import serialize

PAPER = str(REPO / 'config' / 'paper_cycle.yaml')


@pytest.fixture
def read_only(tmp_path: Path) -> Iterator[Path]:
    """A folder on a read-only file system (a small tmpfs remounted read-only)."""
    with small_tmpfs(tmp_path, 64) as disk:
        subprocess.run(['mount', '-o', 'remount,ro', str(disk)], check=True)
        yield disk


def places(tmp_path: Path, read_only: Path) -> dict[str, tuple[Path, Path, str]]:
    """(folder output, file output, words of the message) of each kind of place."""
    a_file = tmp_path / 'a_file'
    a_file.write_text('x')
    return {
        'under /proc': (Path('/proc/crane_sim_x/out'), Path('/proc/crane_sim_x/out.csv'),
                        'cannot write in /proc'),
        'a file where a folder is wanted': (a_file / 'out', a_file / 'out.csv',
                                            'a_file is a file, and a folder is wanted'),
        'read-only': (read_only / 'out', read_only / 'out.csv', 'Read-only file system'),
    }


def test_the_check_says_why(tmp_path: Path, read_only: Path) -> None:
    for folder, file, words in places(tmp_path, read_only).values():
        for path, is_folder in ((folder, True), (file, False)):
            with pytest.raises(OutputError, match=words) as err:
                check_output(path, '--output', folder=is_folder)
            assert str(err.value).startswith(f"--output = '{path}'")
    (tmp_path / 'dir').mkdir()
    with pytest.raises(OutputError, match='it is a folder, and a file is wanted'):
        check_output(tmp_path / 'dir', '--csv', folder=False)
    with pytest.raises(OutputError, match='it is a file, and a folder is wanted'):
        check_output(tmp_path / 'a_file', '--output', folder=True)
    deep = tmp_path / 'new' / 'deeper'
    assert check_output(deep, '--output', folder=True) == deep and not deep.parent.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a_file', 'dir', read_only.name]
    assert not any(read_only.iterdir())   # no probe left behind


def commands(folder: Path, file: Path, bag: str) -> dict[str, list[str]]:
    """Every command that writes, with its output at folder (or file)."""
    study = str(REPO / 'config' / 'studies' / 'slew_ramp.yaml')
    return {
        'simulate': ['simulate', PAPER, '--output', str(folder), '--duration', '0.1'],
        'paper': ['paper', '--output', str(folder)],
        'run': ['run', PAPER, '--output', str(folder)],
        'bag export': ['bag', 'export', bag, '--csv', str(file)],
        'bag recover': ['bag', 'recover', bag, '--output', str(folder)],
        'plot': ['plot', bag, '--output', str(folder)],
        'metrics --json': ['metrics', bag, '--json', str(file)],
        'score --json': ['score', bag, '--json', str(file)],
        'animate': ['animate', bag, '--output', str(file.with_suffix('.gif'))],
        'sweep': ['sweep', study, '--output', str(folder)],
        'fmu': ['fmu', PAPER, '--output', str(file.with_suffix('.fmu'))],
        'cosim': ['cosim', str(REPO / 'config' / 'cosim' / 'OspSystemStructure.xml'),
                  '--output', str(folder)],
    }


def test_every_command_refuses_an_output_it_cannot_write(tmp_path: Path, read_only: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        topic = writer.add_topic('/chatter', 'std_msgs/msg/String')
        writer.write(topic, 0, serialize('std_msgs/msg/String', {'data': 'hello'}))
    (bag / 'metadata.yaml').unlink()   # a bag to recover
    for kind, (folder, file, words) in places(tmp_path, read_only).items():
        for name, argv in commands(folder, file, str(bag)).items():
            code = main(argv)
            err = capsys.readouterr().err.strip()
            assert code == 2 and err.startswith('crane-sim: error: ') and '\n' not in err, (
                kind, name, code, err)
            assert words in err.replace('.gif', '.csv').replace('.fmu', '.csv'), (kind, name, err)
    assert not (tmp_path / 'bag_recovered').exists()


def test_a_write_the_disk_refuses_later_is_one_line(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """/dev/full passes the check (it exists and takes writes) and fills at the first one."""
    assert main(['simulate', PAPER, '--output', str(tmp_path), '--duration', '0.1']) == 0
    capsys.readouterr()
    assert main(['bag', 'export', str(tmp_path / 'bag'), '--csv', '/dev/full']) == 1
    err = capsys.readouterr().err.strip()
    assert err == 'crane-sim: error: cannot write: No space left on device', err
