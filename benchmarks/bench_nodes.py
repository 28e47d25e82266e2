"""Benchmark of the ROS nodes: prints figures, asserts nothing.

    python benchmarks/bench_nodes.py [--paced-s 60] [--skip-paced] [--params FILE] [--repeats 3]
        [--commanders-only] [--recorded-only] [--rounds 3]

--params runs the graph on another complete params file, e.g.
config/scenarios/four_slings_crosswind.yaml (four slings and wind: its extra topics included).

1. Lockstep, free running (real_time_factor 0): crane_dynamics and control_profiles in two
   processes over the paper's 50 s cycle at the default 50 Hz with the full rigid-body model;
   the real-time factor achieved, and CPU seconds per simulated second of each process.
2. Paced at real_time_factor 1.0 for --paced-s seconds (lockstep, with the controller): the
   achieved step rate, and the step-period jitter p50/p99/max as the crane measures it (the
   wall time between the starts of consecutive steps) and as a subscriber in a third process
   sees it (the arrival of `clock`, transport included).
3. Where the time of one step goes, in this process: integration, the contract's field
   mappings, serializing them (the node's CDR templates, crane_sim.nodes.serialized),
   publishing the bytes; and, for scale, rclpy's own way (filling messages, publishing them).
4. The commanders side by side: `crane-sim run --no-record` (crane_sim.launcher.run_graph:
   lockstep, free running; the recorder's load is another matter) of the paper's cycle with
   control_profiles and with the trajectory controller following the same cycle written as a
   trajectory (config/trajectories/paper_cycle.yaml), interleaved in --rounds rounds; each
   run's wall time and real-time factor with the load average beside it, and the ratio of the
   medians.
5. `crane-sim run` recorded (--recorded-only, --rounds): in separate processes and --composed
   (crane, commander and recorder in one process, crane_sim.nodes.composed), interleaved; the
   real-time factor from the 10 s progress line to the end of the cycle, the load average
   beside each run, the medians.

Each run gets ROS_DOMAIN_ID from the environment (scripts/env.sh sets one) and keeps DDS on
loopback.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from crane_sim.timebase import NS

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / 'config' / 'paper_cycle.yaml'
PARAMS = [PAPER]
"""The params file the graph runs (--params)."""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', '61')
    env['PYTHONUNBUFFERED'] = '1'
    return env


def _cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Graph:
    """crane_dynamics and control_profiles as processes, and an observer in this one."""

    def __init__(self, *dyn_args: str) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        self.env = _env()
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
        self._start('dynamics', ['--params-file', str(PARAMS[0]), *dyn_args])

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

    def start_controller(self) -> None:
        self._start('control_profiles', ['--params-file', str(PARAMS[0])])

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
        for proc in self.procs:
            proc.send_signal(2)
        for proc in self.procs:
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def lockstep_free(sim_s: float) -> float:
    """One free-running lockstep run of sim_s simulated seconds; returns its real-time factor."""
    graph = Graph('-p', 'lockstep:=true', '-p', 'real_time_factor:=0.0',
                  '-p', f'stop_at_s:={float(sim_s)!r}', '-p', 'diagnostics_rate_hz:=1.0')
    try:
        graph.spin_until(lambda: graph.node.count_publishers('/joint_states') > 0)
        graph.spin_until(lambda: bool(graph.diag))   # waiting for the first command
        dyn, = graph.procs
        graph.start_controller()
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
        costs = [graph.values(i) for i in range(first, last + 1)]
        v = max(costs, key=lambda values: float(values.get('step_cost_ms_mean', 0)))
        mean_cost = np.mean([float(c['step_cost_ms_mean']) for c in costs
                             if float(c.get('step_cost_ms_mean', 0)) > 0])
        print(f'1. lockstep, free running, {PARAMS[0].name}, 50 Hz, controller in its own '
              'process')
        print(f'   real-time factor          {sim / wall:8.2f}   ({sim:.0f} s simulated in '
              f'{wall:.2f} s wall, goal >= 20; load average {os.getloadavg()[0]:.2f})')
        print(f'   step cost (crane)         {mean_cost:8.3f} ms mean over the diagnostics '
              f'windows, worst window {float(v["step_cost_ms_mean"]):.3f} ms (integration '
              f'{float(v["integrate_cost_ms_mean"]):.3f} ms of it), max step '
              f'{max(float(c["step_cost_ms_max"]) for c in costs):.3f} ms')
        print(f'   CPU per simulated second  crane {(cpu1[0] - cpu0[0]) / sim:.3f} s, '
              f'controller {(cpu1[1] - cpu0[1]) / sim:.3f} s')
        return sim / wall
    finally:
        graph.close()


def paced(seconds: float) -> None:
    graph = Graph('-p', 'lockstep:=true', '-p', 'real_time_factor:=1.0',
                  '-p', f'stop_at_s:={float(seconds)!r}', '-p', 'diagnostics_rate_hz:=1.0')
    try:
        graph.watch_clock()
        graph.spin_until(lambda: graph.node.count_publishers('/joint_states') > 0)
        graph.spin_until(lambda: bool(graph.diag))
        dyn, = graph.procs
        graph.start_controller()
        graph.spin_until(lambda: len(graph.clock) > 2)
        cpu0, t0 = _cpu_s(dyn.pid), time.perf_counter()
        graph.spin_until(graph.at_stop, limit=seconds * 2 + 60)
        cpu1, t1 = _cpu_s(dyn.pid), time.perf_counter()
        v = graph.values()
        arrivals = [(w, t) for w, t in graph.clock]
        # Steps only (the keep-alive clock before the first command repeats t = 0).
        steps = [(w, t) for (w, t), (_, prev) in zip(arrivals[1:], arrivals) if t > prev]
        wall = np.array([w for w, _ in steps])
        sim = np.array([t for _, t in steps]) / NS
        rate = (len(wall) - 1) / (wall[-1] - wall[0])
        period_ms = np.diff(wall) * 1e3
        nominal = 20.0
        print(f'2. paced, real_time_factor 1.0, {seconds:g} s, lockstep with the controller')
        print(f'   achieved rate (subscriber)  {rate:8.3f} Hz  ({(rate / 50.0 - 1) * 100:+.3f} '
              f'% of 50 Hz, goal within 0.5 %); real-time factor '
              f'{(sim[-1] - sim[0]) / (wall[-1] - wall[0]):.4f}')
        print(f'   step period (crane)         p50 {float(v["step_period_ms_p50"]):.3f} ms, '
              f'p99 {float(v["step_period_ms_p99"]):.3f} ms, max '
              f'{float(v["step_period_ms_max"]):.3f} ms over '
              f'{int(float(v["step_period_samples"]))} steps')
        print(f'   step jitter (crane)         |period - 20 ms| p50 '
              f'{float(v["step_jitter_ms_p50"]):.3f} ms, p99 {float(v["step_jitter_ms_p99"]):.3f}'
              f' ms, max {float(v["step_jitter_ms_max"]):.3f} ms (goal p99 < 2 ms)')
        jitter = np.abs(period_ms - nominal)
        print(f'   clock arrival (subscriber)  |period - 20 ms| p50 '
              f'{np.percentile(jitter, 50):.3f} ms, p99 {np.percentile(jitter, 99):.3f} ms, '
              f'max {jitter.max():.3f} ms over {len(jitter)} periods')
        print(f'   CPU per simulated second    crane {(cpu1 - cpu0) / (t1 - t0):.3f} s')
    finally:
        graph.close()


def hot_path(n: int = 3000) -> None:
    import rclpy
    from rclpy.context import Context

    from crane_sim import contract
    from crane_sim.model.params import DynamicsParams
    from crane_sim.model.schema import DYNAMICS_NODE
    from crane_sim.model.system import CraneSimulator
    from crane_sim.nodes import conversions
    from crane_sim.nodes.serialized import Template
    from crane_sim.params_file import node_parameters, read_params_files

    params = DynamicsParams.from_parameters(
        node_parameters(read_params_files(PARAMS), DYNAMICS_NODE))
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
    for _ in range(n):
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
    print(f'load average before: {os.getloadavg()[0]:.2f} (2 cores; other work on the machine '
          'shows in the jitter figures)')
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--paced-s', type=float, default=60.0)
    parser.add_argument('--skip-paced', action='store_true')
    parser.add_argument('--params', type=Path, default=PAPER)
    parser.add_argument('--sim-s', type=float, default=50.0,
                        help='simulated seconds of each free-running lockstep run')
    parser.add_argument('--repeats', type=int, default=3,
                        help='free-running lockstep runs (the median is the figure)')
    parser.add_argument('--commanders-only', action='store_true',
                        help='only part 4: the commanders side by side')
    parser.add_argument('--rounds', type=int, default=3,
                        help='interleaved rounds of part 4 (each runs both commanders)')
    parser.add_argument('--recorded-only', action='store_true',
                        help='only part 5: crane-sim run recorded, separate and composed')
    args = parser.parse_args()
    PARAMS[0] = args.params.resolve()
    if args.recorded_only:
        recorded(args.rounds)
        return
    if args.commanders_only:
        commanders(args.rounds)
        return
    hot_path()
    factors = sorted(lockstep_free(args.sim_s) for _ in range(args.repeats))
    print(f'   median real-time factor of {args.repeats} runs: '
          f'{factors[len(factors) // 2]:.2f} (range {factors[0]:.2f} to {factors[-1]:.2f})')
    if not args.skip_paced:
        paced(args.paced_s)
    commanders(args.rounds)


if __name__ == '__main__':
    main()
