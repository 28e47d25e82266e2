"""The compiled core in one namespace: what the rest of crane_sim uses from the model's kernels.

The kernels themselves live along the model's seams: kinematics, rotations, rope (rope laws),
loads/ (one module per load model), forces (every force on the load and the hook), equations
(the right-hand side), integrators, outputs; vectors and layout describe the flat vectors they
share; _jit compiles them with numba (plain Python without it) into a cache keyed on their
sources. Parameters travel as one float vector ``p`` (vectors.PARAMS, built by
crane_sim.model.registry); actuator motion as a SegmentTable's arrays; times are float seconds
here, the callers keep integer nanoseconds.
"""
from __future__ import annotations

from crane_sim.model.enums import STATUS_TEXT, LoadModel, Orientation, RopeModel, Status
from crane_sim.model.equations import finish_step, rhs, step_status
from crane_sim.model.integrators import run_adaptive, run_fixed
from crane_sim.model.kinematics import actuators_at, crane_kinematics, segment_index
from crane_sim.model.outputs import (
    COLUMN,
    N_OUT,
    OUTPUT_COLUMNS,
    OUTPUTS,
    fill_outputs,
    sway_rates_row,
    sway_rates_table,
)
from crane_sim.model.rotations import bryant_to_matrix, quat_to_matrix
from crane_sim.model.vectors import (
    AUX_DRIFT,
    AUX_STRETCH,
    AUX_STRETCH_RATE,
    AUX_TENSION,
    N_AUX,
    N_P,
    P_JC,
    P_JC_INV,
    P_JH,
    P_JH_INV,
)

OK = int(Status.OK)
FAIL_NAN = int(Status.FAIL_NAN)
FAIL_ROPE_PUSH = int(Status.FAIL_ROPE_PUSH)
FAIL_BRYANT = int(Status.FAIL_BRYANT)
FAIL_STEP_SIZE = int(Status.FAIL_STEP_SIZE)
FAIL_MAX_STEPS = int(Status.FAIL_MAX_STEPS)

__all__ = [
    'AUX_DRIFT', 'AUX_STRETCH', 'AUX_STRETCH_RATE', 'AUX_TENSION', 'COLUMN', 'FAIL_BRYANT',
    'FAIL_MAX_STEPS', 'FAIL_NAN', 'FAIL_ROPE_PUSH', 'FAIL_STEP_SIZE', 'N_AUX', 'N_OUT', 'N_P',
    'OK', 'OUTPUT_COLUMNS', 'OUTPUTS', 'P_JC', 'P_JC_INV', 'P_JH', 'P_JH_INV', 'STATUS_TEXT',
    'LoadModel', 'Orientation', 'RopeModel', 'Status', 'actuators_at', 'bryant_to_matrix',
    'crane_kinematics', 'fill_outputs', 'finish_step', 'quat_to_matrix', 'rhs', 'run_adaptive',
    'run_fixed', 'segment_index', 'step_status', 'sway_rates_row', 'sway_rates_table',
]
