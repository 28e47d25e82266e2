"""The crane FMU in fmpy, run in a child process by test_fmpy.py (a crash here fails one test,
not pytest): python fmpy_checks.py CRANE.fmu COMMANDS.csv OUT_DIR.

Writes OUT_DIR/results.json (validation, statuses, log messages) and OUT_DIR/runs.npz (the
recorded outputs); the test compares them with offline runs.
"""
from __future__ import annotations

import json
import math
import sys
from ctypes import byref
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.validation import validate_fmu

from crane_sim.model.commanded import read_commands

HOOK = ['hook_x', 'hook_y', 'hook_z']
RATES = ['slew_rate', 'luff_cylinder_rate', 'telescope_rate', 'winch_rate']
INPUTS = ['command.slew_rad_per_s', 'command.luff_cylinder_m_per_s',
          'command.telescope_m_per_s', 'command.winch_m_per_s']
MESSAGES: list[str] = []


def _log(env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
    MESSAGES.append(f'{status}|{message.decode(errors="replace")}')


class Crane:
    """One instance of the FMU through fmpy's FMU2Slave, logging into MESSAGES."""

    def __init__(self, path: str, name: str) -> None:
        self.md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(path),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(_log)
        from fmpy import calloc, free
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(byref(self.callbacks))
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.t = 0.0

    def start(self, **values: Any) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in values.items():
            self.set(name, value)
        self.fmu.exitInitializationMode()

    def set(self, name: str, value: Any) -> None:
        vr = [self.vr[name]]
        if isinstance(value, str):
            self.fmu.setString(vr, [value])
        elif isinstance(value, bool):
            self.fmu.setBoolean(vr, [value])
        else:
            self.fmu.setReal(vr, [float(value)])

    def get(self, names: list[str]) -> list[float]:
        return list(self.fmu.getReal([self.vr[n] for n in names]))

    def step(self, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h


def status_of(call: Any) -> int:
    """0 if call() passes, else the FMI status fmpy raised."""
    try:
        call()
    except FMICallException as err:
        return int(err.status)
    return 0


def main(fmu: str, commands: str, out: str, demo_fmu: str) -> int:
    folder = Path(out)
    results: dict[str, Any] = {'validation': list(validate_fmu(fmu))}
    arrays: dict[str, Any] = {}

    # The paper's cycle, commander duty_cycle, 20 ms steps, fixed-step RK4.
    run = simulate_fmu(fmu, step_size=0.02, stop_time=50.0, output_interval=0.02,
                       start_values={'integrator.method': 'fixed_step'}, output=HOOK)
    arrays['cycle_t'] = run['time']
    arrays['cycle_hook'] = np.column_stack([run[n] for n in HOOK])

    # The feedback controller as the commander, following the demo's cycle, 20 ms steps.
    run = simulate_fmu(demo_fmu, step_size=0.02, stop_time=10.0, output_interval=0.02,
                       start_values={'commander': 'feedback', 'integrator.method': 'fixed_step'},
                       output=HOOK)
    arrays['feedback_t'] = run['time']
    arrays['feedback_hook'] = np.column_stack([run[n] for n in HOOK])

    # Inputs from a CSV (fmpy sets each row at its communication point), held over each step.
    t_ns, rates = read_commands(commands)
    signal = np.zeros(len(t_ns), dtype=[('time', np.float64)] + [(n, np.float64)
                                                                  for n in INPUTS])
    signal['time'] = t_ns / 1e9
    for i, name in enumerate(INPUTS):
        signal[name] = rates[:, i]
    run = simulate_fmu(fmu, step_size=0.02, stop_time=float(signal['time'][-1]) + 0.02,
                       output_interval=0.02, input=signal, output=HOOK + RATES,
                       start_values={'commander': 'inputs', 'integrator.method': 'fixed_step'})
    arrays['inputs_t'] = run['time']
    arrays['inputs_hook'] = np.column_stack([run[n] for n in HOOK])
    arrays['inputs_received'] = np.column_stack([run[n] for n in RATES])

    # Two instances side by side in this process, with different loads.
    heavy, light = Crane(fmu, 'heavy'), Crane(fmu, 'light')
    heavy.start(**{'integrator.method': 'fixed_step', 'load.mass_kg': 80.0})
    light.start(**{'integrator.method': 'fixed_step', 'rope.stiffness_n_per_m': 5.0e4})
    pair = []
    for _ in range(500):
        heavy.step(0.02)
        light.step(0.02)
        pair.append(heavy.get(HOOK) + light.get(HOOK))
    arrays['pair_hook'] = np.array(pair)

    # Roll back: get the state, step, set it, step again; then reset.
    crane = Crane(fmu, 'rollback')
    crane.start(**{'integrator.method': 'fixed_step'})
    initial = crane.get(HOOK)
    for _ in range(100):
        crane.step(0.02)
    state = crane.fmu.getFMUstate()
    saved_t = crane.t
    first = []
    for _ in range(50):
        crane.step(0.02)
        first.append(crane.get(HOOK))
    crane.fmu.setFMUstate(state)
    crane.t = saved_t
    second = []
    for _ in range(50):
        crane.step(0.02)
        second.append(crane.get(HOOK))
    crane.fmu.freeFMUstate(state)
    arrays['rollback_first'], arrays['rollback_second'] = np.array(first), np.array(second)
    crane.fmu.reset()
    crane.t = 0.0
    crane.start(**{'integrator.method': 'fixed_step'})
    results['reset_hook'] = crane.get(HOOK)
    results['initial_hook'] = initial

    # The errors: each a non-OK status and a log message; this process goes on.
    errors: dict[str, Any] = {}

    def case(name: str, call: Any, instance: Crane) -> None:
        MESSAGES.clear()
        errors[name] = {'status': status_of(call), 'log': list(MESSAGES)}
        MESSAGES.clear()
        errors[name]['after'] = status_of(lambda: instance.step(0.02))
        errors[name]['after_log'] = list(MESSAGES)

    bad = Crane(fmu, 'bad_parameter')
    bad.fmu.setupExperiment(startTime=0.0)
    bad.fmu.enterInitializationMode()
    MESSAGES.clear()
    errors['parameter'] = {'status': status_of(lambda: bad.set('load.mass_kg', -5.0)),
                           'log': list(MESSAGES)}
    for name, value in (('nan_input', math.nan), ('rate_beyond', 0.9)):
        c = Crane(fmu, name)
        c.start(commander='inputs')
        c.step(0.02)
        c.set('command.slew_rad_per_s', value)
        case(name, lambda c=c: c.step(0.02), c)
    for name, h in (('zero_step', 0.0), ('negative_step', -0.02)):
        c = Crane(fmu, name)
        c.start()
        case(name, lambda c=c, h=h: c.fmu.doStep(currentCommunicationPoint=0.0,
                                                   communicationStepSize=h), c)
    results['errors'] = errors
    (folder / 'results.json').write_text(json.dumps(results, indent=1))
    np.savez(folder / 'runs.npz', **arrays)
    return 0


if __name__ == '__main__':
    sys.exit(main(*sys.argv[1:5]))
