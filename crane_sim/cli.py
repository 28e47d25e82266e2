"""crane-sim: offline runs, the paper's experiment, the ROS graph, and bag tools.

    crane-sim simulate PARAMS.yaml [PARAMS.yaml ...] --output DIR [--csv] [--plot]
    crane-sim paper --output DIR
    crane-sim run PARAMS.yaml --output DIR
    crane-sim bag info BAG | bag export BAG --csv OUT.csv | bag recover BAG
    crane-sim plot BAG --output DIR
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from crane_sim.configuration import config_dir
from crane_sim.errors import CraneSimError, ParameterError


def _overrides(items: list[str]) -> dict[str, Any]:
    """`-p name:=value` pairs to a mapping, values parsed as YAML (as ros2 does)."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition(':=')
        if not sep or not name:
            raise ParameterError(f'-p {item!r}: expected name:=value')
        out[name] = yaml.safe_load(value)
    return out


def _progress(label: str) -> Callable[[float, float], None]:
    """A progress callback printing to stderr once a run has taken a second."""
    start = time.perf_counter()

    def report(done_s: float, total_s: float) -> None:
        if time.perf_counter() - start < 1.0 and done_s < total_s:
            return
        print(f'{label}: {done_s:6.1f} / {total_s:.1f} s simulated, '
              f'{time.perf_counter() - start:.2f} s wall', file=sys.stderr, flush=True)
    return report


def cmd_simulate(args: argparse.Namespace) -> int:
    """One scenario offline: a bag of the contract's topics, and CSV and figures on request."""
    from crane_sim.bag.offline import write_trajectory_bag
    from crane_sim.bag.trajectory import PARAMETERS_KEY, parameters_yaml, write_csv
    from crane_sim.model.scenario import load_scenario
    from crane_sim.model.system import simulate

    scenario = load_scenario(args.params, overrides=_overrides(args.param))
    run = simulate(scenario.dynamics, scenario.cycle, duration_s=args.duration,
                   method=args.method, progress=_progress('simulate'))
    output: Path = args.output
    output.mkdir(parents=True, exist_ok=True)
    bag = output / 'bag'
    if bag.exists():
        shutil.rmtree(bag)
    write_trajectory_bag(bag, scenario.dynamics, run, custom_data={
        PARAMETERS_KEY: parameters_yaml(scenario.parameters)})
    print(f'bag: {bag} ({len(run.t_ns)} steps, {run.stats["wall_s"]:.3f} s integration)')
    if args.csv:
        print(f'csv: {write_csv(run, output / "trajectory.csv")}')
    if args.plot:
        _plot(run, scenario.dynamics.load.size_m, output / 'figures', 'simulate')
    if run.status != 0:
        print(f'crane-sim: the run stopped early: {run.message}', file=sys.stderr)
        return 1
    return 0


def _plot(run: Any, size: tuple[float, float, float], folder: Path, title: str) -> None:
    from crane_sim.report.figures import run_figures
    for path in run_figures({title: (run, size)}, folder, 'run', title):
        print(f'figure: {path}')


def cmd_paper(args: argparse.Namespace) -> int:
    """The paper's experiment: three loads, one_way and full: bags, figures, report."""
    from crane_sim.report.paper import run_paper
    config = config_dir()
    params = args.params or [config / 'paper_cycle.yaml']
    report = run_paper(args.output, params_files=params, config=config)
    print(f'report: {report}')
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """The duty cycle through the ROS graph: dynamics, control_profiles and the recorder.

    A run that fails (the model, a node, the recorder, the timeout, a bag missing messages)
    is one line and exit code 1; bad parameters are exit code 2 (main).
    """
    from crane_sim.launcher import LaunchError, run_graph
    try:
        run_graph(args.params, args.output, real_time_factor=args.real_time_factor,
                  record=not args.no_record, plot=not args.no_record)
    except LaunchError as err:
        print(f'crane-sim: error: {err}', file=sys.stderr)
        return 1
    return 0


def cmd_bag(args: argparse.Namespace) -> int:
    """Bag tools: info, export, recover."""
    if args.bag_command == 'info':
        from crane_sim.bag.info import bag_info, format_bag_info
        print(format_bag_info(bag_info(args.bag)))
    elif args.bag_command == 'recover':
        from crane_sim.bag.recover import recover_bag
        report = recover_bag(args.bag)
        state = 'complete already' if report.already_complete else (
            f'rebuilt {", ".join(report.rebuilt_files) or "metadata.yaml"}, '
            f'{report.dropped_bytes} damaged bytes dropped')
        print(f'{report.path}: {state}; {report.message_count} messages')
    else:
        from crane_sim.bag.trajectory import trajectory_from_bag, write_csv
        run, _ = trajectory_from_bag(args.bag, _bag_params(args.params))
        print(f'csv: {write_csv(run, args.csv)} ({len(run.t_ns)} steps)')
    return 0


def _bag_params(paths: list[Path] | None) -> Any:
    if not paths:
        return None
    from crane_sim.model.params import (
        DYNAMICS_NODE,
        DynamicsParams,
        node_parameters,
        read_params_files,
    )
    return DynamicsParams.from_parameters(
        node_parameters(read_params_files(paths), DYNAMICS_NODE))


def cmd_plot(args: argparse.Namespace) -> int:
    """The report's figures of a recorded (or offline) bag."""
    from crane_sim.bag.trajectory import trajectory_from_bag
    run, params = trajectory_from_bag(args.bag, _bag_params(args.params))
    _plot(run, params.load.size_m, args.output, Path(args.bag).name)
    return 0


def parser() -> argparse.ArgumentParser:
    """The command line."""
    top = argparse.ArgumentParser(prog='crane-sim', description=__doc__.split('\n')[0])
    sub = top.add_subparsers(dest='command', required=True)

    sim = sub.add_parser('simulate', help='run one scenario offline into a bag')
    sim.add_argument('params', nargs='+', type=Path, help='ROS 2 params files, in order')
    sim.add_argument('--output', '-o', type=Path, required=True, help='output folder')
    sim.add_argument('--csv', action='store_true', help='also write trajectory.csv')
    sim.add_argument('--plot', action='store_true', help='also write the figures')
    sim.add_argument('--method', choices=('adaptive', 'fixed_step'),
                     help='integrator (default: integrator.method)')
    sim.add_argument('--duration', type=float, help='simulated time, s (default: the cycle)')
    sim.add_argument('-p', dest='param', action='append', default=[], metavar='NAME:=VALUE',
                     help='override a crane_dynamics parameter')
    sim.set_defaults(func=cmd_simulate)

    paper = sub.add_parser('paper', help="the paper's experiment: bags, figures, report")
    paper.add_argument('--output', '-o', type=Path, required=True)
    paper.add_argument('--params', nargs='+', type=Path,
                       help='params files (default: the shipped config/paper_cycle.yaml)')
    paper.set_defaults(func=cmd_paper)

    run = sub.add_parser('run', help='run the duty cycle through the ROS graph and record it')
    run.add_argument('params', nargs='+', type=Path)
    run.add_argument('--output', '-o', type=Path, required=True)
    run.add_argument('--real-time-factor', type=float,
                     help='pace the simulation (default: as fast as the recorder keeps up)')
    run.add_argument('--no-record', action='store_true', help='run without the recorder')
    run.set_defaults(func=cmd_run)

    bag = sub.add_parser('bag', help='bag tools')
    bag_sub = bag.add_subparsers(dest='bag_command', required=True)
    info = bag_sub.add_parser('info', help='what ros2 bag info shows')
    info.add_argument('bag', type=Path)
    export = bag_sub.add_parser('export', help='the section 7 quantities as CSV')
    export.add_argument('bag', type=Path)
    export.add_argument('--csv', type=Path, required=True, help='CSV file to write')
    export.add_argument('--params', nargs='+', type=Path,
                        help='params files of the run (default: those stored in the bag)')
    recover = bag_sub.add_parser('recover', help='complete a bag whose recorder was killed')
    recover.add_argument('bag', type=Path)
    bag.set_defaults(func=cmd_bag)

    plot = sub.add_parser('plot', help='the figures of a bag')
    plot.add_argument('bag', type=Path)
    plot.add_argument('--output', '-o', type=Path, required=True)
    plot.add_argument('--params', nargs='+', type=Path)
    plot.set_defaults(func=cmd_plot)
    return top


def main(argv: list[str] | None = None) -> int:
    """Entry point of the crane-sim console script."""
    args = parser().parse_args(argv)
    # DDS stays on loopback unless the user says otherwise (SUBNET reaches other machines).
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        return int(args.func(args))
    except CraneSimError as err:
        print(f'crane-sim: error: {err}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
