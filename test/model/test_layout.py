"""Named layouts and the enums the kernels read (crane_sim.model.layout, vectors, enums)."""
from __future__ import annotations

import pytest

from crane_sim.model import forces, outputs, outriggers, registry, vectors, wind
from crane_sim.model.enums import LoadModel, Orientation, RopeModel
from crane_sim.model.layout import Field, Layout
from crane_sim.model.loads import four_slings, full, one_way, particle
from crane_sim.model.outputs import OUTPUT_COLUMNS


def test_offsets_follow_from_the_widths() -> None:
    lay = Layout(('a', 3), ('b', 1), ('c', 4))
    assert [lay.offset(n) for n in 'abc'] == [0, 3, 4] and lay.size == 8
    assert lay.slice('c') == slice(4, 8)
    assert lay.names() == ('a_x', 'a_y', 'a_z', 'b', 'c_0', 'c_1', 'c_2', 'c_3')
    assert (lay + Layout(('d', 2))).offset('d') == 8
    with pytest.raises(ValueError, match="'a'"):
        Layout(('a', 1), ('a', 2))


def test_parameter_vector_fields_do_not_overlap() -> None:
    covered = [False] * vectors.N_P
    for f in vectors.PARAMS.fields:
        for i in range(vectors.PARAMS.offset(f.name), vectors.PARAMS.offset(f.name) + f.width):
            assert not covered[i]
            covered[i] = True
    assert all(covered)
    assert vectors.N_P == (54 + 1 + 3 + 12 + 1 + 1 + 2 + 3 + 3 + 1 + 1 + 3 + 3
                           + 1 + 2 + 5 + 3 + 3 + 1 + 4)


@pytest.mark.parametrize(('module', 'orientation', 'size'), [
    (particle, Orientation.QUATERNION, 6), (one_way, Orientation.QUATERNION, 13),
    (one_way, Orientation.BRYANT, 12), (full, Orientation.QUATERNION, 13),
    (four_slings, Orientation.QUATERNION, 19), (four_slings, Orientation.BRYANT, 18)])
def test_state_layouts(module, orientation: Orientation, size: int) -> None:  # type: ignore
    lay = module.state_layout(orientation)
    assert lay.size == size
    if module is four_slings:
        assert lay.offset('block') == 6 + orientation.width()


def test_every_load_model_is_registered_once() -> None:
    assert set(registry.LOADS) == set(LoadModel)
    assert all(module.KIND is kind for kind, module in registry.LOADS.items())


def test_choices_from_the_schema_strings() -> None:
    assert RopeModel.from_text('rigid') is RopeModel.RIGID
    assert Orientation.from_text('bryant').text == 'bryant'
    assert len(set(OUTPUT_COLUMNS)) == len(OUTPUT_COLUMNS)


def test_fields_name_and_unit_their_entries() -> None:
    lay = Layout(Field('q', 2, 'two actuators', ('rad', 'm'), ('slew', 'winch')), ('t', 1))
    assert lay.names() == ('slew', 'winch', 't') and lay.units() == ('rad', 'm', '')
    assert lay.index() == {'slew': 0, 'winch': 1, 't': 2}
    with pytest.raises(ValueError, match="'q'"):
        Layout(Field('q', 2, '', 'm', ('slew',)))


def test_output_table_is_its_models_columns() -> None:
    """The output table is the common columns, then each model's own, in that order; the
    column map and the names follow from it, and every column but the quaternion's has a
    unit."""
    assert outputs.OUTPUTS.names() == (outputs.CRANE_AND_LOAD.names()
                                       + four_slings.COLUMNS.names() + wind.COLUMNS.names()
                                       + forces.COLUMNS.names()
                                       + outriggers.COLUMNS.names())
    assert outputs.N_OUT == len(OUTPUT_COLUMNS) == outputs.OUTPUTS.size
    assert [outputs.COLUMN[n] for n in OUTPUT_COLUMNS] == list(range(outputs.N_OUT))
    assert outputs.OUTPUTS.slice('sling_tension') == slice(
        outputs.COLUMN['sling_tension_1'], outputs.COLUMN['sling_tension_4'] + 1)
    units = dict(zip(OUTPUT_COLUMNS, outputs.OUTPUTS.units()))
    assert [n for n, u in units.items() if not u] == ['quat_w', 'quat_x', 'quat_y', 'quat_z']
    assert units['slew_rate'] == 'rad/s' and units['winch_accel'] == 'm/s^2'
