"""crane_sim.parameters_sha256 beside crane_sim.parameters: written by every bag writer through
the helper that stores the parameters, checked by bag info, export, plot, metrics and animate,
which say so, in one line, when the stored parameters were edited after the run."""
from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import pytest
import yaml
from conftest import CONFIG

from crane_sim.bag.metadata import read_metadata, write_metadata
from crane_sim.bag.writer import BagWriter
from crane_sim.cli import main
from crane_sim.runs.trajectory import (
    PARAMETERS_KEY,
    PARAMETERS_SHA256_KEY,
    store_parameters,
    trajectory_from_bag,
)

PAPER = CONFIG / 'paper_cycle.yaml'


@pytest.fixture(scope='module')
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('digest')
    assert main(['simulate', str(PAPER), '--output', str(out), '--duration', '1']) == 0
    return out / 'bag'


def edited_copy(bag: Path, folder: Path, edit: dict[str, object]) -> Path:
    """A copy of bag whose stored parameters say otherwise (the digest left as it was)."""
    copy = folder / 'edited'
    copy.mkdir()
    for path in bag.iterdir():
        (copy / path.name).write_bytes(path.read_bytes())
    meta = read_metadata(copy)
    doc = yaml.safe_load(meta.custom_data[PARAMETERS_KEY])
    section = next(iter(doc.values()))['ros__parameters']
    section.update(edit)
    custom = {**meta.custom_data, PARAMETERS_KEY: yaml.safe_dump(doc, sort_keys=True)}
    write_metadata(copy, dataclasses.replace(meta, custom_data=custom))
    return copy


def test_the_digest_is_the_sha256_of_the_stored_text(bag: Path, tmp_path: Path) -> None:
    custom = read_metadata(bag).custom_data
    text = custom[PARAMETERS_KEY]
    assert custom[PARAMETERS_SHA256_KEY] == hashlib.sha256(text.encode()).hexdigest()
    assert len(custom[PARAMETERS_SHA256_KEY]) == 64
    # the writer of recorded runs (crane-sim run) stores through the same helper
    with BagWriter(tmp_path / 'rec') as writer:
        writer.add_topic('/chatter', 'std_msgs/msg/String')
    store_parameters(tmp_path / 'rec', {'load.mass_kg': 50.0})
    stored = read_metadata(tmp_path / 'rec').custom_data
    assert stored[PARAMETERS_SHA256_KEY] == hashlib.sha256(
        stored[PARAMETERS_KEY].encode()).hexdigest()


def test_edited_parameters_are_refused_by_every_reader(bag: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    mass = yaml.safe_load(read_metadata(bag).custom_data[PARAMETERS_KEY])
    assert next(iter(mass.values()))['ros__parameters']['load.mass_kg'] == 50.0
    edited = edited_copy(bag, tmp_path, {'load.mass_kg': 500.0})
    out = tmp_path / 'out'
    for argv in (['bag', 'export', str(edited), '--csv', str(out / 'x.csv')],
                 ['plot', str(edited), '--output', str(out / 'figures')],
                 ['metrics', str(edited)],
                 ['animate', str(edited), '--output', str(out / 'x.gif')]):
        code = main(argv)
        err = capsys.readouterr().err.strip()
        assert code == 2 and '\n' not in err, (argv, err)
        assert f'{PARAMETERS_KEY} disagrees with {PARAMETERS_SHA256_KEY}' in err, (argv, err)
        assert 'edited after the run' in err and '--params' in err
    assert not out.exists()
    assert main(['bag', 'info', str(edited)]) == 1
    said = capsys.readouterr()
    assert 'DISAGREE' in said.out and 'edited after the run' in said.err
    # the run's own params files still read it; the untouched bag passes every check
    assert main(['bag', 'export', str(edited), '--csv', str(out / 'x.csv'),
                 '--params', str(PAPER)]) == 0
    assert main(['bag', 'info', str(bag)]) == 0
    assert 'matches' in capsys.readouterr().out


def test_a_bag_without_a_digest_is_read_as_before(bag: Path, tmp_path: Path) -> None:
    old = tmp_path / 'old'
    old.mkdir()
    for path in bag.iterdir():
        (old / path.name).write_bytes(path.read_bytes())
    meta = read_metadata(old)
    custom = {k: v for k, v in meta.custom_data.items() if k != PARAMETERS_SHA256_KEY}
    write_metadata(old, dataclasses.replace(meta, custom_data=custom))
    run, params = trajectory_from_bag(old)
    assert len(run.t_ns) > 2 and params.load.mass_kg == 50.0
