"""Generated FMI 2.0 call sequences (fmi_machine.py) against the crane FMU, its master in a
child process: every call answers the status FMI 2.0's state machine allows, the reason is in
last_error, reset and states give bits a fresh instance gives, and the master's process never
dies, at exit neither. A short run here (bounded examples); benchmarks/fuzz_fmu.py runs more.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from conftest import CONFIG, REPO
from fmi_machine import COUNTS, WORKER, make_machine
from hypothesis import HealthCheck, settings
from hypothesis.stateful import run_state_machine_as_test

EXAMPLES = 12
STEPS = 25
"""12 sequences of up to 25 rules (about 40 FMI calls each with the last_error reads): some
30 s on a loaded 2-core machine, most of it the child's first instantiation."""


@pytest.fixture(scope='module')
def fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('fmu') / 'crane.fmu'
    subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'fmu', str(CONFIG / 'paper_cycle.yaml'),
                    '--output', str(out)], check=True, cwd=REPO, timeout=300)
    return out


def test_generated_sequences_answer_as_fmi_allows(fmu: Path) -> None:
    COUNTS.clear()
    machine = make_machine(fmu)
    run_state_machine_as_test(machine, settings=settings(
        max_examples=EXAMPLES, stateful_step_count=STEPS, deadline=None, derandomize=True,
        database=None, suppress_health_check=list(HealthCheck)))
    worker = WORKER.pop('w')
    assert worker.close() == 0, worker.proc.stderr.read()[-2000:]
    assert COUNTS['crash'] == COUNTS['hang'] == COUNTS['silent'] == 0, COUNTS
    assert sum(COUNTS.values()) >= EXAMPLES
    assert COUNTS['clear error'] > 0, COUNTS
