"""Build the compiled core's on-disk cache once, so that a user's first run is as fast as the
second: `python -m crane_sim.warm` (scripts/bootstrap.sh runs it).

numba compiles a kernel the first time it is called and keeps the machine code in the cache
directory of this version of the core's sources (crane_sim.model._jit.cache_dir()). From an
empty cache the first `crane-sim simulate` waits for that compilation (16 s for
`--commander trajectory` on this project's 2-core machine, against 0.06 s after), and
crane_dynamics is silent for as long before its first step. This module runs, on a short run
of the paper's crane, every compiled entry point a first run uses: the offline run with both
integrators (`crane-sim simulate`, `--method fixed_step`), a commander's run
(`--commander trajectory`), the node's stepper (crane_dynamics: a step and its outputs), then
leaves WARM_MARKER in the cache directory. A node that finds no marker says in its log that it
compiles, and how long that takes (FIRST_COMPILE_S).

Nothing here imports rclpy.
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

from crane_sim.configuration import config_file
from crane_sim.model import _jit

WARM_MARKER = 'warm.json'
"""The file crane_sim.warm leaves in the cache directory once every entry point is cached."""
FIRST_COMPILE_S = (30, 120)
"""How long the compilation from an empty cache takes, s of wall time: 47 s of CPU for every
entry point (26 s for crane_dynamics alone), 110 s of wall time at a load average of 5.5 on
this project's 2-core machine (benchmarks/README.md, "First run")."""


def marker() -> Path:
    """The warm marker of this version of the core's sources."""
    return _jit.cache_dir() / WARM_MARKER


def is_warm() -> bool:
    """Whether crane_sim.warm has built the cache of this version of the core (or numba is
    off: nothing then compiles)."""
    if _jit.numba is None or _jit.numba.config.DISABLE_JIT:
        return True
    return _jit.CACHING and marker().is_file()


_noticed: list[bool] = []   # the notice was given in this process (its kernels compile once)


def compile_notice() -> str | None:
    """The line a node logs before it builds the model when it will compile (None: cached, or
    said already in this process, whose kernels then are compiled)."""
    if is_warm() or _noticed:
        return None
    _noticed.append(True)
    low, high = FIRST_COMPILE_S
    where = _jit.cache_dir() if _jit.CACHING else 'nowhere: the cache cannot be written'
    return (f'compiling the numba core (not cached yet for this version of its sources; '
            f'cache: {where}): about {low} to {high} s before the first step, once '
            '(scripts/bootstrap.sh builds the cache ahead: python -m crane_sim.warm)')


def _entry_points(folder: Path) -> list[tuple[str, float]]:
    """Run every compiled entry point a first run uses; (what, wall s) each."""
    import numpy as np

    from crane_sim import cli
    from crane_sim.model.scenario import load_scenario
    from crane_sim.model.system import CraneSimulator

    paper = str(config_file('paper_cycle.yaml'))
    four = str(config_file('trajectories/four_joints.yaml'))
    runs = {
        'crane-sim simulate (adaptive)': ['simulate', paper, '--duration', '0.2'],
        'crane-sim simulate --method fixed_step': ['simulate', paper, '--duration', '0.2',
                                                   '--method', 'fixed_step'],
        'crane-sim simulate --commander trajectory': [
            'simulate', paper, '--duration', '0.2', '--commander', 'trajectory',
            '--trajectory', four],
    }
    done = []
    for i, (what, argv) in enumerate(runs.items()):
        start = time.perf_counter()
        code = cli.main([*argv, '--output', str(folder / f'run{i}')])
        if code != 0:
            msg = f'crane_sim.warm: {what} failed with status {code}'
            raise SystemExit(msg)
        done.append((what, time.perf_counter() - start))
    start = time.perf_counter()
    sim = CraneSimulator(load_scenario([paper]).dynamics)
    sim.step(np.zeros(4))
    sim.outputs()
    done.append(('crane_dynamics (CraneSimulator.step, outputs)', time.perf_counter() - start))
    return done


def main(argv: list[str] | None = None) -> int:
    """Build the cache; prints what it ran and how long each took. Returns 0 (2 for an
    argument: it takes none but -h)."""
    import argparse
    parser = argparse.ArgumentParser(
        prog='python -m crane_sim.warm', description=(__doc__ or '').split('\n\n')[1],
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.parse_args(argv)   # no arguments: -h, or a clear error (exit status 2)
    if is_warm():
        print(f'crane_sim.warm: the compiled core is cached already ({marker()})')
        return 0
    if not _jit.CACHING:
        print(f'crane_sim.warm: the cache {_jit.cache_dir()} cannot be written: the kernels '
              'compile at every start', file=sys.stderr)
        return 0
    low, high = FIRST_COMPILE_S
    print(f'crane_sim.warm: compiling the numba core into {_jit.cache_dir()} (about {low} to '
          f'{high} s, once per version of its sources)', flush=True)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix='crane_sim_warm_') as folder:
        import contextlib
        import io
        with contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):   # their progress lines
            done = _entry_points(Path(folder))
    total = time.perf_counter() - start
    marker().write_text(json.dumps({'seconds': round(total, 2),
                                    'entry_points': dict(done)}, indent=1) + '\n')
    for what, seconds in done:
        print(f'  {what}: {seconds:.1f} s')
    print(f'crane_sim.warm: done in {total:.1f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
