"""``crane-sim cosim``: an OSP system structure of crane_sim's FMUs run with libcosimpy.

The structure's simulators name their FMUs by file: ``crane.fmu`` (built from the params files
given, default config/antisway_demo.yaml) and ``commander.fmu`` (built from the same files and
``commander.yaml`` beside the structure). Both are built into the output folder beside a copy of
the structure, which libcosim then runs with its fixed-step algorithm, step by step; every
output of both is recorded at t = 0 and after each step into ``cosim.csv``, and figures are drawn
from it.
"""
from __future__ import annotations

import csv
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import numpy.typing as npt

from crane_sim.configuration import config_dir
from crane_sim.errors import CraneSimError, ParameterError
from crane_sim.fmu import DEFAULT_COSIM_CRANE
from crane_sim.fmu.build import build_commander_fmu, build_crane_fmu

CRANE_FMU = 'crane.fmu'
COMMANDER_FMU = 'commander.fmu'
COMMANDER_PARAMS = 'commander.yaml'
DEFAULT_CRANE = DEFAULT_COSIM_CRANE
OSP = '{http://opensimulationplatform.com/MSMI/OSPSystemStructure}'

Vec = npt.NDArray[np.float64]


class CosimError(CraneSimError):
    """libcosim could not load or step the system."""


@dataclass
class CosimResult:
    """A co-simulation's record: times (n + 1,) s, t = 0 then after each of n steps, and
    every real input and output by 'simulator.variable'; the files written."""

    t_s: Vec
    values: dict[str, Vec]
    files: list[Path] = field(default_factory=list)


def _simulators(structure: Path) -> tuple[dict[str, str], float]:
    """The structure's {simulator name: FMU file} and its base step (s)."""
    try:
        root = ET.parse(structure).getroot()
    except (OSError, ET.ParseError) as err:
        raise ParameterError(f'structure = {str(structure)!r}: {err}; allowed: an '
                             'OspSystemStructure.xml') from err
    sims = {s.get('name', ''): s.get('source', '') for s in root.iter(f'{OSP}Simulator')}
    for name, source in sims.items():
        if source not in (CRANE_FMU, COMMANDER_FMU):
            raise ParameterError(f'{structure}: simulator {name} source = {source!r}; allowed: '
                                 f'{CRANE_FMU!r} or {COMMANDER_FMU!r} (built here)')
    step = root.find(f'{OSP}BaseStepSize')
    return sims, float(step.text or 'nan') if step is not None else float('nan')


def run_cosim(structure: str | Path, output: Path, *, params: Sequence[str | Path] | None = None,
              duration_s: float | None = None) -> CosimResult:
    """Build the FMUs of structure into output, run it there, write cosim.csv and figures.

    Args:
        structure: an OspSystemStructure.xml naming crane.fmu and commander.fmu.
        output: the results folder (made if missing).
        params: the crane's params files (default config/antisway_demo.yaml).
        duration_s: simulated time (default the commander's cycle).
    Raises:
        ParameterError: a bad structure, params file or duration.
        CosimError: libcosim refused the structure or a step (its message).
    """
    from libcosimpy.CosimEnums import (  # type: ignore[import-untyped]
        CosimVariableCausality,
        CosimVariableType,
    )
    from libcosimpy.CosimExecution import CosimExecution  # type: ignore[import-untyped]
    from libcosimpy.CosimLogging import (  # type: ignore[import-untyped]
        CosimLogLevel,
        log_output_level,
    )
    from libcosimpy.CosimObserver import CosimObserver  # type: ignore[import-untyped]

    from crane_sim.model.scenario import load_scenario

    structure = Path(structure)
    sims, step_s = _simulators(structure)
    crane_params = list(params or [config_dir() / DEFAULT_CRANE])
    commander_params = crane_params + [structure.parent / COMMANDER_PARAMS]
    output.mkdir(parents=True, exist_ok=True)
    if CRANE_FMU in sims.values():
        build_crane_fmu(crane_params, output / CRANE_FMU)
    if COMMANDER_FMU in sims.values():
        build_commander_fmu(commander_params, output / COMMANDER_FMU)
    if duration_s is None:
        duration_s = load_scenario(commander_params).cycle.duration_s
    if not (step_s > 0.0 and duration_s >= step_s):
        raise ParameterError(f'{structure}: BaseStepSize = {step_s!r} s, duration '
                             f'{duration_s!r} s; allowed: 0 < step <= duration')
    shutil.copyfile(structure, output / 'OspSystemStructure.xml')
    log_output_level(CosimLogLevel.WARNING)
    try:
        execution = CosimExecution.from_osp_config_file(str(output / 'OspSystemStructure.xml'))
    except AssertionError as err:
        raise CosimError(f'libcosim: {err}') from err
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    initial = CosimObserver.create_time_series()
    """libcosim initializes the FMUs in its first step: the last-value observer sees t = 0
    only as it was after it; a time series keeps step 0, the values at t = 0."""
    execution.add_observer(observer=initial)
    columns: list[tuple[str, int, list[int]]] = []
    names: list[str] = []
    for info in execution.slave_infos():
        own = [v for v in execution.slave_variables(info.index)
               if v.type == CosimVariableType.REAL.value and v.causality in (
                   CosimVariableCausality.INPUT.value, CosimVariableCausality.OUTPUT.value)]
        columns.append((info.name.decode(), info.index, [v.reference for v in own]))
        names += [f'{info.name.decode()}.{v.name.decode()}' for v in own]
        for v in own:
            initial.start_time_series(info.index, value_reference=v.reference,
                                      variable_type=CosimVariableType.REAL)
    steps = int(round(duration_s / step_s))
    rows = np.zeros((steps + 1, len(names)))
    for k in range(steps):
        if not execution.step():
            raise CosimError(f'libcosim: the step from t = {k * step_s:g} s failed: '
                             f'{execution.status()}')
        if k == 0:
            rows[0] = [_step_zero(initial.time_series_real_samples(index, ref, 0, 2))
                       for _, index, refs in columns for ref in refs]
            for _, index, refs in columns:
                for ref in refs:
                    initial.stop_time_series(index, value_reference=ref,
                                             variable_type=CosimVariableType.REAL)
        rows[k + 1] = [value for _, index, refs in columns
                       for value in observer.last_real_values(slave_index=index,
                                                              variable_references=refs)]
    result = CosimResult(np.arange(steps + 1, dtype=np.float64) * step_s,
                         {name: rows[:, j] for j, name in enumerate(names)})
    result.files.append(_write_csv(result, output / 'cosim.csv'))
    result.files += _figures(result, output / 'figures')
    return result


def _step_zero(samples: tuple[list[int], list[int], list[float]]) -> float:
    """The value at step 0 of libcosimpy's time series samples (times, steps, values); asked
    for one sample it answers none, so two are asked for."""
    _, steps, values = samples
    if 0 not in steps:
        raise CosimError(f'libcosim: no value at t = 0 in its time series (steps {steps})')
    return float(values[steps.index(0)])


def read_cosim_csv(path: Path) -> CosimResult:
    """cosim.csv read back."""
    with path.open(newline='') as f:
        rows = list(csv.reader(f))
    table = np.array(rows[1:], dtype=float)
    return CosimResult(table[:, 0], {name: table[:, j + 1] for j, name in enumerate(rows[0][1:])})


def _write_csv(result: CosimResult, path: Path) -> Path:
    with path.open('w', newline='') as f:
        out = csv.writer(f)
        out.writerow(['t_s'] + list(result.values))
        for k, t in enumerate(result.t_s):
            out.writerow([repr(float(t))] + [repr(float(v[k])) for v in result.values.values()])
    return path


def _figures(result: CosimResult, folder: Path) -> list[Path]:
    """Commanded rates, sway and the hook's path of the crane simulator."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    v, t = result.values, result.t_s
    crane = next((name.split('.')[0] for name in v if name.endswith('.hook_x')), None)
    if crane is None:
        return []
    paths = []
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for name in ('slew_rate', 'luff_cylinder_rate', 'telescope_rate', 'winch_rate'):
        axes[0].plot(t, v[f'{crane}.{name}'], label=name)
    axes[0].set_ylabel('rate received, rad/s or m/s')
    axes[0].legend(fontsize='small')
    for name in ('sway_radial', 'sway_tangential'):
        axes[1].plot(t, np.degrees(v[f'{crane}.{name}']), label=name)
    axes[1].set_ylabel('rope angle, deg')
    axes[1].set_xlabel('time, s')
    axes[1].legend(fontsize='small')
    fig.suptitle('crane FMU on OSP (libcosim): commands and sway')
    paths.append(folder / 'commands_sway.png')
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(v[f'{crane}.tip_x'], v[f'{crane}.tip_y'], label='boom tip')
    ax.plot(v[f'{crane}.hook_x'], v[f'{crane}.hook_y'], label='hook')
    ax.set_xlabel('x, m')
    ax.set_ylabel('y, m')
    ax.set_aspect('equal')
    ax.legend()
    ax.set_title('crane FMU on OSP: boom tip and hook, seen from above')
    paths.append(folder / 'hook_path.png')
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths
