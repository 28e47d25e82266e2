"""Live faults of a recorded lockstep `crane-sim run`, and a paced hour: what each process does,
what the bag keeps (read by mcap's own reader, not crane_sim's), how `crane-sim run` ends.

    python benchmarks/live_faults.py [--only kill,stop,flood,disk,hour] [--executor events]

kill   SIGKILL of each node in turn (recorder, crane_dynamics, control_profiles) 10 s into the
       paper's cycle at real-time factor 2
stop   SIGSTOP of control_profiles for 5 s wall, then SIGCONT
flood  5,000 malformed commands per second for 10 s on crane/command of a crane paced at real
       time: its step rate and memory before, during and after
disk   the run's folder on a 1 MiB tmpfs: the recorder meets a full disk
hour   one simulated hour at 10 times real time, recorded (about 6 minutes): every step, the
       rate, the memory of each node (not in the test suite: a benchmark)

Every run is in a ROS domain of its own (the tests' domain locks), DDS on loopback. Figures
are from this machine as it is: the load average is printed beside them.
"""
from __future__ import annotations

import argparse
import os
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / 'test'), str(REPO / 'test' / 'nodes')]
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from conftest import _claim_domain  # noqa: E402
from mcap.reader import NonSeekingReader, make_reader  # noqa: E402

from crane_sim.launcher import stop_process  # noqa: E402
from crane_sim.timebase import NS  # noqa: E402

PAPER = REPO / 'config' / 'paper_cycle.yaml'
NODES = {'recorder': 'crane_sim.nodes.recorder', 'crane_dynamics': 'crane_sim.nodes.dynamics',
         'control_profiles': 'crane_sim.nodes.control_profiles'}


def load() -> str:
    return ' '.join(Path('/proc/loadavg').read_text().split()[:3])


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def children_of(pid: int) -> dict[str, int]:
    """The node processes started by the crane-sim process pid, by node name."""
    found = {}
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            stat = (proc / 'stat').read_text()
            argv = (proc / 'cmdline').read_bytes().decode(errors='replace').split('\0')
        except OSError:
            continue
        if int(stat.rsplit(')', 1)[1].split()[1]) != pid:
            continue
        for name, module in NODES.items():
            if module in argv:
                found[name] = int(proc.name)
    return found


def alive(pid: int) -> bool:
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


def read_independently(bag: Path) -> str:
    """What mcap's own reader gets from every .mcap file of bag: messages per file, the last
    joint_states stamp, whether the file is complete (summary) or cut (read up to the cut)."""
    if not bag.is_dir():
        return f'{bag}: no bag folder'
    parts = []
    for path in sorted(bag.glob('*.mcap')):
        count, last, state = 0, None, 'complete'
        with path.open('rb') as stream:
            try:
                make_reader(stream).get_summary()
            except Exception:  # noqa: BLE001 - an unfinished file: read it as a stream
                state = 'unfinished'
            stream.seek(0)
            try:
                for _, channel, message in NonSeekingReader(stream).iter_messages(
                        log_time_order=False):
                    count += 1
                    if channel.topic.endswith('/joint_states'):
                        last = joint_stamp_ns(message.data)
            except Exception as err:  # noqa: BLE001 - where the readable part ends
                state += f', cut ({type(err).__name__})'
        stamp = f', last joint_states at {last / NS:.2f} s' if last is not None else ''
        parts.append(f'{path.name}: {count} messages ({state}{stamp})')
    meta = 'metadata.yaml present' if (bag / 'metadata.yaml').exists() else 'no metadata.yaml'
    return '; '.join(parts or ['no .mcap file']) + f'; {meta}'


def joint_stamp_ns(cdr: bytes) -> int:
    """header.stamp of a CDR sensor_msgs/JointState (after the 4-byte encapsulation)."""
    sec, nanosec = struct.unpack_from('<iI', cdr, 4)
    return sec * NS + nanosec


class Run:
    """`crane-sim run` as a child process in a fresh ROS domain, watched from here."""

    def __init__(self, out: Path, *args: str, params: list[Path] | None = None,
                 said: Path | None = None) -> None:
        self.domain, self._lock = _claim_domain()
        self.env = {**os.environ, 'ROS_DOMAIN_ID': str(self.domain), 'PYTHONUNBUFFERED': '1',
                    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
        self.out = out
        files = [str(p) for p in (params or [PAPER])]
        self.err = said or out.parent / f'{out.name}.stderr'   # what crane-sim run says
        self._err = self.err.open('w')
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'crane_sim.cli', 'run', *files, '--output', str(out), *args],
            env=self.env, stdout=self._err, stderr=subprocess.STDOUT, cwd=REPO)
        self.started = time.monotonic()
        self.nodes: dict[str, int] = {}
        self.gone: dict[str, float] = {}

    def watch(self) -> None:
        """Note the node processes, and when each one ends."""
        for name, pid in children_of(self.proc.pid).items():
            self.nodes.setdefault(name, pid)
        for name, pid in self.nodes.items():
            if name not in self.gone and not alive(pid):
                self.gone[name] = time.monotonic()

    def wait_for(self, condition: Callable[[], bool], limit: float) -> bool:
        end = time.monotonic() + limit
        while time.monotonic() < end and self.proc.poll() is None:
            self.watch()
            if condition():
                return True
            time.sleep(0.05)
        return False

    def sim_s(self) -> float:
        """Simulated seconds the crane has reached, from crane-sim run's own lines."""
        text = self.err.read_text(errors='replace')
        done = [float(line.split('/')[0].split()[-1]) for line in text.splitlines()
                if ' s simulated, ' in line and '/' in line]
        return done[-1] if done else 0.0

    def finish(self, limit: float = 300.0) -> int | None:
        self.wait_for(lambda: False, limit)
        code = self.proc.poll()
        if code is None:
            stop_process(self.proc)
        self.watch()
        self._err.close()
        self._lock.close()
        return self.proc.returncode if code is None else code

    def said(self, last: int = 3) -> list[str]:
        return self.err.read_text(errors='replace').strip().splitlines()[-last:]

    def log_tail(self, name: str) -> str:
        path = self.out / 'logs' / f'{name}.log'
        try:
            lines = path.read_text(errors='replace').strip().splitlines()
        except OSError as err:
            return f'(no log: {err.strerror})'
        return lines[-1][:160] if lines else '(empty log)'


def report_run(run: Run, code: int | None, fault_at: float, bag: Path) -> None:
    print(f'  crane-sim run: exit {code}, {time.monotonic() - fault_at:.1f} s after the fault; '
          'it said:')
    for line in run.said():
        print(f'    | {line}')
    for name, pid in sorted(run.nodes.items()):
        ended = run.gone.get(name)
        when = f'ended {ended - fault_at:.1f} s after the fault' if ended else 'still running'
        print(f'  {name} (pid {pid}): {when}; last log line: {run.log_tail(name)}')
    print(f'  bag (mcap reader): {read_independently(bag)}')
    if bag.is_dir() and not (bag / 'metadata.yaml').exists():
        target = Path(tempfile.mkdtemp(prefix='live_faults_recovered_')) / 'bag'
        done = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'bag', 'recover',
                               str(bag), '--output', str(target)], capture_output=True,
                              text=True, cwd=REPO)
        print(f'  bag recover: exit {done.returncode}: '
              f'{(done.stdout + done.stderr).strip().splitlines()[0][:200]}')
        print(f'  recovered bag (mcap reader): {read_independently(target)}')


def fault_kill(folder: Path) -> None:
    for victim in NODES:
        out = folder / f'kill_{victim}'
        run = Run(out, '--real-time-factor', '2')
        print(f'\nSIGKILL {victim} at 10 s simulated (paper cycle, lockstep, factor 2, '
              f'recorded; load {load()})')
        if not run.wait_for(lambda r=run: r.sim_s() >= 10.0 and 'recorder' in r.nodes, 180):
            print(f'  the run did not reach 10 s: {run.said()}')
            run.finish(5)
            continue
        os.kill(run.nodes[victim], signal.SIGKILL)
        killed = time.monotonic()
        code = run.finish(300)
        report_run(run, code, killed, out / 'bag')


def fault_stop(folder: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from ros_helpers import Observer, diag_values
    out = folder / 'stop_commander'
    run = Run(out, '--real-time-factor', '2')
    observer = Observer(run.env, 'stop_observer')
    observer.subscribe('diagnostics', DiagnosticArray, depth=100)
    print(f'\nSIGSTOP control_profiles at 10 s simulated, SIGCONT 5 s later (load {load()})')
    try:
        def at_10() -> bool:
            observer.executor.spin_once(timeout_sec=0.05)
            return run.sim_s() >= 10.0 and 'control_profiles' in run.nodes
        if not run.wait_for(at_10, 180):
            print(f'  the run did not reach 10 s: {run.said()}')
            run.finish(5)
            return
        pid = run.nodes['control_profiles']
        os.kill(pid, signal.SIGSTOP)
        stopped = time.monotonic()
        first = len(observer.messages['diagnostics'])
        while time.monotonic() - stopped < 5.0:
            observer.executor.spin_once(timeout_sec=0.05)
        os.kill(pid, signal.SIGCONT)
        during = [m.status[0] for _, m in observer.messages['diagnostics'][first:]
                  if m.status and m.status[0].name == 'crane_dynamics']
        sims = sorted({diag_values(m)['sim_time_s'] for _, m in
                       observer.messages['diagnostics'][first:] if m.status and
                       m.status[0].name == 'crane_dynamics'})
        code = run.finish(300)
    finally:
        observer.close()
    worst = max(during, key=lambda st: st.level[0], default=None)
    print(f'  while stopped: the crane published {len(during)} diagnostics, sim_time_s '
          f'{", ".join(sims[:3]) or "-"}{" ..." if len(sims) > 3 else ""}; worst level '
          f'{worst.level[0] if worst else "-"}: '
          f'{worst.message[:160] if worst else "(none)"}')
    report_run(run, code, stopped, out / 'bag')


FLOODER = r"""
import math, sys, time
import rclpy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from crane_sim.nodes._ros import TOPIC_QOS
rclpy.init()
node = rclpy.create_node('flooder')
pub = node.create_publisher(JointState, 'crane/command', TOPIC_QOS)
J = ['slew', 'luff_cylinder', 'telescope', 'winch']
bad = [JointState(name=J, velocity=[math.nan] * 4), JointState(name=J, velocity=[math.inf] * 4),
       JointState(name=['nope'] * 4, velocity=[0.1] * 4), JointState(name=J, velocity=[0.1]),
       JointState(name=J), JointState(name=J * 2, velocity=[0.1] * 8),
       JointState(name=J, velocity=[1e6] * 4), JointState(name=J, velocity=[-1e308] * 4)]
raw = [serialize_message(m) for m in bad]
end = time.monotonic() + 60
while pub.get_subscription_count() == 0 and time.monotonic() < end:
    time.sleep(0.01)
print('READY', flush=True)
sys.stdin.readline()
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
start = time.perf_counter()
sent = 0
while (now := time.perf_counter() - start) < seconds:
    due = int(now * rate)
    while sent < due:
        pub.publish(raw[sent % len(raw)])
        sent += 1
    time.sleep(0.0005)
print(f'SENT {sent} {time.perf_counter() - start:.3f}', flush=True)
"""


def fault_flood(folder: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from ros_helpers import Observer, diag_values
    from rosgraph_msgs.msg import Clock
    domain, lock = _claim_domain()
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1'}
    print(f'\nflood: 5,000 malformed commands/s for 10 s at a crane paced at real time '
          f'(50 Hz, not lockstep; load {load()})')
    log = (folder / 'flood_crane.log').open('w')
    crane = subprocess.Popen([sys.executable, '-m', 'crane_sim.nodes.dynamics', '--ros-args',
                              '--params-file', str(PAPER), '-p', 'real_time_factor:=1.0'],
                             env=env, stdout=log, stderr=subprocess.STDOUT)
    flooder = subprocess.Popen([sys.executable, '-c', FLOODER, '5000', '10'], env=env,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    observer = Observer(env, 'flood_observer')
    try:
        observer.subscribe('clock', Clock, depth=1000)
        observer.subscribe('diagnostics', DiagnosticArray, depth=100)
        observer.spin_until(lambda: len(observer.messages['clock']) > 50, 120, 'the crane')
        assert flooder.stdout is not None and flooder.stdin is not None
        ready = flooder.stdout.readline().strip()
        phases: dict[str, tuple[float, float]] = {}
        samples: list[tuple[float, float]] = []

        def phase(name: str, seconds: float) -> None:
            start = time.perf_counter()
            while time.perf_counter() - start < seconds:
                observer.executor.spin_once(timeout_sec=0.05)
                mb = rss_mb(crane.pid)
                if mb is not None:
                    samples.append((time.perf_counter(), mb))
            phases[name] = (start, time.perf_counter())
        phase('before', 5.0)
        flooder.stdin.write('go\n')
        flooder.stdin.flush()
        phase('flood', 10.0)
        sent = flooder.stdout.readline().split()
        phase('after', 5.0)
        print(f'  flooder: {ready}; sent {sent[1]} messages in {sent[2]} s '
              f'({int(sent[1]) / float(sent[2]):.0f} msg/s)')
        for name, (start, end) in phases.items():
            steps = sum(1 for t, _ in observer.messages['clock'] if start <= t < end)
            mem = [mb for t, mb in samples if start <= t < end]
            print(f'  {name:6s}: {steps / (end - start):6.2f} steps/s (target 50.00), RSS '
                  f'{min(mem):.1f} to {max(mem):.1f} MB')
        values = diag_values(observer.last('diagnostics'))
        print(f'  crane: {"alive" if crane.poll() is None else f"exited {crane.returncode}"}; '
              f'commands_received {values.get("commands_received")}, rejected '
              f'{values.get("commands_rejected")}; status: '
              f'{observer.last("diagnostics").status[0].message[:150]}')
    finally:
        observer.close()
        for proc in (flooder, crane):
            stop_process(proc)
        log.close()
        lock.close()


def fault_disk(folder: Path) -> None:
    disk = folder / 'disk'
    disk.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=1m', 'tmpfs', str(disk)],
                             capture_output=True, text=True)
    print(f'\nthe recorder on a full disk: the run folder on a 1 MiB tmpfs (load {load()})')
    if mounted.returncode != 0:
        print(f'  cannot mount a tmpfs here: {mounted.stderr.strip()}')
        return
    try:
        out = disk / 'run'
        run = Run(out, '--real-time-factor', '2', said=folder / 'disk_run.stderr')
        started = time.monotonic()
        code = run.finish(300)
        print(f'  (the disk: {subprocess.run(["df", "-k", str(disk)], capture_output=True, text=True).stdout.splitlines()[-1]})')  # noqa: E501
        report_run(run, code, started, out / 'bag')
    finally:
        subprocess.run(['umount', '-l', str(disk)], check=False)


HOUR = """/**/control_profiles:
  ros__parameters:
    cycle_duration_s: 3600.0
    executor: {executor}
/**/crane_dynamics:
  ros__parameters:
    executor: {executor}
"""


def fault_hour(folder: Path, executor: str = 'single_threaded') -> None:
    """The paced hour, its crane and control_profiles on executor (docs/ros.md)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from ros_helpers import Observer, diag_values
    extra = folder / 'hour.yaml'
    extra.write_text(HOUR.format(executor=executor))
    out = folder / 'hour'
    print(f'\none simulated hour at real-time factor 10, recorded, executor {executor} '
          f'(load at start {load()})')
    run = Run(out, '--real-time-factor', '10', params=[PAPER, extra])
    observer = Observer(run.env, 'hour_observer')
    observer.subscribe('diagnostics', DiagnosticArray, depth=100)
    memory: dict[str, list[tuple[float, float]]] = {}
    loads = [load()]
    stop = threading.Event()

    def sample() -> None:
        while not stop.wait(5.0):
            for name, pid in run.nodes.items():
                mb = rss_mb(pid)
                if mb is not None:
                    memory.setdefault(name, []).append((time.monotonic(), mb))
            if len(memory.get('crane_dynamics', [])) % 12 == 0:
                loads.append(load())
    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        # crane-sim run's own timeout ends it (ten times the cycle at its factor, and 120 s)
        while run.proc.poll() is None:
            run.watch()
            observer.executor.spin_once(timeout_sec=0.1)
    finally:
        stop.set()
        code = run.finish(60)
        observer.close()
    crane = [(t, msg) for t, msg in observer.messages['diagnostics']
             if msg.status and msg.status[0].name == 'crane_dynamics']
    timed = [(t, float(diag_values(m)['sim_time_s'])) for t, m in crane
             if 'sim_time_s' in diag_values(m)]
    steady = [(t, s) for t, s in timed if 60.0 <= s <= 3590.0]
    print(f'  crane-sim run: exit {code}; it said:')
    for line in run.said(4):
        print(f'    | {line}')
    if len(steady) > 2:
        (t0, s0), (t1, s1) = steady[0], steady[-1]
        factor = (s1 - s0) / (t1 - t0)
        print(f'  rate: {s1 - s0:.1f} s simulated in {t1 - t0:.2f} s wall (60 s to 3590 s): '
              f'factor {factor:.5f}, {100 * (factor / 10 - 1):+.3f} % of 10')
        worst = max(abs((b[1] - a[1]) / (b[0] - a[0]) / 10 - 1) for a, b in
                    zip(steady[::60], steady[60::60]))
        print(f'  worst 60-s-simulated window: {100 * worst:.2f} % off 10')
    for name, points in sorted(memory.items()):
        later = [mb for t, mb in points if t - run.started > 30.0]
        if later:
            tenth = max(1, len(later) // 10)
            first, last = sum(later[:tenth]) / tenth, sum(later[-tenth:]) / tenth
            print(f'  {name}: RSS {min(later):.1f} to {max(later):.1f} MB after the first 30 s '
                  f'(first tenth {first:.1f}, last tenth {last:.1f}: {last - first:+.2f} MB)')
    counts = {}
    gaps = 0
    bag = out / 'bag'
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as stream:
            stamps = []
            for _, channel, message in make_reader(stream).iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                if channel.topic == '/joint_states':
                    stamps.append(joint_stamp_ns(message.data))
        stamps.sort()
        gaps += sum(1 for a, b in zip(stamps, stamps[1:]) if b - a != 20_000_000)
    print(f'  bag (mcap reader): joint_states {counts.get("/joint_states")}, load/odom '
          f'{counts.get("/load/odom")}, clock {counts.get("/clock")} messages; '
          f'{gaps} joint_states stamps not 20 ms after the one before (expected 180001, 0)')
    print(f'  load average during the run (every minute): {" | ".join(loads)}')


FAULTS = {'kill': fault_kill, 'stop': fault_stop, 'flood': fault_flood, 'disk': fault_disk,
          'hour': fault_hour}


def main() -> None:
    options = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    options.add_argument('--only', default='kill,stop,flood,disk',
                         help='comma-separated faults (default all but hour): '
                         + ', '.join(FAULTS))
    options.add_argument('--keep', type=Path, help='folder for the runs (default: a temp one)')
    options.add_argument('--executor', choices=('single_threaded', 'events'),
                         default='single_threaded',
                         help="the hour's crane and control_profiles executor (docs/ros.md)")
    args = options.parse_args()
    folder = args.keep or Path(tempfile.mkdtemp(prefix='live_faults_'))
    folder.mkdir(parents=True, exist_ok=True)
    print(f'runs in {folder}; load average {load()}')
    for name in (n.strip() for n in args.only.split(',')):
        if name == 'hour':
            fault_hour(folder, args.executor)
        else:
            FAULTS[name](folder)


if __name__ == '__main__':
    main()
