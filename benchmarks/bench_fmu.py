"""FMU benchmark: the paper's 50 s cycle in fmpy at 20 ms communication steps against real time
and against the offline runs.

It builds the crane FMU of config/paper_cycle.yaml and times, in this process on one core
(wall and CPU, the best and the median of --repeat rounds, numba's cache warm):
- the FMU in fmpy's FMU2Slave: instantiate and initialize, then 2,500 fmi2DoStep calls of
  20 ms, each followed by fmi2GetReal of every output (35), for both integrators;
- the same steps on fmu.stepper.CoSimCrane without FMI (the adapter's cost apart);
- the offline runs of the cycle (crane-sim simulate: fixed_step and adaptive).
It prints each with its real-time factor (50 s / wall) and its ratio to the offline run, and
the load average beside them.

    python benchmarks/bench_fmu.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from crane_sim.fmu.build import build_crane_fmu
from crane_sim.fmu.stepper import CoSimCrane
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / 'config' / 'paper_cycle.yaml'
STEP_S = 0.02
CYCLE_S = 50.0


def timed(work: Callable[[], None], repeat: int) -> tuple[float, float, float]:
    """(best wall, median wall, median CPU) of repeat runs of work, s."""
    walls, cpus = [], []
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        work()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return min(walls), statistics.median(walls), statistics.median(cpus)


def fmpy_cycle(fmu_path: Path, unzipped: str, method: str) -> Callable[[], None]:
    """The cycle in fmpy's FMU2Slave, every output read after every step."""
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == 'output']
    steps = int(round(CYCLE_S / STEP_S))

    def work() -> None:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName='bench')
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0, stopTime=CYCLE_S)
        fmu.enterInitializationMode()
        fmu.setString([vr['integrator.method']], [method])
        fmu.exitInitializationMode()
        for k in range(steps):
            fmu.doStep(currentCommunicationPoint=k * STEP_S, communicationStepSize=STEP_S)
            fmu.getReal(outputs)
        fmu.terminate()
        fmu.freeInstance()
    return work


def stepper_cycle(method: str) -> Callable[[], None]:
    """The same steps on CoSimCrane, outputs after every step, no FMI."""
    scenario = load_scenario([PAPER], overrides={'integrator.method': method})
    steps = int(round(CYCLE_S / STEP_S))

    def work() -> None:
        crane = CoSimCrane(scenario, 'duty_cycle', CYCLE_S)
        for k in range(steps):
            crane.step(k * STEP_S, STEP_S)
            crane.outputs()
    return work


def offline(method: str) -> Callable[[], None]:
    scenario = load_scenario([PAPER])

    def work() -> None:
        simulate(scenario.dynamics, scenario.cycle, method=method)
    return work


def main() -> int:
    args = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    args.add_argument('--repeat', type=int, default=5, help='rounds of each (default 5)')
    opts = args.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_crane_fmu([PAPER], Path(tmp) / 'crane.fmu')
        unzipped = extract(str(fmu), unzipdir=str(Path(tmp) / 'unzipped'))
        rows: list[tuple[str, tuple[float, float, float]]] = []
        for method in ('fixed_step', 'adaptive'):
            offline(method)()
            stepper_cycle(method)()
            fmpy_cycle(fmu, unzipped, method)()
            rows.append((f'offline simulate, {method}', timed(offline(method), opts.repeat)))
            rows.append((f'CoSimCrane steps, {method}', timed(stepper_cycle(method),
                                                              opts.repeat)))
            rows.append((f'fmpy FMU2Slave, {method}', timed(fmpy_cycle(fmu, unzipped, method),
                                                           opts.repeat)))
    print(f'the paper cycle ({CYCLE_S:g} s) at {STEP_S * 1e3:g} ms communication steps, '
          f'{opts.repeat} rounds; load average {Path("/proc/loadavg").read_text().strip()}')
    print(f'{"run":34s} {"best s":>8s} {"median s":>9s} {"CPU s":>7s} {"x real time":>12s} '
          f'{"x offline":>10s} {"us/step":>8s}')
    for i, (name, (best, median, cpu)) in enumerate(rows):
        base = rows[i - i % 3][1][1]
        print(f'{name:34s} {best:8.3f} {median:9.3f} {cpu:7.3f} {CYCLE_S / median:12.0f} '
              f'{median / base:10.2f} {median / (CYCLE_S / STEP_S) * 1e6:8.0f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
