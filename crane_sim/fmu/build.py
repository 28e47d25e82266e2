"""``crane-sim fmu``: build the crane FMU (and the commander FMU of config/cosim) with pythonfmu.

pythonfmu writes the FMU: its generic binary (which runs the Python class in the Python that
loads it, or in a Python it starts), the class's script, a copy of pythonfmu and the params
files in resources/. Its modelDescription.xml then gets what pythonfmu does not write: the
unit definitions and every Real's unit, and the outputs as InitialUnknowns.
"""
from __future__ import annotations

import json
import shutil
import sys
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from pythonfmu import FmuBuilder  # type: ignore[import-untyped]

from crane_sim.errors import ParameterError
from crane_sim.fmu import commander, slave
from crane_sim.fmu.variables import UNITS, variables
from crane_sim.model.scenario import load_scenario


def build_crane_fmu(params: Sequence[str | Path], output: str | Path, *,
                    overrides: dict[str, Any] | None = None) -> Path:
    """Build the crane FMU of params files (and -p overrides) into output (a .fmu file).

    Returns:
        The FMU's path.
    Raises:
        ParameterError: a bad params file or value (as load_scenario), or an output that is
            not a .fmu file name.
    """
    output = Path(output)
    if output.suffix != '.fmu' or output.is_dir():
        raise ParameterError(f'--output = {str(output)!r}: allowed: a file name ending in .fmu')
    scenario = load_scenario(list(params), overrides=overrides)
    wind_drag = scenario.dynamics.wind.drag
    default = 'duty_cycle' if any(scenario.cycle.pulses) else 'inputs'
    built = _pack(params, output, 'crane_sim.fmu.slave', 'CraneSimFmu', slave.BUILD_FILE,
                  {'overrides': overrides or {}, 'commander': default,
                   'wind_drag': wind_drag})
    describe(built, wind_drag)
    return built


def build_commander_fmu(params: Sequence[str | Path], output: str | Path) -> Path:
    """Build the commander FMU (fmu.commander) of params files into output (a .fmu file).

    Raises:
        ParameterError: a bad params file or value (as load_scenario).
    """
    load_scenario(list(params))
    return _pack(params, Path(output), 'crane_sim.fmu.commander', 'CommanderFmu',
                 commander.BUILD_FILE, {})


def _pack(params: Sequence[str | Path], output: Path, module: str, name: str,
          build_file: str, info: dict[str, Any]) -> Path:
    """pythonfmu's FMU of the class module.name, the params files and build_file (info and
    the params files' names) in its resources."""
    with tempfile.TemporaryDirectory(prefix='crane_sim_fmu_') as tmp:
        folder = Path(tmp)
        names = []
        for i, path in enumerate(params):
            names.append(f'params_{i + 1}_{Path(path).name}')
            shutil.copyfile(path, folder / names[-1])
        (folder / build_file).write_text(json.dumps({'params': names} | info, indent=1))
        script = folder / f'{module.replace(".", "_")}.py'
        script.write_text(script_text(module, name))
        return _pythonfmu_build(script, output, [folder / n for n in names + [build_file]])


def script_text(module: str, name: str) -> str:
    """The script pythonfmu packs: it imports the FMU's class from crane_sim. Its file name is
    the module name the FMU's binary imports, one per class (two FMUs of one module name in one
    process share the first one's module).

    pythonfmu 0.7's loader runs the script on every instantiation and then releases a reference
    to the module's namespace that it does not own (its findClass decrefs the borrowed
    PyModule_GetDict): the script takes one each time it runs, else the namespace is freed
    under the module and the next instantiation, or the interpreter's exit, crashes.
    """
    return (f'"""The FMU\'s class ({module})."""\n'
            'import ctypes\n\n'
            f'from {module} import {name}  # noqa: F401\n\n'
            '# pythonfmu releases a reference to this namespace each time it runs this file.\n'
            'ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))\n')


def _pythonfmu_build(script: Path, output: Path, files: list[Path]) -> Path:
    """pythonfmu's builder, with fmi2GetFMUstate/fmi2SetFMUstate and the state's
    serialization on; sys.path as it was."""
    output.parent.mkdir(parents=True, exist_ok=True)
    path = list(sys.path)
    try:
        return Path(FmuBuilder.build_FMU(script, dest=output, project_files=files,
                                         canGetAndSetFMUstate=True,
                                         canSerializeFMUstate=True))
    finally:
        sys.path[:] = path
        sys.modules.pop(script.stem, None)


def describe(fmu: Path, wind_drag: bool) -> None:
    """Add to fmu's modelDescription.xml the units of every Real, their UnitDefinitions, and
    the outputs as InitialUnknowns (in place)."""
    with zipfile.ZipFile(fmu) as z:
        entries = {name: z.read(name) for name in z.namelist()}
    root = ET.fromstring(entries['modelDescription.xml'])
    units = {v.name: v.unit for v in variables(wind_drag)}
    used = set()
    for var in root.iter('ScalarVariable'):
        real = var.find('Real')
        unit = units.get(var.get('name', ''), '')
        if real is not None and unit:
            real.set('unit', unit)
            used.add(unit)
    definitions = ET.Element('UnitDefinitions')
    for unit in sorted(used):
        base, factor = UNITS[unit]
        node = ET.SubElement(definitions, 'Unit', name=unit)
        attrs = {k: str(e) for k, e in base.items()}
        if factor != 1.0:
            attrs['factor'] = repr(factor)
        ET.SubElement(node, 'BaseUnit', attrs)
    cosim = root.find('CoSimulation')
    root.insert(list(root).index(cosim) + 1 if cosim is not None else 0, definitions)
    structure = root.find('ModelStructure')
    outputs = structure.find('Outputs') if structure is not None else None
    if structure is not None and outputs is not None:
        initial = ET.SubElement(structure, 'InitialUnknowns')
        for unknown in outputs:
            ET.SubElement(initial, 'Unknown', index=unknown.get('index', ''))
    ET.indent(root)
    entries['modelDescription.xml'] = ET.tostring(root, encoding='UTF-8', xml_declaration=True)
    with zipfile.ZipFile(fmu, 'w', zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data)
