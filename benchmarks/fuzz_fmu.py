"""Generated FMI 2.0 call sequences against the crane FMU (issue 29's FMU row): prints how many
sequences were tried and how each ended (clear error: it met at least one refusal, each with
the status FMI 2.0 allows and a reason in last_error; documented result: only allowed calls,
each fmi2OK; crash: the master's process died, at exit too; hang: a call unanswered for 120 s;
silent: a call that should have been refused answered fmi2OK), with the FMI calls made.

    python benchmarks/fuzz_fmu.py [--examples N] [--steps S] [--seed K] [--fmu CRANE.fmu]
        N sequences (default 2000) of up to S rules (default 40); the FMU built from
        config/paper_cycle.yaml unless given.

The machine is test/fmu/fmi_machine.py (the test suite runs it with 12 sequences); its
master is a child process (test/fmu/fmi_worker.py), so that a crash is counted, not suffered.
A sequence that fails stops the run with hypothesis's shrunk example.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test' / 'fmu'))

from fmi_machine import COUNTS, PROGRESS, WORKER, Worker, make_machine  # noqa: E402

OUTCOMES = ('clear error', 'documented result', 'crash', 'hang', 'silent')


def main() -> int:
    args = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    args.add_argument('--examples', type=int, default=2000)
    args.add_argument('--steps', type=int, default=40)
    args.add_argument('--seed', type=int, default=0)
    args.add_argument('--fmu', type=Path, help='a crane FMU (default: built here)')
    opts = args.parse_args()
    from hypothesis import HealthCheck, seed, settings
    from hypothesis.stateful import run_state_machine_as_test

    with tempfile.TemporaryDirectory(prefix='fuzz_fmu_') as tmp:
        fmu = opts.fmu
        if fmu is None:
            fmu = Path(tmp) / 'crane.fmu'
            subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'fmu',
                            str(REPO / 'config' / 'paper_cycle.yaml'), '--output', str(fmu)],
                           check=True, cwd=REPO, capture_output=True)
        machine = make_machine(fmu)
        PROGRESS['every'] = 100
        calls = {'n': 0}
        original = Worker.request

        def counted(self: Worker, **kw: object) -> tuple[int, object]:
            calls['n'] += 1
            return original(self, **kw)

        Worker.request = counted  # type: ignore[method-assign]
        start = time.monotonic()
        failure = ''
        try:
            seed(opts.seed)(run_state_machine_as_test)(machine, settings=settings(
                max_examples=opts.examples, stateful_step_count=opts.steps, deadline=None,
                database=None, suppress_health_check=list(HealthCheck)))
        except Exception as err:  # noqa: BLE001 (reported in the table's note)
            failure = f'{type(err).__name__}: {str(err)[:3000]}'
        worker = WORKER.pop('w', None)
        exit_code = worker.close() if worker is not None else 0
        if exit_code != 0:
            COUNTS['crash'] += 1
        wall = time.monotonic() - start
    print(f'FMU (FMI 2.0 through fmpy, {opts.examples} examples of up to {opts.steps} rules, '
          f'seed {opts.seed}): {calls["n"]} FMI calls in {wall:.0f} s; the master exited '
          f'{exit_code}')
    print(f'{"interface":12}  {"sequences":>9}  ' + '  '.join(f'{o:>17}' for o in OUTCOMES))
    print(f'{"fmu":12}  {sum(COUNTS[o] for o in OUTCOMES):9d}  '
          + '  '.join(f'{COUNTS[o]:17d}' for o in OUTCOMES))
    if failure:
        print(f'FAILED: {failure}')
    return 1 if failure or exit_code else 0


if __name__ == '__main__':
    sys.exit(main())
