"""Study files (crane_sim.study.spec, .expr): combinations, samples, constraints, and refusals.

No Dask here: these check what a study would run before anything runs.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CONFIG

from crane_sim.cli import main
from crane_sim.errors import ParameterError
from crane_sim.study.expr import Constraint
from crane_sim.study.spec import load_study


def write(tmp_path: Path, **body: object) -> Path:
    doc = {'params': [str(CONFIG / 'paper_cycle.yaml')], **body}
    path = tmp_path / 'study.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_grid_is_the_product_and_constraints_drop(tmp_path: Path) -> None:
    study = load_study(write(tmp_path, vary={
        'crane.initial_rope_length_m': {'range': [1.0, 2.0], 'count': 5},
        'slew.peak_velocity[0]': [0.1, 0.3],
        'load.model': ['particle', 'rigid_body']},
        constraints=['crane.initial_rope_length_m < 1.8 or load.model == "particle"']))
    lengths = np.linspace(1.0, 2.0, 5)
    expected = [c for c in itertools.product(lengths, (0.1, 0.3), ('particle', 'rigid_body'))
                if c[0] < 1.8 or c[2] == 'particle']
    got = [tuple(r.values.values()) for r in study.runs]
    assert got == expected
    assert study.dropped == 20 - len(expected) == 2
    # The array element replaces only its own place; everything else comes from the base.
    run = study.runs[2]
    assert run.control['slew.peak_velocity'] == [0.3]
    assert run.dynamics['crane.initial_telescope_m'] == 2.0
    assert len({r.key for r in study.runs}) == len(study.runs)


def test_latin_hypercube_is_stratified_and_seeded(tmp_path: Path) -> None:
    sample = {'method': 'latin_hypercube', 'count': 16, 'seed': 7,
              'parameters': {'rope.stiffness_n_per_m': [1e4, 1e6], 'load.mass_kg': [10, 90]}}
    study = load_study(write(tmp_path, sample=sample))
    points = np.array([list(r.values.values()) for r in study.runs])
    # Latin hypercube: each of the 16 equal strata of each parameter holds exactly one point.
    for column, (low, high) in zip(points.T, sample['parameters'].values()):
        strata = np.floor((column - low) / (high - low) * 16).astype(int)
        assert sorted(strata) == list(range(16))
    again = load_study(write(tmp_path, sample=sample))
    assert [r.key for r in again.runs] == [r.key for r in study.runs]
    other = load_study(write(tmp_path, sample=sample | {'seed': 8}))
    assert not {r.key for r in other.runs} & {r.key for r in study.runs}


def test_key_is_the_full_parameter_set(tmp_path: Path) -> None:
    # 1.5 written as a value or by default, 2 or 2.0: the same parameters, the same key.
    a = load_study(write(tmp_path, vary={'crane.initial_telescope_m': [2, 2.1]}))
    b = load_study(write(tmp_path, vary={'crane.initial_telescope_m': [2.0, 2.1],
                                         'crane.initial_rope_length_m': [1.5]}))
    assert [r.key for r in a.runs] == [r.key for r in b.runs]
    c = load_study(write(tmp_path, vary={'crane.initial_telescope_m': [2.0, 2.1]},
                         duration_s=10.0))
    assert not {r.key for r in c.runs} & {r.key for r in a.runs}


@pytest.mark.parametrize(('body', 'message'), [
    ({'vary': {'rope.stifness_n_per_m': [1e5]}},
     'unknown parameter rope.stifness_n_per_m; did you mean rope.stiffness_n_per_m?'),
    ({'vary': {'rate_hz': [50.0]}}, 'write crane_dynamics.rate_hz or control_profiles.rate_hz'),
    ({'vary': {'slew.peak_velocity': [0.1]}}, 'is an array: vary one element, as name[0]'),
    ({'vary': {'load.mass_kg': [50.0, -1.0]}},
     'combination 2 (load.mass_kg = -1.0): parameter load.mass_kg = -1.0 kg'),
    ({'vary': {'winch.peak_velocity[0]': [0.1, 0.5]}}, 'winch'),
    ({'vary': {'load.mass_kg': [50.0]}, 'constraints': ['__import__("os").system("x")']},
     'is not allowed'),
    ({'vary': {'load.mass_kg': [50.0]}, 'constraints': ['load.mas_kg > 1']},
     'unknown parameter load.mas_kg'),
    ({'vary': {'load.mass_kg': [50.0]}, 'metrics': ['after_cycle.residual']},
     "metric 'after_cycle.residual'"),
    ({'vary': {'load.mass_kg': {'range': [1, 2]}}}, 'vary load.mass_kg'),
    ({'vary': {'load.mass_kg': [50.0]}, 'sample': {'method': 'sobol', 'count': 4,
                                                   'parameters': {'load.mass_kg': [1, 2]}}},
     "sample.method = 'sobol'"),
    ({'vray': {}}, "unknown key 'vray'"),
])
def test_a_bad_study_stops_at_once_naming_it(tmp_path: Path, body: dict,
                                             message: str) -> None:
    path = write(tmp_path, **body)
    with pytest.raises(ParameterError) as caught:
        load_study(path)
    text = str(caught.value)
    assert message in text and '\n' not in text and str(path) in text
    output = tmp_path / 'out'
    assert main(['sweep', str(path), '--output', str(output)]) == 2
    assert not output.exists()


def test_constraints_compute_without_eval() -> None:
    c = Constraint('abs(a.b - 2) <= c[1] * 2 and not d == "x"')
    assert c.names == {'a.b', 'c[1]', 'd'}
    assert c.holds({'a.b': 3.0, 'c': [0, 0.5], 'd': 'y'})
    assert not c.holds({'a.b': 3.5, 'c': [0, 0.5], 'd': 'y'})
    assert not c.holds({'a.b': 2.0, 'c': [0, 0.5], 'd': 'x'})
    for bad in ('open("f")', '[x for x in y]', 'lambda: 1', 'a if b else c'):
        with pytest.raises(ParameterError, match='not allowed'):
            Constraint(bad)
