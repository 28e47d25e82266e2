"""crane-sim: offline runs, the paper's experiment, the ROS graph, and bag tools.

    crane-sim simulate PARAMS.yaml [PARAMS.yaml ...] --output DIR [--csv] [--plot] [--shaper S]
        [--commander profiles|trajectory --trajectory FILE.yaml]
    crane-sim paper --output DIR
    crane-sim run PARAMS.yaml --output DIR [--shaper S] [--commander C --trajectory FILE.yaml]
    crane-sim trajectory send FILE.yaml [--namespace NS] [--timeout S]
    crane-sim bag info BAG | bag export BAG --csv OUT.csv | bag recover BAG | bag repair BAG
    crane-sim plot BAG --output DIR [--params FILES] [-p NAME:=VALUE]
    crane-sim metrics BAG_OR_RUN [--json FILE] [--threshold-deg 1] [--window START:END ...]
        [--at-rest FRACTION] [--params FILES] [-p NAME:=VALUE]
    crane-sim score BAG_OR_RUN [--json FILE] [--params PARAMS.yaml ...]
    crane-sim urdf PARAMS.yaml [...] [-p NAME:=VALUE]
    crane-sim animate BAG --output FILE.mp4|FILE.gif [--speed X] [--fps N]
    crane-sim sweep STUDY.yaml --output DIR [--scheduler ADDRESS] [--workers N] [--batch RUNS]
    crane-sim simulate PARAMS.yaml --commands RATES.csv [--hold] --output DIR
    crane-sim fmu PARAMS.yaml [...] --output crane.fmu [-p NAME:=VALUE]
    crane-sim cosim config/cosim/OspSystemStructure.xml --output DIR

A run that failed (a model failure: NaN, a rigid rope that would push...) leaves a bag and CSV
ending at its last good step, the failure's time and reason in the bag's metadata; simulate,
and bag export and plot of such a bag, say so on stderr and exit with status 1.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import yaml

from crane_sim.configuration import config_dir
from crane_sim.errors import CraneSimError, ParameterError, ParamsFileWarning, TippingError


def _overrides(items: list[str]) -> dict[str, Any]:
    """`-p name:=value` pairs to a mapping, values typed as ROS 2 types them."""
    from crane_sim.params_file import parse_value
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition(':=')
        if not sep or not name:
            raise ParameterError(f'-p {item!r}: expected name:=value')
        out[name] = parse_value(value, name)
    return out


MAX_DURATION_S = 1e6
"""Longest --duration (s); the number of output steps is checked against memory as well."""


def _duration(text: str | None) -> float | None:
    """--duration: a finite time in (0, MAX_DURATION_S] s (None: not given).

    Raises:
        ParameterError: naming the option, the value, the unit and what is allowed.
    """
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0.0 < value <= MAX_DURATION_S):
        raise ParameterError(
            f'--duration = {text!r} s: allowed: a number of seconds in (0, {MAX_DURATION_S:g}]')
    return value


def _real_time_factor(text: str | None) -> float | None:
    """--real-time-factor: checked as the crane_dynamics parameter real_time_factor.

    Raises:
        ParameterError: naming the option, the value and what is allowed.
    """
    if text is None:
        return None
    from crane_sim.model.schema import DYNAMICS
    from crane_sim.params_file import parse_value
    spec = next(s for s in DYNAMICS if s.name == 'real_time_factor')
    value = parse_value(text, '--real-time-factor')
    try:
        return float(spec.check(float(value) if isinstance(value, int) else value))
    except ParameterError as err:
        raise ParameterError(f'--real-time-factor = {text!r}: allowed: {spec.allowed()}') \
            from err


def _output_dir(path: Path) -> Path:
    """An --output folder that can be written (created with its parents), checked first."""
    from crane_sim.output_path import check_output
    return check_output(path, '--output', folder=True)


def _output_file(path: Path, option: str) -> Path:
    """An output file that can be written (its folder created), checked first."""
    from crane_sim.output_path import check_output
    return check_output(path, option, folder=False)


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
    from crane_sim.model.scenario import load_scenario
    from crane_sim.report.score import REFERENCE_KEY, reference_yaml
    from crane_sim.runs.offline import write_trajectory_bag
    from crane_sim.runs.trajectory import parameters_custom_data, write_csv

    output = _output_dir(args.output)
    scenario = load_scenario(args.params, overrides=_overrides(args.param),
                             control_overrides=_shaper(args))
    stopped = None
    tipped = None
    try:
        run, stopped = _simulate_run(scenario, args)
    except TippingError as err:
        run, tipped = err.trajectory, err
    output.mkdir(parents=True, exist_ok=True)
    bag = output / 'bag'
    if bag.exists():
        shutil.rmtree(bag)
    custom = {**parameters_custom_data(scenario.parameters),
              REFERENCE_KEY: reference_yaml(args.params, _shaper(args))}
    if run.limiter is not None:
        custom[LIMITER_KEY] = yaml.safe_dump(run.limiter.summary())
    write_trajectory_bag(bag, scenario.dynamics, run, options=scenario.options,
                         custom_data=custom,
                         tipped=None if tipped is None else str(tipped))
    if stopped is not None:
        print(f"bag: {bag} ({len(run.t_ns)} steps, up to the controller's failure)")
        print(f'crane-sim: the run stopped: {stopped}', file=sys.stderr)
        return 1
    good = _good_steps(run)
    upto = ', up to the tipping step' if tipped is not None else ''
    print(f'bag: {bag} ({len(good.t_ns)} steps{upto}, {run.stats["wall_s"]:.3f} s integration)')
    if run.limiter is not None:
        print(run.limiter.describe())
    if args.csv:
        print(f'csv: {write_csv(good, output / "trajectory.csv")}')
    if args.plot and len(good.t_ns) > 1:
        _plot(good, scenario.dynamics.load.size_m, output / 'figures', 'simulate')
    if tipped is not None:
        print(f'crane-sim: error: {tipped}', file=sys.stderr)
        return 1
    if run.status != 0:
        print(f'crane-sim: the run stopped early: {run.message}', file=sys.stderr)
        return 1
    return 0


LIMITER_KEY = 'crane_sim.load_moment_limiter'
"""A bag's custom_data key holding what the load moment limiter did (drives.LimiterLog's
summary, YAML), where it was on."""


def _simulate_run(scenario: Any, args: argparse.Namespace) -> tuple[Any, Any]:
    """simulate's run: (trajectory, the controller's error that stopped it or None).

    Raises:
        TippingError: the crane tipped (its trajectory: the rows up to the tipping step).
    """
    import numpy as np

    from crane_sim.commanders import Request, commanded
    from crane_sim.model.schema import max_accels
    from crane_sim.model.system import simulate
    if args.commands is not None:
        if args.commander != 'profiles' or args.trajectory is not None:
            raise ParameterError(f'--commands and --commander {args.commander}: one of them '
                                 'commands the crane; allowed: either')
        return _commanded(scenario, args), None
    command = commanded(args.commander, Request(
        tuple(args.params), args.shaper, args.trajectory, _duration(args.duration),
        tuple(_overrides(args.controller_param).items())), scenario)
    if command.controller is None:
        accels = np.array([value for _, value in max_accels(scenario.parameters)])
        return simulate(scenario.dynamics, scenario.cycle, duration_s=command.duration_s,
                        method=args.method, progress=_progress('simulate'),
                        segments=command.segments, max_accel=accels), None
    from crane_sim.control.loop import ControllerRunError, closed_loop, controller_settings
    settings = controller_settings(args.params, _overrides(args.controller_param))
    try:
        return closed_loop(scenario, settings, name=command.controller,
                           duration_s=command.duration_s,
                           progress=_progress('simulate')), None
    except ControllerRunError as err:
        return err.trajectory, err


def _commanded(scenario: Any, args: argparse.Namespace) -> Any:
    """simulate --commands: the crane driven by a rate table instead of the duty cycle, within
    the drives' max_accel.*."""
    import numpy as np

    from crane_sim.model.commanded import check_rates, read_commands, simulate_commands
    from crane_sim.model.schema import max_accels, max_rates
    t_ns, rates = read_commands(args.commands)
    check_rates(rates, max_rates(scenario.parameters), f'--commands = {str(args.commands)!r}')
    return simulate_commands(scenario.dynamics, t_ns, rates, hold=args.hold,
                             duration_s=_duration(args.duration), max_accel=np.array(
                                 [value for _, value in max_accels(scenario.parameters)]))


def cmd_fmu(args: argparse.Namespace) -> int:
    """The crane FMU of params files (docs/fmu.md)."""
    output = _output_file(args.output, '--output')
    from crane_sim.fmu.build import build_crane_fmu
    print(f'fmu: {build_crane_fmu(args.params, output, overrides=_overrides(args.param))}')
    return 0


def cmd_cosim(args: argparse.Namespace) -> int:
    """An OSP system structure run with libcosimpy: CSV and figures (docs/fmu.md)."""
    output = _output_dir(args.output)
    from crane_sim.fmu.cosim import run_cosim
    result = run_cosim(args.structure, output, params=args.params,
                       duration_s=_duration(args.duration))
    for path in result.files:
        print(f'{path.suffix[1:]}: {path}')
    return 0


def _good_steps(run: Any) -> Any:
    """A run without the step at which it failed (the whole run when it did not fail)."""
    if run.status == 0:
        return run
    from crane_sim.model.system import Trajectory
    return Trajectory(run.t_ns[:-1], run.table[:-1], run.status, run.message, run.stats)


def _failed_run(bag: Path) -> int:
    """Say on stderr that a bag holds a failed run (custom_data crane_sim.failure); 1 if so."""
    from crane_sim.bag.reader import BagReader
    from crane_sim.runs.offline import FAILURE_KEY
    with BagReader(bag) as reader:
        text = reader.metadata.custom_data.get(FAILURE_KEY)
    if text is None:
        return 0
    try:
        failure = yaml.safe_load(text)
        said = f'failed at t = {float(failure["time_s"]):.6f} s: {failure["reason"]}'
    except (yaml.YAMLError, TypeError, KeyError, ValueError):
        said = f'failed ({" ".join(text.split())})'
    print(f'crane-sim: {bag} holds a failed run: {said}', file=sys.stderr)
    return 1


def _plot(run: Any, size: tuple[float, float, float], folder: Path, title: str) -> None:
    from crane_sim.report.figures import run_figures
    for path in run_figures({title: (run, size)}, folder, 'run', title):
        print(f'figure: {path}')


def cmd_paper(args: argparse.Namespace) -> int:
    """The paper's experiment: three loads, one_way and full: bags, figures, report."""
    from crane_sim.report.paper import run_paper
    config = config_dir()
    params = args.params or [config / 'paper_cycle.yaml']
    report = run_paper(_output_dir(args.output), params_files=params, config=config)
    print(f'report: {report}')
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """The duty cycle through the ROS graph: dynamics, control_profiles and the recorder.

    A run that fails (the model, a node, the recorder, the timeout, a bag missing messages)
    is one line and exit code 1; bad parameters are exit code 2 (main).
    """
    from crane_sim.launcher import LaunchError, run_graph
    try:
        run_graph(args.params, _output_dir(args.output),
                  real_time_factor=_real_time_factor(args.real_time_factor),
                  record=not args.no_record, plot=not args.no_record,
                  control_overrides=_shaper(args), commander=args.commander,
                  controller_overrides=_overrides(args.controller_param),
                  trajectory=args.trajectory, composed=args.composed)
    except LaunchError as err:
        print(f'crane-sim: error: {err}', file=sys.stderr)
        return 1
    return 0


def _shaper(args: argparse.Namespace) -> dict[str, Any]:
    """--shaper as a control_profiles override ({} without it)."""
    return {} if args.shaper is None else {'shaper': args.shaper}


def _add_param(sub: argparse.ArgumentParser) -> None:
    sub.add_argument('-p', dest='param', action='append', default=[], metavar='NAME:=VALUE',
                     help="override a crane_dynamics parameter (of --params, or the bag's)")


def _add_shaper(sub: argparse.ArgumentParser) -> None:
    from crane_sim.commanders import COMMANDER_HELP
    from crane_sim.model.schema import SHAPERS
    sub.add_argument('--shaper', choices=SHAPERS,
                     help="input shaper (default: the commander's parameter shaper)")
    sub.add_argument('--commander', metavar='NAME', default='profiles', help=COMMANDER_HELP)
    sub.add_argument('--trajectory', type=Path, metavar='FILE.yaml',
                     help='the JointTrajectory the trajectory commander follows '
                          '(config/trajectories/)')


def cmd_trajectory(args: argparse.Namespace) -> int:
    """crane-sim trajectory send: a FollowJointTrajectory goal from a YAML file."""
    from crane_sim.trajectory_client import main as send_main
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return send_main(args.file, args.namespace or '', args.timeout)


def cmd_score(args: argparse.Namespace) -> int:
    """A controller's scores per motion of the reference motion and per gust
    (crane_sim.report.score)."""
    from crane_sim.report import metrics, score
    if args.json:
        _output_file(args.json, '--json')
    reports = []
    for bag in metrics.find_bags(args.bag):
        run, params, reference, given = score.run_from_bag(bag, args.params)
        reports.append((str(bag), score.score_run(run, params, reference, given)))
        print(score.format_scores(*reports[-1]))
    if args.json:
        print(f'json: {score.write_scores_json(reports, args.json)}')
    return 0


def cmd_bag(args: argparse.Namespace) -> int:
    """Bag tools: info, export, recover, repair."""
    if args.bag_command == 'info':
        from crane_sim.bag.info import bag_info, format_bag_info
        info = bag_info(args.bag)
        print(format_bag_info(info))
        if info.problems:
            print(f'crane-sim: error: {info.path}: metadata.yaml disagrees with the .mcap '
                  f'files in {len(info.problems)} place(s) (listed above)', file=sys.stderr)
            return 1
        return _info_parameters(args.bag)
    elif args.bag_command == 'recover':
        from crane_sim.bag.recover import recover_bag
        report = recover_bag(args.bag, args.output)
        if report.already_complete:
            print(f'{report.path}: complete already; {report.message_count} messages; '
                  'nothing written')
        else:
            print(f'{report.path}: recovered {report.message_count} messages from '
                  f'{report.source} (unchanged); rebuilt '
                  f'{", ".join(report.rebuilt_files) or "metadata.yaml"}; dropped '
                  f'{report.dropped_bytes} damaged bytes, {report.dropped_messages} messages '
                  'known lost')
            for line in report.dropped:
                print(f'  dropped {line}')
    elif args.bag_command == 'repair':
        from crane_sim.bag.repair import repair_bag
        done = repair_bag(args.bag)
        print(f'{done.path}: rewrote the rosbag2 record of '
              f'{", ".join(done.rewritten) or "no file"}; '
              f'{len(done.unchanged)} file(s) were right already; no message was changed')
    else:
        from crane_sim.runs.trajectory import trajectory_from_bag, write_csv
        csv = _output_file(args.csv, '--csv')
        run, _ = trajectory_from_bag(args.bag, _bag_params(args.bag, args.params, args.param))
        csv.parent.mkdir(parents=True, exist_ok=True)
        print(f'csv: {write_csv(run, csv)} ({len(run.t_ns)} steps)')
        return _failed_run(args.bag)
    return 0


def _info_parameters(bag: Path) -> int:
    """bag info's line on the stored crane_dynamics parameters (none for a bag without them);
    1, and one line on stderr, when they disagree with their digest."""
    from crane_sim.bag.reader import BagReader
    from crane_sim.errors import BagError
    from crane_sim.runs.trajectory import PARAMETERS_KEY, PARAMETERS_SHA256_KEY, stored_parameters
    with BagReader(bag) as reader:
        custom = reader.metadata.custom_data
    if PARAMETERS_KEY not in custom and PARAMETERS_SHA256_KEY not in custom:
        return 0
    try:
        stored_parameters(custom, bag)
    except BagError as err:
        print('Parameters:        DISAGREE with their digest (edited after the run)')
        print(f'crane-sim: error: {err}', file=sys.stderr)
        return 1
    digest = custom.get(PARAMETERS_SHA256_KEY)
    print(f'Parameters:        {PARAMETERS_KEY}, ' + (
        f'sha256 {digest.strip()[:12]}... matches' if digest else
        'no digest (a bag written before crane_sim stored one)'))
    return 0


def _bag_params(bag: Path, paths: list[Path] | None, overrides: list[str]) -> Any:
    """The crane_dynamics parameters of a bag's run: those of --params files, else those stored
    in the bag, with -p overrides last; None (the bag's own) without either."""
    if not paths and not overrides:
        return None
    from crane_sim.bag.reader import BagReader
    from crane_sim.model.params import DynamicsParams
    from crane_sim.model.schema import DYNAMICS_NODE
    from crane_sim.params_file import node_parameters, read_params_files
    from crane_sim.runs.trajectory import PARAMETERS_KEY, stored_parameters
    if paths:
        given = node_parameters(read_params_files(paths), DYNAMICS_NODE)
    else:
        with BagReader(bag) as reader:
            text = stored_parameters(reader.metadata.custom_data, bag)
        if text is None:
            raise ParameterError(f'-p without --params: {bag} stores no {PARAMETERS_KEY} to '
                                 'override; give the params files the run used (--params)')
        sections = {k: v['ros__parameters'] for k, v in yaml.safe_load(text).items()}
        given = node_parameters(sections, DYNAMICS_NODE)
    return DynamicsParams.from_parameters(given | _overrides(overrides))


def cmd_plot(args: argparse.Namespace) -> int:
    """The report's figures of a recorded (or offline) bag."""
    from crane_sim.runs.trajectory import trajectory_from_bag
    folder = _output_dir(args.output)
    run, params = trajectory_from_bag(args.bag, _bag_params(args.bag, args.params, args.param))
    _plot(run, params.load.size_m, folder, Path(args.bag).name)
    return _failed_run(args.bag)


def _window(text: str) -> tuple[float, float]:
    """--window START:END (s) as two floats.

    Raises:
        ParameterError: naming the option and the value.
    """
    start, sep, end = text.partition(':')
    try:
        return float(start), float(end)
    except ValueError:
        raise ParameterError(f'--window {text!r}: allowed: START:END in s, e.g. 10:30'
                             + ('' if sep else ' (the colon is missing)')) from None


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (and a pointer to -h), exit status 2."""

    def error(self, message: str) -> NoReturn:
        hint = ('; a value that starts with - goes as --option=VALUE'
                if 'expected one argument' in message else '')
        self.exit(2, f'{self.prog}: error: {message} (see {self.prog} -h{hint})\n')


def cmd_metrics(args: argparse.Namespace) -> int:
    """Sway metrics of each motion and of the time after the cycle (crane_sim.report.metrics)."""
    from crane_sim.report import metrics
    if args.json:
        _output_file(args.json, '--json')
    reports = []
    windows = [_window(text) for text in args.window]
    for bag in metrics.find_bags(args.bag):
        signals = metrics.signals_from_bag(bag, _bag_params(bag, args.params, args.param))
        reports.append(metrics.sway_metrics(signals, threshold_deg=args.threshold_deg,
                                            source=str(bag), windows=windows,
                                            rest_fraction=args.at_rest))
        print(metrics.format_report(reports[-1]))
    if args.json:
        print(f'json: {metrics.write_json(reports, args.json)}')
    return 0


def cmd_urdf(args: argparse.Namespace) -> int:
    """Print the crane's URDF (what crane_dynamics publishes on robot_description)."""
    from crane_sim.description.urdf import crane_urdf
    from crane_sim.model.scenario import load_scenario
    scenario = load_scenario(args.params, overrides=_overrides(args.param))
    print(crane_urdf(scenario.dynamics, scenario.options.frame_prefix), end='')
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    """A video of a bag: the crane from its URDF, the rope, the load and the hook's trail."""
    from crane_sim.report.animate import animate_bag
    result = animate_bag(args.bag, args.output, speed=args.speed, fps=args.fps,
                         namespace=args.namespace)
    print(f'animation: {result.path} ({result.frames} frames, {result.duration_s:.1f} s, '
          f'{result.wall_s:.1f} s to draw)')
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """A parameter study on Dask (crane_sim.study): every combination checked, then run."""
    from crane_sim.study.spec import load_study
    from crane_sim.study.sweep import Batching, run_study, summary
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f'--workers {args.workers}: allowed: an integer >= 1')
    if args.batch is not None and args.batch < 1:
        raise ParameterError(f'--batch {args.batch}: allowed: an integer >= 1 (runs per task)')
    output = _output_dir(args.output)
    study = load_study(args.study)
    print(f'study {study.name}: {len(study.runs)} runs', file=sys.stderr, flush=True)
    result = run_study(study, output, scheduler=args.scheduler, workers=args.workers,
                       progress=not args.no_progress, batching=Batching(runs=args.batch))
    print(summary(study, result))
    return 130 if result.interrupted else 0


def parser() -> argparse.ArgumentParser:
    """The command line."""
    top = _Parser(prog='crane-sim', description=__doc__.split('\n')[0])
    sub = top.add_subparsers(dest='command', required=True)

    sim = sub.add_parser('simulate', help='run one scenario offline into a bag')
    sim.add_argument('params', nargs='+', type=Path, help='ROS 2 params files, in order')
    sim.add_argument('--output', '-o', type=Path, required=True, help='output folder')
    sim.add_argument('--csv', action='store_true', help='also write trajectory.csv')
    sim.add_argument('--plot', action='store_true', help='also write the figures')
    sim.add_argument('--method', choices=('adaptive', 'fixed_step'),
                     help='integrator (default: integrator.method)')
    sim.add_argument('--duration',
                     help='simulated time, s (default: the cycle)')
    sim.add_argument('-p', dest='param', action='append', default=[], metavar='NAME:=VALUE',
                     help='override a crane_dynamics parameter')
    sim.add_argument('--commands', type=Path, metavar='RATES.csv',
                     help='drive the crane by a rate table (t_s and a rate per actuator) '
                     'instead of the duty cycle; fixed-step RK4')
    sim.add_argument('--hold', action='store_true',
                     help='with --commands: hold each row until the next (as an FMU holds its '
                     'inputs), instead of ramping to it')
    _add_shaper(sim)
    sim.add_argument('-c', dest='controller_param', action='append', default=[],
                     metavar='NAME:=VALUE', help='override an antisway_controller parameter')
    sim.set_defaults(func=cmd_simulate)

    paper = sub.add_parser('paper', help="the paper's experiment: bags, figures, report")
    paper.add_argument('--output', '-o', type=Path, required=True)
    paper.add_argument('--params', nargs='+', type=Path,
                       help='params files (default: the shipped config/paper_cycle.yaml)')
    paper.set_defaults(func=cmd_paper)

    run = sub.add_parser('run', help='run the duty cycle through the ROS graph and record it')
    run.add_argument('params', nargs='+', type=Path)
    run.add_argument('--output', '-o', type=Path, required=True)
    run.add_argument('--real-time-factor',
                     help='pace the simulation (default: as fast as the recorder keeps up)')
    run.add_argument('--no-record', action='store_true', help='run without the recorder')
    run.add_argument('--composed', action='store_true',
                     help='crane, commander and recorder in one process with one executor '
                          '(the fastest run; docs/ros.md)')
    _add_shaper(run)
    run.add_argument('-c', dest='controller_param', action='append', default=[],
                     metavar='NAME:=VALUE', help='override an antisway_controller parameter')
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
    _add_param(export)
    recover = bag_sub.add_parser(
        'recover', help='a complete bag of every readable message of a damaged or unfinished '
        'bag, written beside it (the original is not changed)')
    recover.add_argument('bag', type=Path)
    recover.add_argument('--output', '-o', type=Path,
                         help='the recovered bag folder (default: BAG_recovered); must not exist')
    repair = bag_sub.add_parser(
        'repair', help="give a bag's .mcap files the rosbag2 record rosbag2 reads (in place; "
        'for bags written before crane_sim fixed it)')
    repair.add_argument('bag', type=Path)
    bag.set_defaults(func=cmd_bag)

    plot = sub.add_parser('plot', help='the figures of a bag')
    plot.add_argument('bag', type=Path)
    plot.add_argument('--output', '-o', type=Path, required=True)
    plot.add_argument('--params', nargs='+', type=Path,
                      help='params files of the run (default: those stored in the bag)')
    _add_param(plot)
    plot.set_defaults(func=cmd_plot)

    traj = sub.add_parser('trajectory', help='send a joint trajectory to the trajectory '
                          'controller (FollowJointTrajectory)')
    traj_sub = traj.add_subparsers(dest='action', required=True)
    send = traj_sub.add_parser('send', help='send FILE.yaml as a goal, show progress, print '
                               'the result code and the final joint errors')
    send.add_argument('file', type=Path, metavar='FILE.yaml',
                      help='a JointTrajectory in YAML (config/trajectories/)')
    send.add_argument('--namespace', help="the crane's namespace (default: the root)")
    send.add_argument('--timeout', type=float, metavar='S',
                      help='wall seconds to wait for the result (default: 60 plus ten times '
                           'the trajectory)')
    send.set_defaults(func=cmd_trajectory)

    met = sub.add_parser('metrics', help='sway metrics of each motion of a bag or run')
    met.add_argument('bag', type=Path, metavar='BAG_OR_RUN',
                     help='a bag, a run output folder (holding bag/), or a folder of bags')
    met.add_argument('--json', type=Path, help='also write the metrics as JSON')
    met.add_argument('--threshold-deg', type=float, default=1.0,
                     help='settle threshold on the rope angle, deg (default 1)')
    met.add_argument('--params', nargs='+', type=Path,
                     help='params files of the run (default: those stored in the bag)')
    _add_param(met)
    met.add_argument('--window', action='append', default=[], metavar='START:END',
                     help='measure this window (s) whole, in place of the motions; repeatable')
    met.add_argument('--at-rest', type=float, default=0.0, metavar='FRACTION',
                     help='an actuator is at rest below this fraction of its largest |rate| '
                     '(default 0: only a zero rate)')
    met.set_defaults(func=cmd_metrics)
    sco = sub.add_parser('score', help="a controller's scores per motion and per gust")
    sco.add_argument('bag', type=Path, metavar='BAG_OR_RUN',
                     help='a bag, a run output folder (holding bag/), or a folder of bags')
    sco.add_argument('--json', type=Path, help='also write the scores as JSON')
    sco.add_argument('--params', nargs='+', type=Path,
                     help='params files of the run (default: those stored in the bag)')
    sco.set_defaults(func=cmd_score)
    urdf = sub.add_parser('urdf', help='print the URDF of the crane of params files')
    urdf.add_argument('params', nargs='+', type=Path, help='ROS 2 params files, in order')
    urdf.add_argument('-p', dest='param', action='append', default=[], metavar='NAME:=VALUE',
                      help='override a crane_dynamics parameter')
    urdf.set_defaults(func=cmd_urdf)

    animate = sub.add_parser('animate', help='a video of a bag (MP4 or GIF)')
    animate.add_argument('bag', type=Path)
    animate.add_argument('--output', '-o', type=Path, required=True,
                         help='FILE.mp4 (ffmpeg) or FILE.gif')
    animate.add_argument('--speed', type=float, default=1.0,
                         help='simulated seconds per video second (default 1)')
    animate.add_argument('--fps', type=int, default=10, help='frames per second (default 10)')
    animate.add_argument('--namespace', help="the crane's namespace (default: the first)")
    animate.set_defaults(func=cmd_animate)

    sweep = sub.add_parser('sweep', help='a parameter study on Dask (docs/studies.md)')
    sweep.add_argument('study', type=Path, help='the study file')
    sweep.add_argument('--output', '-o', type=Path, required=True,
                       help='results folder (the same one resumes a study)')
    sweep.add_argument('--scheduler', metavar='ADDRESS',
                       help='a Dask scheduler, tcp://host:port (default: a local cluster)')
    sweep.add_argument('--workers', type=int, help='local cluster size (default: the cores)')
    sweep.add_argument('--batch', type=int, metavar='RUNS',
                       help='runs per Dask task (default: sized to take about 0.5 s)')
    sweep.add_argument('--no-progress', action='store_true', help='no progress bar')
    sweep.set_defaults(func=cmd_sweep)

    fmu = sub.add_parser('fmu', help='the crane as an FMI 2.0 co-simulation FMU (docs/fmu.md)')
    fmu.add_argument('params', nargs='+', type=Path, help='ROS 2 params files, in order')
    fmu.add_argument('--output', '-o', type=Path, required=True, help='the .fmu file')
    fmu.add_argument('-p', dest='param', action='append', default=[], metavar='NAME:=VALUE',
                     help='override a crane_dynamics parameter')
    fmu.set_defaults(func=cmd_fmu)

    cosim = sub.add_parser('cosim', help='run an OSP system structure with libcosimpy')
    cosim.add_argument('structure', type=Path, help='OspSystemStructure.xml')
    cosim.add_argument('--output', '-o', type=Path, required=True, help='results folder')
    cosim.add_argument('--params', nargs='+', type=Path,
                       help="the crane FMU's params files (default: the shipped "
                       'config/paper_cycle.yaml)')
    cosim.add_argument('--duration', help='simulated time, s (default: the commander cycle)')
    cosim.set_defaults(func=cmd_cosim)
    return top


def _warning_line(message: Warning | str, category: type[Warning], *_: Any) -> None:
    """A warning as one line on stderr (a params file's: crane_sim.params_file)."""
    print(f'crane-sim: warning: {message}', file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the crane-sim console script (argv None: sys.argv).

    Returns:
        0; 1 for a run that failed (a model failure), a bag of a failed run, or a write the
        file system refused; 2 for bad input or an output that cannot be written (one line on
        stderr); 130 after Ctrl-C.
    """
    args = parser().parse_args(argv)
    if argv is None:
        # Ctrl-C stops every run, also when the shell that started it ignores SIGINT (a job
        # started with & from a script): Python then installs no handler of its own.
        signal.signal(signal.SIGINT, signal.default_int_handler)
    # DDS stays on loopback unless the user says otherwise (SUBNET reaches other machines).
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('default', ParamsFileWarning)
            warnings.showwarning = _warning_line
            return int(args.func(args))
    except CraneSimError as err:
        print(f'crane-sim: error: {err}', file=sys.stderr)
        return 2
    except OSError as err:
        # The output was checked first; this is a write the file system refused later (a
        # full disk, an I/O error): one line, as for a failed run.
        where = f'{err.filename}: ' if err.filename else ''
        print(f'crane-sim: error: {where}cannot write: {err.strerror or err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('crane-sim: interrupted', file=sys.stderr, flush=True)
        if argv is None:
            # The program itself (not a caller in Python): every file is closed by now; skip
            # the interpreter's teardown (numba's compiled code: 0.3 to 1 s) so that Ctrl-C
            # ends the program within a second.
            sys.stdout.flush()
            os._exit(130)
        return 130


if __name__ == '__main__':
    sys.exit(main())
