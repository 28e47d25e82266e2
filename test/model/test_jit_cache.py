"""The compiled kernels' on-disk cache follows every source file of the core.

numba keys a function's cache on its own file; the core's kernels call (and inline) functions
of other modules, so crane_sim.model._jit names the cache directory after a hash of all of the
core's sources. These tests edit a copy of the package and check that a kernel in one module
sees a change in another module's function, through the cache.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from model_helpers import REPO

CHILD = """
import json, sys
import numpy as np
from crane_sim.model import _jit, kernels
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import initial_state, parameter_vector
sc = load_scenario([sys.argv[1]])
p = parameter_vector(sc.dynamics)
y = initial_state(sc.dynamics) if len(sys.argv) < 3 else np.array(json.loads(sys.argv[2]))
dy, aux = np.zeros_like(y), np.zeros(kernels.N_AUX)
zero = np.zeros(4)
kernels.rhs(0.0, y, 0.0, np.array(sc.dynamics.q0), zero, zero, p, dy, aux)
print(json.dumps({'dir': str(_jit.cache_dir()), 'caching': _jit.CACHING,
                  'stretch': aux[1], 'y': y.tolist(),
                  'hits': sum(kernels.rhs.stats.cache_hits.values())}))
"""


def _copy_package(tmp_path: Path) -> Path:
    root = tmp_path / 'src'
    shutil.copytree(REPO / 'crane_sim', root / 'crane_sim',
                    ignore=shutil.ignore_patterns('__pycache__'))
    return root


def _run(root: Path, cache: Path, *state: str) -> dict:
    env = dict(os.environ)
    env['PYTHONPATH'] = str(root)
    env['NUMBA_CACHE_DIR'] = str(cache)
    env.pop('NUMBA_DISABLE_JIT', None)
    out = subprocess.run([sys.executable, '-c', CHILD, str(REPO / 'config/paper_cycle.yaml'),
                          *state],
                         env=env, cwd=root, capture_output=True, text=True, timeout=300,
                         check=True)
    return json.loads(out.stdout)


def test_a_change_in_another_module_recompiles(tmp_path: Path) -> None:
    root = _copy_package(tmp_path)
    cache = tmp_path / 'cache'
    first = _run(root, cache)
    again = _run(root, cache)
    # Unchanged sources: the same directory, and the second process loads rhs from it.
    assert again['dir'] == first['dir'] and Path(first['dir']).parent == cache
    assert again['hits'] > 0 and again['stretch'] == first['stretch']
    assert any(Path(first['dir']).rglob('*.nbi'))
    # Lengthen the boom by 0.1 m in kinematics.py only (rhs lives in equations.py): from the
    # same state the rope's elongation changes by about 0.1 m * cos(alpha) * (eta / l); a stale
    # cache would repeat the old value.
    kin = root / 'crane_sim/model/kinematics.py'
    text = kin.read_text()
    assert 'bx = p[P_HEEL] + boom * ca' in text
    kin.write_text(text.replace('bx = p[P_HEEL] + boom * ca',
                                'bx = p[P_HEEL] + (boom + 0.1) * ca'))
    changed = _run(root, cache, json.dumps(first['y']))
    assert changed['dir'] != first['dir']
    assert changed['hits'] == 0
    assert abs(changed['stretch'] - first['stretch']) > 0.01


def test_an_unwritable_cache_compiles_instead(tmp_path: Path) -> None:
    # No hashed directory can be made under /proc: the kernels compile at start and nothing
    # is cached beside the sources (numba's per-file fallback, which could go stale).
    root = _copy_package(tmp_path)
    result = _run(root, Path('/proc/crane_sim_no_cache'))
    assert result['caching'] is False and result['hits'] == 0
    assert not any((root / 'crane_sim').rglob('*.nbi'))
