"""Bring up the ROS graph of one run (`crane-sim run`), since `ros2 launch` is not everywhere.

Each node runs as its own process, as `ros2 launch` would start it (launch/crane_sim.launch.py
is the launch-file equivalent):

    recorder          python -m crane_sim.nodes.recorder  (config/recorder.yaml, output/bag)
    crane_dynamics    python -m crane_sim.nodes.dynamics  (lockstep, stop_at_s = the cycle)
    control_profiles  python -m crane_sim.nodes.control_profiles  (or another commander of
                      crane_sim.commanders, such as the trajectory controller)

With composed, the three run in one process instead (crane_sim.nodes.composed), the recorder
taking the crane's messages as they are published.

The launcher itself is a small rclpy node in the same ROS domain: it waits for the recorder to
subscribe to the crane's topics before it starts the controller (a lockstep crane does not
move, and publishes its initial state only, once the first command arrives), follows the
crane's diagnostics to the end of the cycle (the crane pauses itself at stop_at_s) or to a
model failure, lets the recorder drain, stops every child (SIGINT, then SIGTERM, then SIGKILL)
and checks that the bag holds every message the crane published during the run.

DDS stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST); ROS_DOMAIN_ID is taken from
the environment.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from crane_sim.configuration import config_file
from crane_sim.contract import (
    CLOCK,
    COMMAND,
    DIAGNOSTICS,
    STATE_TOPICS,
    TF,
    Topic,
    model_topics,
)
from crane_sim.control.measurement import CONTROLLER_NODE
from crane_sim.errors import CraneSimError
from crane_sim.timebase import NS, stamp_ns

RECORD_FALLBACK_REAL_TIME_FACTOR = 2.0
"""Pace of the second attempt of a recorded run whose first, free-running attempt lost
messages (the recorder could not keep up). The recorder takes several thousand messages per
wall second here; the crane publishes 12 per step at 50 Hz, 600 per simulated second, so
factor 2 (1,200 messages/s) leaves it a wide margin even on a loaded 2-core machine."""

STOP_SIGNALS = ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0))
"""How a child is stopped: each signal, then that long (s) for it to exit."""

CRANE_STATUS = 'crane_dynamics'
"""Name of the crane's status in diagnostics (contract.ContractMessages.diagnostics)."""
ERROR = 2
"""diagnostic_msgs/DiagnosticStatus ERROR."""


class LaunchError(CraneSimError):
    """The graph could not be brought up, failed during the run, or lost messages."""


class IncompleteBagError(LaunchError):
    """The bag misses messages the crane published: the recorder did not keep up."""


class TippedRunError(LaunchError):
    """The crane tipped (crane_sim.errors.TippingError in crane_dynamics): the run stopped at
    the tipping step, and the bag, closed, holds every message up to and including it.

    Attributes:
        result: what the run did, up to the tipping step.
    """

    def __init__(self, message: str, result: RunResult) -> None:
        super().__init__(message)
        self.result = result


TIPPED = 'tipped'
"""The state crane_dynamics' diagnostics report once the crane has tipped (its last)."""
TIPPED_EXIT_S = 20.0
"""How long (wall s) a crane that tipped is given to exit by itself (it waits up to 5 s for
its subscribers' acknowledgements first) before it is stopped."""


@dataclass
class _Child:
    name: str
    proc: subprocess.Popen
    log: Path

    def alive(self) -> bool:
        return self.proc.poll() is None

    def last_line(self) -> str:
        """The last line of its log (where a node says why it stopped), at most 300 chars."""
        try:
            lines = self.log.read_text(errors='replace').strip().splitlines()
        except OSError:
            return ''
        return lines[-1][:300] if lines else ''

    def exited(self, during: str) -> str:
        """One line: how it exited, during what, its last words and its log."""
        words = self.last_line()
        return (f'{self.name} exited with {self.proc.returncode} {during}'
                + (f': {words}' if words else '') + f' (log: {self.log})')

    def stop(self) -> int | None:
        return stop_process(self.proc)


def stop_process(proc: subprocess.Popen) -> int | None:
    """Stop a child by STOP_SIGNALS in turn (rclpy may swallow SIGTERM); its exit code."""
    for sig, grace in STOP_SIGNALS:
        if proc.poll() is not None:
            break
        proc.send_signal(sig)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            continue
    return proc.returncode


@dataclass
class RunResult:
    """What a run did: steps, wall time, the crane's final diagnostics, the bag's counts."""

    steps: int = 0
    sim_time_s: float = 0.0
    wall_s: float = 0.0
    real_time_factor: float = 0.0
    final_values: dict[str, str] = field(default_factory=dict)
    bag: Path | None = None
    bag_counts: dict[str, int] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    tipped: str = ''
    """The crane's tipping line (TippingError's message) when the run ended by tipping."""


CRANE_BUILD_S = 180.0
"""How long (wall s) the launcher waits for the crane's first answer to ~/pause: the crane
serves its services once it has built its model, which, the first time after the core
changed, includes numba's compile of it (measured: more than 30 s on the loaded 2-core
machine)."""

PROGRESS_PERIOD_S = 10.0
"""crane-sim run reports its progress every this much simulated time, s."""

DEFAULT_DOMAIN_ID = '61'
"""The ROS domain of a run when ROS_DOMAIN_ID is not set (scripts/env.sh sets the same)."""


def graph_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """The children's environment: base (default os.environ), DDS on loopback and in domain
    DEFAULT_DOMAIN_ID unless base says otherwise, output unbuffered."""
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', DEFAULT_DOMAIN_ID)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def node_command(module: str, params_files: list[Path], *ros_args: str,
                 namespace: str = '') -> list[str]:
    """`python -m crane_sim.nodes.MODULE --ros-args --params-file F ... ROS_ARGS`.

    Under a namespace the node is pushed into it (-r __ns:=NS), and rclpy's time source, which
    listens on the absolute /clock, is remapped to the crane's own clock (-r /clock:=clock).
    """
    argv = [sys.executable, '-m', f'crane_sim.nodes.{module}', '--ros-args']
    for path in params_files:
        argv += ['--params-file', str(path)]
    if namespace:
        argv += ['-r', f'__ns:={namespace}', '-r', '/clock:=clock']
    return argv + list(ros_args)


def composed_command(nodes: list[tuple[str, list[Path], list[str]]],
                     namespace: str = '') -> list[str]:
    """`python -m crane_sim.nodes.composed [--ros-args -r __ns:=NS ... --] MODULE --ros-args
    --params-file F ... ARGS -- ...`: the nodes (module, params files, ROS arguments) in one
    process; under a namespace every node is pushed into it, as node_command does."""
    argv = [sys.executable, '-m', 'crane_sim.nodes.composed']
    if namespace:
        argv += ['--ros-args', '-r', f'__ns:={namespace}', '-r', '/clock:=clock', '--']
    for module, params_files, ros_args in nodes:
        argv += [module, *node_command(module, params_files, *ros_args)[3:], '--']
    return argv


def run_graph(params_files: list[Path], output: Path, *, real_time_factor: float | None = None,
              record: bool = True, namespace: str = '', plot: bool = False,
              recorder_params: Path | None = None, timeout_s: float | None = None,
              log: Callable[[str], None] | None = None,
              control_overrides: dict[str, Any] | None = None,
              commander: str = 'profiles', trajectory: Path | None = None,
              controller_overrides: dict[str, Any] | None = None,
              composed: bool = False) -> RunResult:
    """Run the duty cycle of params_files through the ROS graph, one process per node
    (composed: all in one).

    Args:
        params_files: ROS 2 params files with the /**/crane_dynamics and /**/control_profiles
            sections (later files override earlier ones).
        output: run folder: logs/ (one log per node), bag/ (with record), figures/ (with plot).
        real_time_factor: the crane's pace (1.0: real time); None: as fast as it goes (0),
            and, should the recorder not keep up (the bag misses messages), once more paced at
            RECORD_FALLBACK_REAL_TIME_FACTOR.
        record: also run the recorder into output/bag and check it holds every message the
            crane published.
        namespace: run the crane under this namespace ('' : the root).
        plot: draw the figures of the recorded run into output/figures.
        recorder_params: the recorder's params file (default the shipped config/recorder.yaml).
        timeout_s: wall-clock limit of the run, s (default: 120 s plus ten times the cycle's
            wall duration at the real-time factor, or 10 s per simulated second when free).
        log: where progress lines go (default stderr).
        control_overrides: control_profiles parameters over the params files (--shaper).
        commander: what commands the crane (crane_sim.commanders: profiles, trajectory, or a
            closed-loop controller of crane_sim.control run by the antisway_controller node,
            its reference the duty cycle of control_profiles' parameters).
        trajectory: the trajectory file the trajectory commander follows.
        controller_overrides: antisway_controller parameters over the params files.
        composed: run the crane, the commander and the recorder in one process with one
            executor (crane_sim.nodes.composed), the recorder taking the crane's messages as
            it publishes them.
    Returns:
        What the run did (the cycle ran to its end, and the bag is complete).
    Raises:
        ParameterError: a params file is bad (checked before anything starts).
        TippedRunError: the crane tipped: the run stopped at the tipping step (the message
            is crane_dynamics' tipping line); the bag is closed and complete up to that step,
            its parameters stored and its figures drawn as after a whole cycle.
        LaunchError: the model failed, a node died, the recorder failed, the run timed out,
            or the bag misses messages; the message is one line with the reason.
    """
    say = log or (lambda line: print(f'crane-sim run: {line}', file=sys.stderr, flush=True))
    from crane_sim.commanders import Request, commanded
    from crane_sim.model.scenario import load_scenario
    scenario = load_scenario(params_files, control_overrides=control_overrides)
    files = [Path(p).resolve() for p in params_files]
    command = commanded(commander, Request(tuple(files), (control_overrides or {}).get(
        'shaper'), trajectory, None, tuple((controller_overrides or {}).items())), scenario)
    options = dict(record=record, namespace=namespace, recorder_params=recorder_params,
                   timeout_s=timeout_s, say=say, commander=command, composed=composed)
    try:
        result = _run(scenario, files, Path(output), real_time_factor=real_time_factor or 0.0,
                      **options)
    except IncompleteBagError as err:
        if real_time_factor is not None:
            raise
        say(f'{err}: the recorder did not keep up with the free-running crane; running '
            f'again paced at real-time factor {RECORD_FALLBACK_REAL_TIME_FACTOR:g}')
        result = _run(scenario, files, Path(output),
                      real_time_factor=RECORD_FALLBACK_REAL_TIME_FACTOR, **options)
    if result.bag is not None:
        from crane_sim.report.score import REFERENCE_KEY, reference_yaml
        from crane_sim.runs.trajectory import store_parameters
        store_parameters(result.bag, scenario.parameters, {
            REFERENCE_KEY: reference_yaml(files, control_overrides or {})})
        if plot:
            _plot(result.bag, scenario.dynamics, Path(output) / 'figures', say)
    if result.tipped:
        raise TippedRunError(result.tipped, result)
    return result


def _run(scenario: Any, params_files: list[Path], output: Path, *,
         real_time_factor: float, record: bool, namespace: str,
         recorder_params: Path | None, timeout_s: float | None,
         say: Callable[[str], None], commander: Any, composed: bool) -> RunResult:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import SetBool

    duration = commander.duration_s
    rtf = float(real_time_factor)
    if rtf < 0:
        raise LaunchError(f'real_time_factor = {rtf!r}: allowed: 0 (free) or > 0')
    if timeout_s is None:
        timeout_s = 120.0 + (10.0 * duration / rtf if rtf > 0 else 10.0 * duration)
    output.mkdir(parents=True, exist_ok=True)
    logs = output / 'logs'
    logs.mkdir(exist_ok=True)
    bag = output / 'bag'
    if record and bag.exists():
        shutil.rmtree(bag)
    ns = ('/' + namespace.strip('/')) if namespace.strip('/') else ''
    env = graph_env()
    pace = 'as fast as it goes' if rtf == 0 else f'real-time factor {rtf:g}'
    say(f'{duration:g} s cycle through ROS (domain {env.get("ROS_DOMAIN_ID", "0")}, '
        f'lockstep, {pace}{", recorded" if record else ""}'
        f'{", composed in one process" if composed else ""})')

    context = Context()
    domain = int(env.get('ROS_DOMAIN_ID', '0') or 0)
    rclpy.init(context=context, domain_id=domain, args=[])
    node = rclpy.create_node('crane_sim_launcher', context=context,
                             namespace=ns or '/', start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    diagnostics: list[Any] = []
    sim_now = [0.0]    # the crane's latest simulation time, s
    node.create_subscription(DiagnosticArray, 'diagnostics', diagnostics.append, 100)
    children: list[_Child] = []

    def start(name: str, argv: list[str]) -> _Child:
        path = logs / f'{name}.log'
        handle = path.open('w')
        proc = subprocess.Popen(argv, env=env, stdout=handle, stderr=subprocess.STDOUT)
        handle.close()
        child = _Child(name, proc, path)
        children.append(child)
        return child

    def spin_until(condition: Callable[[], Any], what: str, limit: float) -> Any:
        end = time.monotonic() + limit
        while time.monotonic() < end:
            value = condition()
            if value:
                return value
            executor.spin_once(timeout_sec=0.05)
            for child in children:
                if not child.alive():
                    # A recorder says why on diagnostics before it exits; a crane that
                    # tipped has had its last diagnostics acknowledged before it exits.
                    serve(0.1)
                    if record:
                        for msg in diagnostics:
                            _check_recorder(msg, sim_now[0])
                    value = condition()
                    if value:
                        return value
                    raise LaunchError(child.exited(f'while waiting for {what}'))
        raise LaunchError(f'timed out after {limit:g} s waiting for {what}')

    def serve(seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            executor.spin_once(timeout_sec=left)

    def call_pause(client: Any, hold: bool) -> None:
        future = client.call_async(SetBool.Request(data=hold))
        spin_until(future.done, 'the crane to answer ~/pause', CRANE_BUILD_S)
        if not future.result().success:
            raise LaunchError(f'~/pause({hold}) refused: {future.result().message}')

    result = RunResult()
    started = time.monotonic()
    try:
        rec_args = ['-p', f'output:={bag}', '-p', 'use_sim_time:=true']
        rec_files = [recorder_params or config_file('recorder.yaml')]
        if commander.recorded:   # the commander's own topics beside the recorder's
            rec_args += ['-p', 'topics:=[' + ', '.join(
                _recorded_topics(recorder_params) + list(commander.recorded)) + ']']
        dyn_args = ['-p', 'lockstep:=true', '-p', f'real_time_factor:={rtf!r}',
                    '-p', f'stop_at_s:={float(duration)!r}']
        # Recorded: the cycle starts once crane and recorder both hear its commands.
        waits = ['-p', 'wait_for_subscribers:=2'] if record else []
        own_files = list(params_files)
        if commander.node_section is not None:
            import yaml
            name, values = commander.node_section
            own_files.append(logs / f'{commander.node}.params.yaml')
            own_files[-1].write_text(yaml.safe_dump({f'/**/{name}': {
                'ros__parameters': values}}))
        commanding = (commander.node, own_files, [*commander.node_args, *waits])
        prefix = (ns + '/') if ns else '/'
        recorded_models = _recorded_model_topics(recorder_params, model_topics(
            scenario.dynamics), prefix) if record else ()
        watched = [prefix + t for t in ('joint_states', 'load/hook', 'clock', 'diagnostics')]
        if composed:
            # One process: the recorder is built first and takes the crane's messages as
            # they are published; the commander waits for its subscription to the commands.
            nodes = ([('recorder', rec_files, rec_args)] if record else []) + [
                ('dynamics', params_files, dyn_args), commanding]
            recorder = start('composed', composed_command(nodes, ns))
            spin_until(lambda: all(node.count_publishers(t) for t in watched), 'the crane',
                       60.0)
        else:
            if record:
                recorder = start('recorder', node_command('recorder', rec_files, *rec_args,
                                                          namespace=ns))
            start('crane_dynamics', node_command('dynamics', params_files, *dyn_args,
                                                 namespace=ns))
            spin_until(lambda: all(node.count_publishers(t) for t in watched), 'the crane',
                       60.0)
            if record:
                topics = [prefix + t.name for t in STATE_TOPICS + (CLOCK, DIAGNOSTICS)
                          + recorded_models]
                if TF.name in _recorded_topics(recorder_params) and node.count_publishers(
                        TF.name):
                    topics.append(TF.name)   # absolute, in every namespace

                def recorder_listens(names: list[str]) -> bool:
                    return all(any(info.node_name == 'recorder' for info in
                                   node.get_subscriptions_info_by_topic(t)) for t in names)
                # Hold the crane while the recorder discovers the controller's commands, so
                # the bag holds those from the first one on (the lockstep crane waits for
                # them).
                pause = node.create_client(SetBool, prefix + 'crane_dynamics/pause')
                spin_until(pause.service_is_ready, 'the crane pause service', 60.0)
                call_pause(pause, True)
                spin_until(lambda: recorder_listens(topics), 'the recorder to subscribe', 60.0)
            module, files, args = commanding
            start(module, node_command(module, files, *args, namespace=ns))
            if record:
                spin_until(lambda: recorder_listens([prefix + COMMAND.name]),
                           'the recorder to subscribe to the commands', 60.0)
                call_pause(pause, False)

        reported = [0.0]   # the last progress line, s simulated

        def finished() -> Any:
            for msg in diagnostics:
                if record:
                    _check_recorder(msg, sim_now[0])
                for own in msg.status:
                    if own.name == CONTROLLER_NODE and own.level[0] == ERROR:
                        raise LaunchError(
                            f'the controller failed: {own.message} (traceback: '
                            f"{logs / (CONTROLLER_NODE + '.log')})")
                status = next((s for s in msg.status if s.name == CRANE_STATUS), None)
                if status is None:
                    continue
                if status.level[0] == ERROR:
                    if _value(status, 'state') == TIPPED:
                        return msg   # the run ends at the tipping step
                    raise LaunchError(f'the crane failed: {status.message}')
                if 'stop_at_s' in status.message:
                    return msg
                sim_s = float(next((kv.value for kv in status.values
                                    if kv.key == 'sim_time_s'), 0.0))
                sim_now[0] = sim_s
                if reported[0] + PROGRESS_PERIOD_S <= sim_s < duration:
                    reported[0] = sim_s
                    say(f'{sim_s:5.1f} / {duration:g} s simulated, '
                        f'{time.monotonic() - started:.1f} s wall')
            diagnostics.clear()
            return None
        final = spin_until(finished, 'the end of the cycle', timeout_s)
        result.wall_s = time.monotonic() - started
        result.final_values = {kv.key: kv.value for kv in final.status[0].values}
        result.steps = int(float(result.final_values.get('steps', 0)))
        result.sim_time_s = float(result.final_values.get('sim_time_s', 0.0))
        if result.final_values.get('state') == TIPPED:
            result.tipped = result.final_values.get('error', 'the crane tipped')
            say(f'the crane tipped: {result.steps} steps, {result.sim_time_s:g} s simulated in '
                f'{result.wall_s:.1f} s wall; closing the bag')
            # It exits by itself once its subscribers (the recorder's too) have acknowledged
            # the tipping step, saying so in one line: let it, rather than stop it.
            for child in children:
                if child.name in ('crane_dynamics', 'composed'):
                    try:
                        child.proc.wait(TIPPED_EXIT_S)
                    except subprocess.TimeoutExpired:
                        say(f'{child.name} still running {TIPPED_EXIT_S:g} s after tipping')
        else:
            say(f'cycle done: {result.steps} steps, {result.sim_time_s:g} s simulated in '
                f'{result.wall_s:.1f} s wall')
        if record:
            diagnostics.clear()
            if not composed:   # composed, the recorder has written all the crane published
                _drain(recorder, say, serve)
            code = recorder.stop()
            serve(0.1)   # what it said on diagnostics just before it exited
            for msg in diagnostics:
                _check_recorder(msg, result.sim_time_s)
            # Composed, the crane's process is the recorder's: it exits 1 once tipped.
            tipped_here = composed and result.tipped and code == 1
            if code not in (0, -signal.SIGINT) and not tipped_here:
                raise LaunchError(recorder.exited('as the run ended'))
    finally:
        for child in reversed(children):
            code = child.stop()
            if result.tipped and child.name in ('crane_dynamics', 'composed') and code == 1:
                continue   # as it should: the crane stopped at the tipping step
            if code not in (0, None, -signal.SIGINT):
                say(f'{child.name} exited with {code} (log: {child.log})')
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    if record:
        result.bag = bag
        result.bag_counts, result.problems = check_bag(bag, result.final_values, ns,
                                                       recorded_models)
        for line in result.problems:
            say(f'bag: {line}')
        if result.problems:
            raise IncompleteBagError(f'the bag {bag} misses messages the crane published')
        say(f'bag: {bag} ({sum(result.bag_counts.values())} messages, every message of the '
            'crane recorded)')
    return result


def _value(status: Any, key: str) -> str | None:
    """The value of key in a DiagnosticStatus (None: it has none)."""
    return next((kv.value for kv in status.values if kv.key == key), None)


def _check_recorder(msg: Any, sim_time_s: float) -> None:
    """Raise if a DiagnosticArray holds the recorder's status at level ERROR.

    The recorder's status is the one whose name says recorder (its node name).

    Raises:
        LaunchError: the recorder failed; the message is its reason.
    """
    for status in msg.status:
        if 'recorder' in status.name.lower() and status.level[0] == ERROR:
            raise LaunchError(f'the recorder failed: {status.message} (the run was stopped '
                              f'after about {sim_time_s:g} s simulated; the bag ends there)')


def _recorded_topics(recorder_params: Path | None) -> list[str]:
    return list(_recorder_parameters(recorder_params).get('topics', []))


def _recorder_parameters(recorder_params: Path | None) -> dict[str, Any]:
    from crane_sim.params_file import node_parameters, read_params_files
    sections = read_params_files([recorder_params or config_file('recorder.yaml')])
    return node_parameters(sections, 'recorder')


def _recorded_model_topics(recorder_params: Path | None, topics: tuple[Topic, ...],
                           prefix: str) -> tuple[Topic, ...]:
    """The model topics (four slings, drag, the outriggers) the recorder records, as its
    options select them: named in topics, or matching include_regex (or all_topics), and not
    exclude_regex (crane_sim.nodes.recorder)."""
    import re
    options = _recorder_parameters(recorder_params)
    listed = {t if t.startswith('/') else prefix + t for t in options.get('topics', [])}
    include = re.compile(options['include_regex']) if options.get('include_regex') else None
    exclude = re.compile(options['exclude_regex']) if options.get('exclude_regex') else None
    out = []
    for topic in topics:
        name = prefix + topic.name
        if exclude is not None and exclude.search(name):
            continue
        if name in listed or options.get('all_topics') or (include is not None
                                                             and include.search(name)):
            out.append(topic)
    return tuple(out)


def _cpu_seconds(pid: int) -> float | None:
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _drain(recorder: _Child, say: Callable[[str], None], serve: Callable[[float], None],
           limit_s: float = 30.0) -> None:
    """Wait until the recorder is idle (no CPU used over 0.3 s), i.e. has taken every message
    waiting in its subscriptions; at most limit_s. serve(s) passes the time, s (serving the
    launcher's callbacks: the recorder's diagnostics)."""
    end = time.monotonic() + limit_s
    last = _cpu_seconds(recorder.proc.pid)
    if last is None:   # no /proc: give it a moment
        serve(2.0)
        return
    while time.monotonic() < end and recorder.alive():
        serve(0.3)
        now = _cpu_seconds(recorder.proc.pid)
        if now is None or now - last < 0.005:
            return
        last = now
    say('the recorder was still busy when the run ended')


def check_bag(bag: Path, final_values: dict[str, str], namespace: str = '',
              model_topics: tuple[Topic, ...] = ()) -> tuple[dict[str, int], list[str]]:
    """Compare a run's bag with what the crane says it published (its final diagnostics).

    Every state topic (and each of model_topics: those of the crane's models the recorder
    records) must hold exactly the messages the crane published, one per step time from 0 to
    the end; the clock every step time; diagnostics every message of the run (the crane's
    keep-alive clock and diagnostics from before the recorder subscribed are not required).

    Returns:
        (messages per topic in the bag, problems found; empty when complete).
    """
    from crane_sim.bag.reader import BagReader

    prefix = (namespace + '/') if namespace else '/'
    steps = int(float(final_values.get('steps', '0')))
    step_ns = int(round(NS / float(final_values.get('rate_hz', '50'))))
    expected_times = {k * step_ns for k in range(steps + 1)}
    stamps: dict[str, list[int]] = {}
    with BagReader(bag) as reader:
        counts = {t.name: t.message_count for t in reader.topics}
        wanted = [prefix + t.name for t in STATE_TOPICS + model_topics
                  + (CLOCK, DIAGNOSTICS)] + [TF.name]
        for msg in reader.messages(topics=[t for t in wanted if t in counts]):
            decoded = reader.deserialize(msg.cdr, msg.msgtype)
            stamps.setdefault(msg.topic, []).append(_stamp(decoded))
    problems = []
    for topic in STATE_TOPICS + model_topics:
        name = prefix + topic.name
        published = int(float(final_values.get(f'published {topic.name}', '-1')))
        got = stamps.get(name, [])
        if len(got) != published or set(got) != expected_times:
            problems.append(f'{name}: the crane published {published}, the bag holds '
                            f'{len(got)} ({len(expected_times - set(got))} step times missing)')
    if TF.name in counts:
        published = int(float(final_values.get(f'published {TF.name}', '-1')))
        got = stamps.get(TF.name, [])
        if len(got) != published or set(got) != expected_times:
            problems.append(f'{TF.name}: the crane published {published}, the bag holds '
                            f'{len(got)}')
    missing = expected_times - set(stamps.get(prefix + CLOCK.name, []))
    if missing:
        problems.append(f'{prefix}{CLOCK.name}: {len(missing)} step times missing')
    diag_period_ns = int(round(NS / float(final_values.get('diagnostics_rate_hz', '1'))))
    due = {k * diag_period_ns for k in range(1, steps * step_ns // diag_period_ns + 1)}
    missing = due - set(stamps.get(prefix + DIAGNOSTICS.name, []))
    if missing:
        problems.append(f'{prefix}{DIAGNOSTICS.name}: {len(missing)} of the {len(due)} '
                        'diagnostics of the run missing')
    return counts, problems


def _stamp(msg: Any) -> int:
    if hasattr(msg, 'clock'):
        stamp = msg.clock
    elif hasattr(msg, 'header'):
        stamp = msg.header.stamp
    elif hasattr(msg, 'transforms'):   # TFMessage
        stamp = msg.transforms[0].header.stamp
    else:   # MarkerArray
        stamp = msg.markers[0].header.stamp
    return stamp_ns(stamp)


def _plot(bag: Path, params: Any, folder: Path, say: Callable[[str], None]) -> None:
    from crane_sim.report.figures import run_figures
    from crane_sim.runs.trajectory import trajectory_from_bag
    run, _ = trajectory_from_bag(bag, params)
    for path in run_figures({'ROS run': (run, params.load.size_m)}, folder, 'run', 'ROS run'):
        say(f'figure: {path}')
