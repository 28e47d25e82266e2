"""Bit-for-bit check of a tree's results against another's (a refactoring must not change one bit).

What it runs: the paper's six runs (bodies 1-3, coupling one_way and full) adaptive and fixed-step,
the four config/scenarios adaptive and fixed-step, config/antisway_demo.yaml with each shaper
fixed-step, and the node's stepper (CraneSimulator) over the paper's cycle. What it keeps of each:
the times, every output column (hook position, attitude, tensions...) of simulate, the states of
one call of the integrator (system.integrate) over the same times, and for the stepper its state
and outputs after every step.

    python benchmarks/bit_for_bit.py save FILE.npz             # this tree's results
    python benchmarks/bit_for_bit.py compare FILE.npz          # this tree against FILE.npz
    python benchmarks/bit_for_bit.py against main              # this tree against a git ref

``against`` checks the ref out into a temporary worktree, runs this script's ``save`` there (its
crane_sim first on the path) and compares. Prints the largest absolute difference per
configuration and array; exits 1 when anything differs by a bit. Output columns appended since
the base (a new model's, outputs.OUTPUTS) must be zero in every configuration (its model off),
but for the one-way outputs on by default (ON_BY_DEFAULT). A scenario the base cannot load (of a
newer model's parameters) is run by the new tree only and reported, not compared.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHAPERS = ('none', 'zv', 'zvd', 'ei', 'zvd2')
ON_BY_DEFAULT = frozenset((
    'pad_force_1', 'pad_force_2', 'pad_force_3', 'pad_force_4', 'support_load', 'cop_x', 'cop_y',
    'tipping_margin', 'critical_edge', 'tipping_load', 'utilisation', 'pad_friction_x',
    'pad_friction_y', 'limiter_active'))
"""Appended output columns that are on by default: the stability outputs (stability.outputs,
one-way: they never enter the trajectory; test/model/test_outriggers.py checks every other
column to the bit with them off)."""


def _runs(config: Path) -> dict[str, tuple[list[Path], dict, dict, tuple[str, ...]]]:
    """Name to (params files, dynamics overrides, control overrides, methods)."""
    both = ('adaptive', 'fixed_step')
    runs = {}
    for coupling in ('one_way', 'full'):
        for body in (1, 2, 3):
            runs[f'paper_{coupling}_body{body}'] = (
                [config / 'paper_cycle.yaml', config / 'loads' / f'paper_body_{body}.yaml'],
                {'load.model': 'rigid_body', 'load.coupling': coupling}, {}, both)
    for path in sorted((config / 'scenarios').glob('*.yaml')):
        runs[f'scenario_{path.stem}'] = ([path], {}, {}, both)
    for shaper in SHAPERS:
        runs[f'antisway_{shaper}'] = ([config / 'antisway_demo.yaml'], {}, {'shaper': shaper},
                                      ('fixed_step',))
    return runs


def _method(name: str) -> object:
    """What system.integrate takes for the method called name: its enums.Method member where
    that enum exists (a tree before it took the name itself)."""
    from crane_sim.model import enums
    kind = getattr(enums, 'Method', None)
    return name if kind is None else kind.from_text(name)


def save(path: Path) -> None:
    """Run everything with the crane_sim first on sys.path and store the arrays in path."""
    from crane_sim.model import system
    from crane_sim.model.profiles import actuator_state, cycle_segments, to_ns
    from crane_sim.model.scenario import load_scenario
    arrays: dict[str, np.ndarray] = {}
    config = Path(os.environ.get('BIT_FOR_BIT_CONFIG', ROOT / 'config'))
    arrays['meta/columns'] = np.array(system.kn.OUTPUT_COLUMNS)
    for name, (files, over, control, methods) in _runs(config).items():
        try:
            sc = load_scenario(files, overrides=over, control_overrides=control)
        except ValueError as err:
            # A scenario of parameters this tree does not know (a newer model's): not run.
            print(f'skipped {name}: {err}'[:160], file=sys.stderr, flush=True)
            continue
        for method in methods:
            try:
                run = system.simulate(sc.dynamics, sc.cycle, method=method)
            except Exception as err:
                # A run that stops where the crane tips keeps its rows up to that step.
                run = getattr(err, 'trajectory', None)
                if run is None:
                    raise
            key = f'{name}/{method}'
            arrays[f'{key}/t_ns'] = run.t_ns
            arrays[f'{key}/outputs'] = run.table
            segs = cycle_segments(sc.cycle, sc.dynamics.q0, to_ns(sc.cycle.duration_s))
            p = system.parameter_vector(sc.dynamics)
            y0 = system.initial_state(sc.dynamics)
            _, rows, states, _, _ = system.integrate(sc.dynamics, p, y0, run.t_ns, segs,
                                                     _method(method))
            arrays[f'{key}/states'] = states[:rows]
        print(f'saved {name}', file=sys.stderr, flush=True)
    sc = load_scenario([config / 'paper_cycle.yaml'])
    sim = system.CraneSimulator(sc.dynamics)
    ys, outs = [sim.y.copy()], [sim.outputs()]
    steps = int(round(sc.cycle.duration_s * 1e9)) // sc.dynamics.step_ns
    for k in range(1, steps + 1):
        sim.step(actuator_state(sc.cycle, sc.dynamics.q0, k * sc.dynamics.step_ns / 1e9)[1])
        ys.append(sim.y.copy())
        outs.append(sim.outputs())
    arrays['stepper_paper_cycle/states'] = np.array(ys)
    arrays['stepper_paper_cycle/outputs'] = np.array(outs)
    np.savez_compressed(path, **arrays)
    print(f'{path}: {len(arrays)} arrays', file=sys.stderr)


def compare(base_path: Path, new_path: Path) -> int:
    """Print the largest difference of each configuration; 1 if any bit differs, else 0."""
    base, new = np.load(base_path), np.load(new_path)
    bad = 0
    base_configs = {key.rsplit('/', 1)[0] for key in base.files}
    added = sorted(k for k in set(new.files) - set(base.files)
                   if k.rsplit('/', 1)[0] not in base_configs)
    if added:
        print(f'new configurations, not in base (not compared): '
              f'{sorted({k.rsplit("/", 1)[0] for k in added})}')
    if set(base.files) - set(new.files) or set(new.files) - set(base.files) - set(added):
        print(f'arrays differ: only in base {sorted(set(base.files) - set(new.files))}, only in '
              f'new {sorted(set(new.files) - set(base.files) - set(added))}')
        bad = 1
    names = [str(c) for c in new['meta/columns']] if 'meta/columns' in new.files else []
    configs: dict[str, list[str]] = {}
    for key in sorted(set(base.files) & set(new.files)):
        if not key.startswith('meta/'):
            configs.setdefault(key.rsplit('/', 1)[0], []).append(key)
    appended: set[int] = set()
    print(f'{"configuration":44s} {"rows":>6s} {"max |difference|":>18s}  identical')
    for config, keys in configs.items():
        worst, same, rows = 0.0, True, 0
        for key in keys:
            a, b = base[key], new[key]
            rows = max(rows, len(a))
            if (key.endswith('/outputs') and a.ndim == b.ndim == 2 and len(a) == len(b)
                    and a.shape[1] < b.shape[1]):
                # Columns appended since base (a new model's, outputs.OUTPUTS): the old ones
                # must agree to the bit, the new ones be zero (their model off).
                extra = b[:, a.shape[1]:]
                own = [i for i, n in enumerate(names[a.shape[1]:]) if n not in ON_BY_DEFAULT]
                if np.any(extra[:, own] != 0.0) or np.any(np.signbit(extra[:, own])):
                    print(f'{key}: appended columns {a.shape[1]}.. not zero')
                    same = False
                appended.add(b.shape[1] - a.shape[1])
                b = b[:, :a.shape[1]]
            if a.shape != b.shape:
                print(f'{key}: shape {a.shape} -> {b.shape}')
                same, worst = False, np.inf
                continue
            same &= a.tobytes() == b.tobytes()
            if a.size:
                worst = max(worst, float(np.nanmax(np.abs(a.astype(float) - b.astype(float)))))
        bad |= not same
        print(f'{config:44s} {rows:6d} {worst:18.3g}  {"yes" if same else "NO"}')
    if appended:
        print(f'outputs: {sorted(appended)} column(s) appended since base, all zero but the '
              f'one-way outputs on by default ({", ".join(sorted(ON_BY_DEFAULT))})')
    print('bit for bit: ' + ('NO' if bad else 'yes, every array'))
    return int(bad)


def main() -> int:
    top = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = top.add_subparsers(dest='command', required=True)
    sub.add_parser('save').add_argument('file', type=Path)
    sub.add_parser('compare').add_argument('file', type=Path)
    sub.add_parser('against').add_argument('ref')
    args = top.parse_args()
    if args.command == 'save':
        save(args.file)
        return 0
    with tempfile.TemporaryDirectory(prefix='bit_for_bit_') as tmp:
        new = Path(tmp) / 'new.npz'
        save(new)
        if args.command == 'compare':
            return compare(args.file, new)
        tree, base = Path(tmp) / 'ref', Path(tmp) / 'base.npz'
        subprocess.run(['git', '-C', str(ROOT), 'worktree', 'add', '--detach', str(tree),
                        args.ref], check=True, capture_output=True)
        try:
            env = dict(os.environ, PYTHONPATH=str(tree), BIT_FOR_BIT_CONFIG=str(ROOT / 'config'))
            subprocess.run([sys.executable, __file__, 'save', str(base)], cwd=tree, env=env,
                           check=True)
        finally:
            subprocess.run(['git', '-C', str(ROOT), 'worktree', 'remove', '--force', str(tree)],
                           check=False)
        return compare(base, new)


if __name__ == '__main__':
    sys.exit(main())
