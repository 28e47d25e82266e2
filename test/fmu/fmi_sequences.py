"""Set FMI call sequences against the crane FMU through fmpy, one per run of this script in a
child process (test_fmu_machine.py checks the exit status and the JSON printed):

    python fmi_sequences.py issue27 CRANE.fmu      the sequence that crashed issue 27's master
    python fmi_sequences.py save CRANE.fmu FILE    50 steps, the state serialized into FILE,
                                                   25 more steps: their outputs
    python fmi_sequences.py load CRANE.fmu FILE    a new process: FILE deserialized into a new
                                                   instance, set, 25 steps: their outputs
    python fmi_sequences.py refused CRANE.fmu      simulate_fmu with a NaN input from 0.2 s
    python fmi_sequences.py inputs CRANE.fmu       commander inputs with a rope the duty cycle
                                                   would drive past the winch's limit
    python fmi_sequences.py tipping HEAVY.fmu      the heavy lift over the side until it tips
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

OUTPUTS = ['hook_x', 'hook_y', 'hook_z', 'tension', 'slew_rate']
INPUTS = ['command.slew_rad_per_s', 'command.luff_cylinder_m_per_s',
          'command.telescope_m_per_s', 'command.winch_m_per_s']


class Fmu:
    def __init__(self, path: str) -> None:
        self.path = path
        self.md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.folder = extract(path)

    def instance(self, name: str, logging: bool = False) -> FMU2Slave:
        fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.folder,
                        modelIdentifier=self.md.coSimulation.modelIdentifier,
                        instanceName=name)
        fmu.instantiate(loggingOn=logging)
        return fmu

    def started(self, name: str, **values: Any) -> FMU2Slave:
        fmu = self.instance(name)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for key, value in values.items():
            if isinstance(value, str):
                fmu.setString([self.vr[key]], [value])
            else:
                fmu.setReal([self.vr[key]], [float(value)])
        fmu.exitInitializationMode()
        return fmu

    def last_error(self, fmu: FMU2Slave) -> str:
        return fmu.getString([self.vr['last_error']])[0].decode()


def status(call: Any) -> int:
    try:
        call()
    except FMICallException as err:
        return int(err.status)
    return 0


def issue27(f: Fmu) -> dict[str, Any]:
    """Logging on, get/set FMU state, serialize it, fatal parameter errors on two other
    instances, then terminate and free every instance."""
    out: dict[str, Any] = {}
    a = f.instance('a', logging=True)
    a.setupExperiment(startTime=0.0)
    a.enterInitializationMode()
    a.exitInitializationMode()
    a.doStep(0.0, 0.02)
    state = a.getFMUstate()
    a.setFMUstate(state)
    out['serialized_bytes'] = len(a.serializeFMUstate(state))
    a.freeFMUstate(state)
    others = []
    for name in ('b', 'c'):
        b = f.instance(name, logging=True)
        b.setupExperiment(startTime=0.0)
        b.enterInitializationMode()
        out[f'{name}_set'] = status(lambda b=b: b.setReal([f.vr['load.mass_kg']], [-5.0]))
        out[f'{name}_last_error'] = f.last_error(b)
        others.append(b)
    out['terminate'] = [status(fmu.terminate) for fmu in [a] + others]
    for fmu in [a] + others:
        fmu.freeInstance()
    return out


def run_on(fmu: FMU2Slave, f: Fmu, t: float, n: int) -> list[list[float]]:
    rows = []
    for k in range(n):
        fmu.doStep(t + k * 0.02, 0.02)
        rows.append(fmu.getReal([f.vr[name] for name in OUTPUTS]))
    return rows


def save(f: Fmu, file: str) -> dict[str, Any]:
    fmu = f.started('saver', **{'integrator.method': 'fixed_step'})
    run_on(fmu, f, 0.0, 50)
    state = fmu.getFMUstate()
    Path(file).write_bytes(fmu.serializeFMUstate(state))
    fmu.freeFMUstate(state)
    rows = run_on(fmu, f, 1.0, 25)
    fmu.terminate()
    fmu.freeInstance()
    return {'rows': [[x.hex() for x in row] for row in rows]}


def load(f: Fmu, file: str) -> dict[str, Any]:
    fmu = f.started('loader')
    state = fmu.deSerializeFMUstate(Path(file).read_bytes())
    fmu.setFMUstate(state)
    fmu.freeFMUstate(state)
    rows = run_on(fmu, f, 1.0, 25)
    damaged = bytearray(Path(file).read_bytes())
    damaged[-1] ^= 0xFF
    bad = fmu.deSerializeFMUstate(bytes(damaged))
    refused = status(lambda: fmu.setFMUstate(bad))
    out = {'rows': [[x.hex() for x in row] for row in rows], 'damaged_set': refused,
           'damaged_reason': f.last_error(fmu)}
    fmu.freeInstance()
    return out


def refused(f: Fmu) -> dict[str, Any]:
    """simulate_fmu over 1 s with a NaN slew input from 0.2 s: where it stops, and how a
    master finds out (the last time, and last_error of an instance it passed in)."""
    signal = np.zeros(3, dtype=[('time', np.float64)] + [(n, np.float64) for n in INPUTS])
    signal['time'] = [0.0, 0.19, 0.2]
    signal['command.slew_rad_per_s'] = [0.1, 0.1, math.nan]
    values = {'commander': 'inputs', 'integrator.method': 'fixed_step'}
    run = simulate_fmu(f.path, step_size=0.02, stop_time=1.0, output_interval=0.02,
                       input=signal, start_values=values, output=['hook_x'])
    fmu = f.instance('mine')
    mine = simulate_fmu(f.folder, step_size=0.02, stop_time=1.0, output_interval=0.02,
                        input=signal, start_values=values, output=['hook_x'],
                        model_description=f.md, fmu_instance=fmu, terminate=False)
    out = {'rows': len(run), 'last_t': float(run['time'][-1]), 'mine_rows': len(mine),
           'last_error': f.last_error(fmu)}
    fmu.freeInstance()
    return out


def inputs(f: Fmu) -> dict[str, Any]:
    """A 2.5 m rope: the paper's cycle pays out 1.5 m more (past the winch's 3 m), which
    matters only where the crane follows that cycle."""
    out = {}
    for commander in ('inputs', 'duty_cycle'):
        fmu = f.instance(commander)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setString([f.vr['commander']], [commander])
        fmu.setReal([f.vr['crane.initial_rope_length_m']], [2.5])
        out[commander] = status(fmu.exitInitializationMode)
        out[f'{commander}_last_error'] = f.last_error(fmu)
        if out[commander] == 0:
            out['winch'] = fmu.getReal([f.vr['winch']])[0]
        fmu.freeInstance()
    return out


def tipping(f: Fmu) -> dict[str, Any]:
    """The heavy lift over the side at 20 ms steps until a step is refused: where, why, and
    the outputs then."""
    fmu = f.started('heavy', **{'integrator.method': 'fixed_step'})
    k, code = 0, 0
    while k < 2000 and code == 0:
        code = status(lambda k=k: fmu.doStep(k * 0.02, 0.02))
        k += 1
    out = {'status': code, 'steps': k, 'last_error': f.last_error(fmu),
           'margin': fmu.getReal([f.vr['tipping_margin']])[0],
           'hook': [x.hex() for x in fmu.getReal([f.vr[f'hook_{c}'] for c in 'xyz'])],
           'after': status(lambda: fmu.doStep(k * 0.02, 0.02))}
    fmu.freeInstance()
    return out


def main(what: str, path: str, *rest: str) -> int:
    f = Fmu(path)
    result = {'issue27': issue27, 'save': save, 'load': load, 'refused': refused,
              'inputs': inputs, 'tipping': tipping}[what](f, *rest)
    print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main(*sys.argv[1:]))
