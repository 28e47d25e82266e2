"""House rules that a tool can check: lint, types of the core, the core free of rclpy."""
from __future__ import annotations

import subprocess
import sys

from conftest import REPO


def test_ruff_is_clean() -> None:
    """ament-like lint (ruff.toml: 99 columns, single quotes) over the package, tests,
    benchmarks and the docs' examples."""
    result = subprocess.run([sys.executable, '-m', 'ruff', 'check', 'crane_sim', 'test',
                             'benchmarks', 'docs/examples'], cwd=REPO, capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_is_clean_on_the_core() -> None:
    result = subprocess.run([sys.executable, '-m', 'mypy', '--ignore-missing-imports',
                             '--no-error-summary', 'crane_sim/model', 'crane_sim/contract.py',
                             'crane_sim/runtime/trajectory', 'crane_sim/commanders.py'],
                            cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_core_imports_no_rclpy() -> None:
    code = ('import sys, crane_sim.model.system, crane_sim.model.scenario, crane_sim.contract, '
            'crane_sim.runs.offline, crane_sim.runs.trajectory, crane_sim.report.paper, '
            'crane_sim.runtime.trajectory, crane_sim.commanders; '
            "print('rclpy' in sys.modules)")
    out = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == 'False'
