"""Benchmark of the ROS nodes: prints figures, asserts nothing.

    python benchmarks/bench_nodes.py [--repeats 5] [--paced-s 30] [--skip-paced] [--params FILE]
        [--rows 'PART;...'] [--commanders-only] [--recorded-only] [--stability-only]
        [--rounds 3]

--params runs the graph on another complete params file, e.g.
config/scenarios/four_slings_crosswind.yaml (four slings and wind: its extra topics included).

1. The table (ROWS): the paper's 50 s cycle, lockstep, free running, at 50 Hz with the full
   rigid-body model, each row --repeats times, interleaved, the median with the load average
   beside every run. The crane with control_profiles in two processes, no recorder (the
   real-time factor from the first step to the end, and CPU seconds per simulated second of
   each process), and `crane-sim run` recorded (crane_sim.launcher.run_graph: the real-time
   factor from its first progress line, 10 s, to the end of the cycle); each with the
   executor (single_threaded, events) and the commands ahead (0, 1) of its row, and the pair
   with two CPU hogs (busy loops this benchmark starts) beside it. The row COMPOSED_ROW is
   `crane-sim run --composed`: it runs where run_graph takes `composed`.
2. Paced at real_time_factor 1.0 for --paced-s seconds (lockstep, with the controller, commands
   one period ahead), without and with the two hogs: the achieved step rate and its error, the
   step-period jitter p50/p99/max as the crane measures it (the wall time between the starts
   of consecutive steps) and as a subscriber in a third process sees it (the arrival of
   `clock`, transport included).
3. Where the time of one step goes, in this process: integration, the contract's field
   mappings, serializing them (the node's CDR templates, crane_sim.nodes.serialized),
   publishing the bytes; and, for scale, rclpy's own way (filling messages, publishing them).
   --stability-only: the node's way with stability.outputs off and on, interleaved in
   --rounds rounds, and the ratio of the medians.
4. The commanders side by side (--commanders-only): `crane-sim run --no-record` of the paper's
   cycle with control_profiles and with the trajectory controller following the same cycle
   written as a trajectory (config/trajectories/paper_cycle.yaml), interleaved in --rounds
   rounds; each run's wall time and real-time factor with the load average beside it, and the
   ratio of the medians.
5. `crane-sim run` recorded (--recorded-only, --rounds): in separate processes and --composed
   (crane, commander and recorder in one process, crane_sim.nodes.composed), interleaved; the
   real-time factor from the 10 s progress line to the end of the cycle, the load average
   beside each run, the medians.

Every run of parts 1 to 3 takes a ROS domain of its own (held by a lock file, as the tests take
theirs); every run keeps DDS on loopback.
"""
from __future__ import annotations

import argparse
import contextlib
import inspect
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))

from conftest import _claim_domain  # noqa: E402

from crane_sim.timebase import NS  # noqa: E402

PAPER = REPO / 'config' / 'paper_cycle.yaml'
PARAMS = [PAPER]
"""The params file the graph runs (--params)."""


@contextlib.contextmanager
def own_domain():
    """ROS_DOMAIN_ID set to a domain no one else holds (the tests' domain locks,
    test/conftest.py), for the block."""
    domain, lock = _claim_domain()
    before = os.environ.get('ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    try:
        yield domain
    finally:
        lock.close()
        if before is None:
            os.environ.pop('ROS_DOMAIN_ID', None)
        else:
            os.environ['ROS_DOMAIN_ID'] = before


@contextlib.contextmanager
def hogs(n: int):
    """n busy loops in processes of their own beside the block (0: none)."""
    procs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(n)]
    try:
        yield
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    return env


def _cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _load() -> float:
    return os.getloadavg()[0]


@dataclass(frozen=True)
class Row:
    """One row of the table: what runs, how it is served, what runs beside it."""

    name: str
    recorded: bool        # crane-sim run with its recorder; else the pair without one
    executor: str         # the crane's and the commander's parameter executor
    ahead: int            # control_profiles' commands_ahead
    hogs: int = 0         # busy loops beside it
    composed: bool = False  # crane-sim run --composed (one process)


ROWS = (
    Row('pair, single_threaded, ahead 0', False, 'single_threaded', 0),
    Row('pair, events, ahead 0', False, 'events', 0),
    Row('pair, single_threaded, ahead 1', False, 'single_threaded', 1),
    Row('pair, events, ahead 1', False, 'events', 1),
    Row('pair, single_threaded, ahead 0, 2 hogs', False, 'single_threaded', 0, hogs=2),
    Row('pair, single_threaded, ahead 1, 2 hogs', False, 'single_threaded', 1, hogs=2),
    Row('pair, events, ahead 1, 2 hogs', False, 'events', 1, hogs=2),
    Row('run recorded, single_threaded, ahead 0', True, 'single_threaded', 0),
    Row('run recorded, single_threaded, ahead 1', True, 'single_threaded', 1),
    Row('run recorded, events, ahead 1', True, 'events', 1),
)
COMPOSED_ROW = Row('run recorded --composed', True, 'single_threaded', 1, composed=True)
"""The place of `crane-sim run --composed` in the table: run where run_graph takes composed."""
GOALS = {False: 40.0, True: 25.0}
"""Goals of the real-time factor: the pair unrecorded, crane-sim run recorded (issue 21); with
two hogs the pair's goal is 15, composed 40."""


def _goal(row: Row) -> float:
    return 15.0 if row.hogs else 40.0 if row.composed else GOALS[row.recorded]


class Graph:
    """crane_dynamics and control_profiles as processes, and an observer in this one."""

    def __init__(self, executor: str, *dyn_args: str) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        self.env = _env()
        self.executor_name = executor
        self.logs = Path(tempfile.mkdtemp(prefix='bench_nodes_'))
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(self.env['ROS_DOMAIN_ID']), args=[])
        self.node = rclpy.create_node('bench_observer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.diag: list[tuple[float, object]] = []
        self.clock: list[tuple[float, int]] = []
        self.node.create_subscription(
            DiagnosticArray, 'diagnostics',
            lambda m: self.diag.append((time.perf_counter(), m)), 100)
        self._clock_sub = None
        self._clock_type = Clock
        self.procs: list[subprocess.Popen] = []
        self._start('dynamics', ['--params-file', str(PARAMS[0]), '-p',
                                 f'executor:={executor}', *dyn_args])

    def watch_clock(self) -> None:
        def keep(msg: object) -> None:
            self.clock.append((time.perf_counter(),
                               msg.clock.sec * NS + msg.clock.nanosec))  # type: ignore
        self._clock_sub = self.node.create_subscription(self._clock_type, 'clock', keep, 1000)

    def _start(self, module: str, args: list[str]) -> None:
        log = (self.logs / f'{module}.log').open('w')
        self.procs.append(subprocess.Popen(
            [sys.executable, '-m', f'crane_sim.nodes.{module}', '--ros-args', *args],
            env=self.env, stdout=log, stderr=subprocess.STDOUT))

    def start_controller(self, ahead: int) -> None:
        self._start('control_profiles', ['--params-file', str(PARAMS[0]), '-p',
                                         f'executor:={self.executor_name}', '-p',
                                         f'commands_ahead:={ahead}'])

    def spin_until(self, condition, limit: float = 300.0) -> None:
        end = time.monotonic() + limit
        while time.monotonic() < end and not condition():
            self.executor.spin_once(timeout_sec=0.05)
            for proc in self.procs:
                if proc.poll() is not None:
                    raise RuntimeError(f'{proc.args} exited; logs in {self.logs}')
        if not condition():
            raise RuntimeError(f'timed out; logs in {self.logs}')

    def values(self, index: int = -1) -> dict[str, str]:
        return {kv.key: kv.value for kv in self.diag[index][1].status[0].values}

    def at_stop(self) -> bool:
        return any('stop_at_s' in m.status[0].message for _, m in self.diag)

    def close(self) -> None:
        import rclpy

        from crane_sim.launcher import stop_process
        for proc in self.procs:
            stop_process(proc)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def pair_run(row: Row, sim_s: float) -> dict[str, float]:
    """One free-running lockstep run of the crane and control_profiles, no recorder, sim_s
    simulated seconds: its real-time factor, the crane's step cost and wait per step (its
    diagnostics), CPU per simulated second of each process."""
    graph = Graph(row.executor, '-p', 'lockstep:=true', '-p', 'real_time_factor:=0.0',
                  '-p', f'stop_at_s:={float(sim_s)!r}', '-p', 'diagnostics_rate_hz:=1.0')
    try:
        graph.spin_until(lambda: graph.node.count_publishers('/joint_states') > 0)
        graph.spin_until(lambda: bool(graph.diag))   # waiting for the first command
        dyn, = graph.procs
        graph.start_controller(row.ahead)
        ctl = graph.procs[1]
        graph.spin_until(lambda: any(float(graph.values(i).get('sim_time_s', 0)) > 0
                                     for i in range(len(graph.diag))))
        first = next(i for i in range(len(graph.diag))
                     if float(graph.values(i)['sim_time_s']) > 0)
        cpu0 = (_cpu_s(dyn.pid), _cpu_s(ctl.pid))
        graph.spin_until(graph.at_stop)
        cpu1 = (_cpu_s(dyn.pid), _cpu_s(ctl.pid))
        last = len(graph.diag) - 1
        sim = float(graph.values(last)['sim_time_s']) - float(graph.values(first)['sim_time_s'])
        wall = graph.diag[last][0] - graph.diag[first][0]
        windows = [graph.values(i) for i in range(first + 1, last + 1)]
        mean = {key: float(np.mean([float(w[key]) for w in windows if key in w]))
                for key in ('step_cost_ms_mean', 'integrate_cost_ms_mean',
                            'command_wait_ms_mean')}
        return {'factor': sim / wall, 'step_ms': mean['step_cost_ms_mean'],
                'integrate_ms': mean['integrate_cost_ms_mean'],
                'wait_ms': mean['command_wait_ms_mean'],
                'cpu_crane': (cpu1[0] - cpu0[0]) / sim, 'cpu_ctl': (cpu1[1] - cpu0[1]) / sim}
    finally:
        graph.close()


def recorded_run(row: Row) -> dict[str, float]:
    """One `crane-sim run` of the cycle, recorded: the real-time factor from its first progress
    line (10 s simulated) to the end of the cycle (start-up and the bag's closing left out)."""
    import crane_sim.commanders
    from crane_sim.launcher import run_graph
    lines: list[tuple[float, str]] = []
    with tempfile.TemporaryDirectory(prefix='bench_recorded_') as out:
        served = Path(out) / 'executor.yaml'
        served.write_text(''.join(f'/**/{node}:\n  ros__parameters:\n    executor: '
                                  f'{row.executor}\n'
                                  for node in ('crane_dynamics', 'control_profiles')))
        crane_sim.commanders.RUN_COMMANDS_AHEAD = row.ahead
        extra = {'composed': True} if row.composed else {}
        result = run_graph([PARAMS[0], served], Path(out) / 'run',
                           log=lambda line: lines.append((time.monotonic(), line)), **extra)
    crane_sim.commanders.RUN_COMMANDS_AHEAD = 1
    start, sim_s = next((t, float(line.split('/')[0])) for t, line in lines
                        if line.endswith('s wall') and ' / ' in line)
    end = next(t for t, line in lines if line.startswith('cycle done'))
    return {'factor': (result.sim_time_s - sim_s) / (end - start),
            'messages': float(sum(result.bag_counts.values()))}


def composed_available() -> bool:
    """Whether run_graph runs `crane-sim run --composed` in this tree."""
    from crane_sim.launcher import run_graph
    return 'composed' in inspect.signature(run_graph).parameters


def table(rows: tuple[Row, ...], repeats: int, sim_s: float) -> None:
    """Part 1: every row repeats times, interleaved (round by round), then the medians."""
    print(f'1. lockstep, free running, {PARAMS[0].name}, 50 Hz; {repeats} runs a row, '
          'interleaved; load average (1 min) beside each run')
    runs: dict[str, list[tuple[dict[str, float], float]]] = {row.name: [] for row in rows}
    for k in range(repeats):
        for row in rows:
            load = _load()
            with own_domain(), hogs(row.hogs):
                figures = recorded_run(row) if row.recorded else pair_run(row, sim_s)
            runs[row.name].append((figures, load))
            more = ('' if row.recorded else
                    f'  step {figures["step_ms"]:.3f} ms (integrate '
                    f'{figures["integrate_ms"]:.3f}), wait {figures["wait_ms"]:.3f} ms, CPU/sim s '
                    f'crane {figures["cpu_crane"]:.3f} ctl {figures["cpu_ctl"]:.3f}')
            print(f'   run {k + 1} {row.name:42s} {figures["factor"]:6.2f} x  (load {load:.2f})'
                  + more, flush=True)
    print(f'   {"row":42s} {"median":>7s}  {"goal":>5s}  {"range":>15s}  load averages')
    for row in rows:
        factors = [f['factor'] for f, _ in runs[row.name]]
        loads = ', '.join(f'{load:.1f}' for _, load in runs[row.name])
        print(f'   {row.name:42s} {np.median(factors):7.2f}  {_goal(row):5.0f}  '
              f'{min(factors):6.2f} - {max(factors):6.2f}  {loads}')
        if not row.recorded:
            med = {key: np.median([f[key] for f, _ in runs[row.name]])
                   for key in ('step_ms', 'wait_ms', 'cpu_crane', 'cpu_ctl')}
            print(f'   {"":42s} crane step {med["step_ms"]:.3f} ms + wait {med["wait_ms"]:.3f}'
                  f' ms a step; CPU per simulated s: crane {med["cpu_crane"]:.3f} s, '
                  f'controller {med["cpu_ctl"]:.3f} s (medians)')


def paced(seconds: float, n_hogs: int, executor: str, ahead: int = 1) -> None:
    """Part 2: a lockstep run paced at real_time_factor 1.0 for seconds, beside n_hogs hogs,
    the nodes on executor, control_profiles' commands ahead."""
    load = _load()
    with own_domain(), hogs(n_hogs):
        graph = Graph(executor, '-p', 'lockstep:=true', '-p', 'real_time_factor:=1.0',
                      '-p', f'stop_at_s:={float(seconds)!r}', '-p', 'diagnostics_rate_hz:=1.0')
        try:
            graph.watch_clock()
            graph.spin_until(lambda: graph.node.count_publishers('/joint_states') > 0)
            graph.spin_until(lambda: bool(graph.diag))
            dyn, = graph.procs
            graph.start_controller(ahead)
            graph.spin_until(lambda: len(graph.clock) > 2)
            cpu0, t0 = _cpu_s(dyn.pid), time.perf_counter()
            graph.spin_until(graph.at_stop, limit=seconds * 2 + 60)
            cpu1, t1 = _cpu_s(dyn.pid), time.perf_counter()
            v = graph.values()
            arrivals = [(w, t) for w, t in graph.clock]
        finally:
            graph.close()
    # Steps only (the keep-alive clock before the first command repeats t = 0).
    steps = [(w, t) for (w, t), (_, prev) in zip(arrivals[1:], arrivals) if t > prev]
    wall = np.array([w for w, _ in steps])
    sim = np.array([t for _, t in steps]) / NS
    rate = (len(wall) - 1) / (wall[-1] - wall[0])
    jitter = np.abs(np.diff(wall) * 1e3 - 20.0)
    print(f'2. paced, real_time_factor 1.0, {seconds:g} s, lockstep, {executor}, commands ahead '
          f'{ahead}, {n_hogs} hogs (load average {load:.2f} before, {_load():.2f} after)')
    print(f'   achieved rate (subscriber)  {rate:8.3f} Hz  ({(rate / 50.0 - 1) * 100:+.3f} '
          f'% of 50 Hz, goal within 0.1 %); real-time factor '
          f'{(sim[-1] - sim[0]) / (wall[-1] - wall[0]):.5f}')
    print(f'   step jitter (crane)         |period - 20 ms| p50 '
          f'{float(v["step_jitter_ms_p50"]):.3f} ms, p99 {float(v["step_jitter_ms_p99"]):.3f}'
          f' ms, max {float(v["step_jitter_ms_max"]):.3f} ms over '
          f'{int(float(v["step_period_samples"]))} steps (goal p99 < 1 ms)')
    print(f'   clock arrival (subscriber)  |period - 20 ms| p50 '
          f'{np.percentile(jitter, 50):.3f} ms, p99 {np.percentile(jitter, 99):.3f} ms, '
          f'max {jitter.max():.3f} ms over {len(jitter)} periods')
    print(f'   CPU per wall second         crane {(cpu1 - cpu0) / (t1 - t0):.3f} s')


def hot_path(n: int = 3000, stability: bool | None = None,
             quiet: bool = False) -> tuple[float, float]:
    """Part 3: where one step's time goes; returns the node's way's total per step, wall and
    process time (s).

    stability: stability.outputs over the params file's (None: as the file says).
    """
    import rclpy
    from rclpy.context import Context

    from crane_sim import contract
    from crane_sim.model.params import DynamicsParams
    from crane_sim.model.schema import DYNAMICS_NODE
    from crane_sim.model.system import CraneSimulator
    from crane_sim.nodes import conversions
    from crane_sim.nodes.serialized import Template
    from crane_sim.params_file import node_parameters, read_params_files

    given = node_parameters(read_params_files(PARAMS), DYNAMICS_NODE)
    if stability is not None:
        given['stability.outputs'] = stability
    params = DynamicsParams.from_parameters(given)
    sim = CraneSimulator(params)
    messages = contract.ContractMessages(params)
    topics = list(messages.topics) + [contract.CLOCK]
    try:
        from tf2_msgs.msg import TFMessage  # noqa: F401
        topics.append(contract.TF)
    except ImportError:
        pass
    msgs = {t.name: conversions.msg_class(t.msgtype)() for t in topics}
    context = Context()
    rclpy.init(context=context, domain_id=int(_env()['ROS_DOMAIN_ID']), args=[])
    node = rclpy.create_node('bench_hot_path', context=context)
    pubs = {t.name: node.create_publisher(type(msgs[t.name]), t.name.lstrip('/') + '_bench',
                                          100) for t in topics}
    rates = np.array([0.01, 0.0, 0.0, 0.0])
    templates: dict[str, Template] = {}
    cost = dict.fromkeys(('integrate + outputs', 'contract mappings', 'serialize (templates)',
                          'publish bytes', 'fill messages (rclpy)', 'publish messages (rclpy)'),
                         0.0)
    cpu = 0.0   # process time of the node's way (integration to publishing), s
    for _ in range(n):
        cpu_start = time.process_time()
        a = time.perf_counter()
        sim.step(rates)
        row = sim.outputs()
        b = time.perf_counter()
        fields = messages.state(sim.t_ns, row)
        fields['clock'] = messages.clock(sim.t_ns)
        if contract.TF.name in msgs:
            fields[contract.TF.name] = messages.transforms(sim.t_ns, row)
        c = time.perf_counter()
        data = {}
        for name, value in fields.items():
            if name not in templates:
                templates[name] = Template(type(msgs[name]), value)
            data[name] = templates[name].serialize(value)
        d = time.perf_counter()
        for name, raw in data.items():
            pubs[name].publish(raw)
        e = time.perf_counter()
        cpu += time.process_time() - cpu_start
        for name, value in fields.items():
            conversions.fill(msgs[name], value)
        f = time.perf_counter()
        for name, msg in msgs.items():
            pubs[name].publish(msg)
        g = time.perf_counter()
        for key, dt in zip(cost, (b - a, c - b, d - c, e - d, f - e, g - f)):
            cost[key] += dt
    node_way = list(cost)[:4]
    total = sum(cost[key] for key in node_way)
    if quiet:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        return total / n, cpu / n
    print(f'3. one step in one process ({len(msgs)} messages, no subscriber), mean of {n}')
    for key in node_way:
        print(f'   {key:24s} {cost[key] / n * 1e3:7.3f} ms  ({cost[key] / total * 100:4.1f} %)')
    print(f'   {"total":24s} {total / n * 1e3:7.3f} ms  (a bound of {1 / (total / n) / 50:.1f}'
          ' x real time at 50 Hz)')
    rclpy_way = cost['fill messages (rclpy)'] + cost['publish messages (rclpy)']
    templates_way = cost['serialize (templates)'] + cost['publish bytes']
    print(f'   for scale, rclpy messages: fill {cost["fill messages (rclpy)"] / n * 1e3:.3f} ms '
          f'+ publish {cost["publish messages (rclpy)"] / n * 1e3:.3f} ms = '
          f'{rclpy_way / n * 1e3:.3f} ms, {rclpy_way / templates_way:.1f} x the templates')
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return total / n, cpu / n


def stability_cost(rounds: int, n: int = 3000) -> None:
    """Part 3 with the stability outputs off and on (--stability-only), interleaved in rounds:
    the node's step (integration and outputs, the contract's mappings, serializing, publishing)
    per step, the load average beside each, the medians and their ratio (goal: at most 5 %
    more with them on)."""
    print(f'3b. one step in one process, stability.outputs off and on, {rounds} rounds of '
          f'{n} steps, interleaved')
    figures: dict[bool, list[tuple[float, float]]] = {False: [], True: []}
    for k in range(rounds):
        for on in ((False, True) if k % 2 == 0 else (True, False)):
            with own_domain():
                wall, cpu = hot_path(n, stability=on, quiet=True)
            figures[on].append((wall, cpu))
            print(f'   round {k + 1}: stability {"on " if on else "off"} {wall * 1e3:7.4f} ms '
                  f'wall, {cpu * 1e3:7.4f} ms CPU a step (load {_load():.2f})')
    for what, i in (('wall', 0), ('CPU', 1)):
        for how, pick in (('median', np.median), ('least', np.min)):
            off, on = (float(pick([f[i] for f in figures[v]])) for v in (False, True))
            print(f'   {how} {what}: off {off * 1e3:.4f} ms, on {on * 1e3:.4f} ms a step: '
                  f'{(on / off - 1) * 100:+.1f} %')


def commanders(rounds: int) -> None:
    """crane-sim run with each commander in turn, rounds times (part 4 of the docstring)."""
    from crane_sim.launcher import run_graph
    trajectory = REPO / 'config' / 'trajectories' / 'paper_cycle.yaml'
    print('4. crane-sim run --no-record of the paper cycle (lockstep, free running): '
          'control_profiles against the trajectory controller, interleaved')
    factors: dict[str, list[float]] = {'profiles': [], 'trajectory': []}
    base = int(_env()['ROS_DOMAIN_ID'])
    for k in range(rounds):
        for name in ('profiles', 'trajectory') if k % 2 == 0 else ('trajectory', 'profiles'):
            # A domain of its own per run: nothing of the run before can reach this one.
            os.environ['ROS_DOMAIN_ID'] = str(base + 1 + (2 * k + (name == 'trajectory')) % 20)
            with tempfile.TemporaryDirectory(prefix='bench_commanders_') as out:
                load = os.getloadavg()[0]
                result = run_graph([PAPER], Path(out), commander=name, record=False,
                                   trajectory=trajectory if name == 'trajectory' else None,
                                   log=lambda line: None)
            factor = result.sim_time_s / result.wall_s
            factors[name].append(factor)
            print(f'   round {k + 1} {name:10s}  wall {result.wall_s:6.2f} s  real-time factor '
                  f'{factor:6.2f}  (load average {load:.2f} before, '
                  f'{os.getloadavg()[0]:.2f} after)')
    medians = {name: float(np.median(f)) for name, f in factors.items()}
    print(f'   median real-time factor: profiles {medians["profiles"]:.2f}, trajectory '
          f'{medians["trajectory"]:.2f}; trajectory / profiles = '
          f'{medians["trajectory"] / medians["profiles"]:.3f} (goal >= 0.9)')
    os.environ['ROS_DOMAIN_ID'] = str(base)


def _children_cpu_s() -> float:
    """CPU seconds used so far by the child processes of this one (a run's nodes)."""
    total = 0.0
    for proc in Path('/proc').iterdir():
        try:
            fields = (proc / 'stat').read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[1] == str(os.getpid()):
            total += (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    return total


def recorded(rounds: int) -> None:
    """crane-sim run recorded, in separate processes and --composed in turn, rounds times
    (part 5 of the docstring): from the first progress line (10 s) to the end of the cycle
    (start-up left out), the real-time factor, and the CPU seconds the nodes' processes used
    per simulated second (what a loaded machine does not change much); the load average beside
    each run."""
    from crane_sim.launcher import run_graph
    print('5. crane-sim run of the paper cycle, recorded (lockstep, free running): separate '
          'processes against --composed, interleaved')
    factors: dict[str, list[float]] = {'separate': [], 'composed': []}
    costs: dict[str, list[float]] = {'separate': [], 'composed': []}
    base = int(_env()['ROS_DOMAIN_ID'])
    for k in range(rounds):
        for name in ('separate', 'composed') if k % 2 == 0 else ('composed', 'separate'):
            os.environ['ROS_DOMAIN_ID'] = str(base + 1 + (2 * k + (name == 'composed')) % 20)
            marks: list[tuple[float, float, str]] = []   # wall, children's CPU, line

            def mark(line: str, kept: list[tuple[float, float, str]] = marks) -> None:
                if line.startswith('cycle done') or (line.endswith('s wall') and ' / ' in line):
                    kept.append((time.monotonic(), _children_cpu_s(), line))
            with tempfile.TemporaryDirectory(prefix='bench_recorded_') as out:
                load = os.getloadavg()[0]
                result = run_graph([PARAMS[0]], Path(out), composed=name == 'composed',
                                   log=mark)
            if len(marks) < 2:
                print(f'   round {k + 1} {name:8s}  no progress line: no figure')
                continue
            (start, cpu0, line), (end, cpu1, _) = marks[0], marks[-1]
            sim_s = result.sim_time_s - float(line.split('/')[0])
            factors[name].append(sim_s / (end - start))
            costs[name].append((cpu1 - cpu0) / sim_s)
            print(f'   round {k + 1} {name:8s}  real-time factor {factors[name][-1]:6.2f}, CPU '
                  f'{costs[name][-1]:.3f} s per simulated s, over the last {sim_s:g} s '
                  f'({sum(result.bag_counts.values())} messages recorded; load average '
                  f'{load:.2f} before, {os.getloadavg()[0]:.2f} after)')
    for name in factors:
        print(f'   median {name}: real-time factor {np.median(factors[name]):.2f} (goal >= '
              f'{25 if name == "separate" else 40}), CPU {np.median(costs[name]):.3f} s per '
              'simulated s')
    os.environ['ROS_DOMAIN_ID'] = str(base)


def main() -> None:
    print(f'load average before: {_load():.2f} (2 cores; other work on the machine shows in '
          'every figure)')
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--paced-s', type=float, default=30.0)
    parser.add_argument('--skip-paced', action='store_true')
    parser.add_argument('--params', type=Path, default=PAPER)
    parser.add_argument('--sim-s', type=float, default=50.0,
                        help='simulated seconds of each run of the pair')
    parser.add_argument('--repeats', type=int, default=5,
                        help='runs of each row of the table (the median is the figure)')
    parser.add_argument('--rows', default='',
                        help="only the rows whose names contain one of these, ';'-separated")
    parser.add_argument('--commanders-only', action='store_true',
                        help='only part 4: the commanders side by side')
    parser.add_argument('--rounds', type=int, default=3,
                        help='interleaved rounds of part 4 (each runs both commanders)')
    parser.add_argument('--recorded-only', action='store_true',
                        help='only part 5: crane-sim run recorded, separate and composed')
    parser.add_argument('--stability-only', action='store_true',
                        help='only part 3 with the stability outputs off and on (--rounds)')
    args = parser.parse_args()
    PARAMS[0] = args.params.resolve()
    if args.stability_only:
        stability_cost(args.rounds)
        return
    if args.recorded_only:
        recorded(args.rounds)
        return
    if args.commanders_only:
        with own_domain():
            commanders(args.rounds)
        return
    rows = ROWS + ((COMPOSED_ROW,) if composed_available() else ())
    if not composed_available():
        print(f'   ({COMPOSED_ROW.name}: run_graph takes no composed here; row left out)')
    wanted = [w for w in args.rows.split(';') if w]
    rows = tuple(r for r in rows if not wanted or any(w in r.name for w in wanted))
    table(rows, args.repeats, args.sim_s)
    if not args.skip_paced:
        for n_hogs in (0, 2):
            paced(args.paced_s, n_hogs, 'single_threaded')
    with own_domain():
        hot_path()


if __name__ == '__main__':
    main()
