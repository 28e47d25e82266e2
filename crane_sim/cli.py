"""crane-sim: offline runs, the paper's experiment, the ROS graph, and bag tools.

    crane-sim simulate PARAMS.yaml [PARAMS.yaml ...] --output DIR [--csv] [--plot]
    crane-sim paper --output DIR
    crane-sim run PARAMS.yaml --output DIR
    crane-sim bag info BAG | bag export BAG --csv OUT.csv | bag recover BAG
    crane-sim plot BAG --output DIR
    crane-sim metrics BAG_OR_RUN [--json FILE] [--threshold-deg 1]
    crane-sim sweep STUDY.yaml --output DIR [--scheduler ADDRESS] [--workers N]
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

from crane_sim.errors import CraneSimError, ParameterError

PACKAGE = 'crane_sim'


def config_dir() -> Path:
    """The shipped config/ folder: beside the sources, or the installed share/crane_sim."""
    source = Path(__file__).resolve().parents[1] / 'config'
    if source.is_dir():
        return source
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(PACKAGE)) / 'config'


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
    """The duty cycle through the ROS graph: dynamics, control_profiles and the recorder."""
    from crane_sim.launcher import run_graph
    return run_graph(args.params, args.output, real_time_factor=args.real_time_factor,
                     record=not args.no_record, plot=not args.no_record)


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


def cmd_metrics(args: argparse.Namespace) -> int:
    """Sway metrics of each motion and of the time after the cycle (crane_sim.report.metrics)."""
    from crane_sim.report import metrics
    reports = []
    for bag in metrics.find_bags(args.bag):
        signals = metrics.signals_from_bag(bag, _bag_params(args.params))
        reports.append(metrics.sway_metrics(signals, threshold_deg=args.threshold_deg,
                                            source=str(bag)))
        print(metrics.format_report(reports[-1]))
    if args.json:
        print(f'json: {metrics.write_json(reports, args.json)}')
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """A parameter study on Dask (crane_sim.study): every combination checked, then run."""
    from crane_sim.study.spec import load_study
    from crane_sim.study.sweep import run_study, summary
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f'--workers {args.workers}: allowed: an integer >= 1')
    study = load_study(args.study)
    print(f'study {study.name}: {len(study.runs)} runs', file=sys.stderr, flush=True)
    result = run_study(study, args.output, scheduler=args.scheduler, workers=args.workers,
                       progress=not args.no_progress)
    print(summary(study, result))
    return 130 if result.interrupted else 0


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
    export = bag_sub.add_parser('export', help='the outputs of docs/model.md section 7 as CSV')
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

    met = sub.add_parser('metrics', help='sway metrics of each motion of a bag or run')
    met.add_argument('bag', type=Path, metavar='BAG_OR_RUN',
                     help='a bag, a run output folder (holding bag/), or a folder of bags')
    met.add_argument('--json', type=Path, help='also write the metrics as JSON')
    met.add_argument('--threshold-deg', type=float, default=1.0,
                     help='settle threshold on the rope angle, deg (default 1)')
    met.add_argument('--params', nargs='+', type=Path,
                     help='params files of the run (default: those stored in the bag)')
    met.set_defaults(func=cmd_metrics)

    sweep = sub.add_parser('sweep', help='a parameter study on Dask (docs/studies.md)')
    sweep.add_argument('study', type=Path, help='the study file')
    sweep.add_argument('--output', '-o', type=Path, required=True,
                       help='results folder (the same one resumes a study)')
    sweep.add_argument('--scheduler', metavar='ADDRESS',
                       help='a Dask scheduler, tcp://host:port (default: a local cluster)')
    sweep.add_argument('--workers', type=int, help='local cluster size (default: the cores)')
    sweep.add_argument('--no-progress', action='store_true', help='no progress bar')
    sweep.set_defaults(func=cmd_sweep)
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
