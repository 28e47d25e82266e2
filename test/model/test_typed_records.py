"""The typed parameter records convert the text of a choice to its enum member at construction,
or refuse what is neither, naming the field and what is allowed: a record built or replaced
from Python runs the model it names (docs/extending.md)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from crane_sim.errors import ParameterError
from crane_sim.model.enums import Body, Coupling, HookDepth, RopeModel, Suspension
from crane_sim.model.loads.four_slings import SlingParams
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / 'config' / 'paper_cycle.yaml'


def test_replace_with_the_text_of_a_choice_runs_that_model() -> None:
    one_way = load_scenario([PAPER])           # coupling one_way in the file
    assert one_way.dynamics.load.coupling is Coupling.ONE_WAY
    load = dataclasses.replace(one_way.dynamics.load, model='rigid_body', coupling='full')
    assert load.model is Body.RIGID_BODY and load.coupling is Coupling.FULL
    mine = dataclasses.replace(one_way.dynamics, load=load)
    full = load_scenario([PAPER], overrides={'load.coupling': 'full'})
    ran = simulate(mine, one_way.cycle, duration_s=5.0)
    expected = simulate(full.dynamics, full.cycle, duration_s=5.0)
    other = simulate(one_way.dynamics, one_way.cycle, duration_s=5.0)
    # The same model, the same numbers; and it is another run than one_way's.
    assert np.array_equal(ran.vector('hook'), expected.vector('hook'))
    assert np.max(np.abs(ran.vector('hook') - other.vector('hook'))) > 1e-3


@pytest.mark.parametrize('record, field, value, said', [
    ('load', 'coupling', 'fulll', "LoadParams.coupling = 'fulll': no Coupling; allowed: "
                                  "Coupling members or their text, one of 'full', 'one_way'"),
    ('load', 'model', 1.5, 'LoadParams.model = 1.5: no Body'),
    ('rope', 'model', 'steel', "RopeParams.model = 'steel': no RopeModel"),
    ('initial', 'hook_depth', 'deep', "InitialLoad.hook_depth = 'deep': no HookDepth"),
])
def test_what_is_no_choice_is_refused_naming_the_field(record, field, value, said) -> None:
    params = load_scenario([PAPER]).dynamics
    with pytest.raises(ParameterError) as caught:
        dataclasses.replace(getattr(params, record), **{field: value})
    assert said in str(caught.value)


def test_members_values_and_nested_records() -> None:
    params = load_scenario([PAPER]).dynamics
    assert dataclasses.replace(params.rope, model=1).model is RopeModel(1)
    assert dataclasses.replace(params.initial, hook_depth='static').hook_depth \
        is HookDepth.STATIC
    assert SlingParams(kind='four_slings').kind is Suspension.FOUR_SLINGS
    assert dataclasses.replace(params, method='fixed_step').method.text == 'fixed_step'
    with pytest.raises(ParameterError, match="DynamicsParams.load = 'body': not a LoadParams"):
        dataclasses.replace(params, load='body')
