"""crane_sim.runtime is core: it imports no rclpy."""
from __future__ import annotations

import subprocess
import sys

from conftest import REPO


def test_runtime_imports_no_rclpy() -> None:
    code = ('import sys, crane_sim.runtime.pacing, crane_sim.runtime.commands, '
            "crane_sim.runtime.stats, crane_sim.configuration; print('rclpy' in sys.modules)")
    out = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == 'False'


def test_mypy_is_clean_on_the_runtime() -> None:
    result = subprocess.run([sys.executable, '-m', 'mypy', '--ignore-missing-imports',
                             '--no-error-summary', 'crane_sim/runtime',
                             'crane_sim/configuration.py'],
                            cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
