"""Generated goal streams against the trajectory controller in its own process beside a real
crane_dynamics (lockstep, paced): the harness of test_hostile_goals.py and
benchmarks/fuzz_goals.py (a helper, not a test module).

A stream is a seeded sequence of operations at up to 100 a second: goals (good ones, and ones
that fail their checks), preemption by the next goal, cancels at random moments, clients in a
process of their own killed (SIGKILL) while their goal runs, forward commands on
crane_velocity_controller/commands (good ones and ones beyond max_rate), and the crane paused
(~/pause) and reset (~/reset). What is checked afterwards (Report.problems):

- the controller process is alive;
- every goal accepted, ours or a killed client's, gets exactly one terminal result: ours by the
  result response, a killed client's by its terminal status on the action's status topic (a
  get_result client beside the ActionClient in one process would share its responses); on
  the status topic no goal is ever seen with two different terminal statuses, and the last
  one seen is the one its result gives;
- joint_states: positions within the crane's limits, |rate| within max_rate, and the rate's
  change between consecutive stamps within max_accel (see ACCEL_RTOL);
- the controller's resident memory (VmRSS of /proc/PID/status), sampled as goals go.
"""
from __future__ import annotations

import os
import random
import signal
import sys
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from action_msgs.msg import GoalStatus, GoalStatusArray
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import CONFIG, NS, Children, Observer, node_argv, stamp_ns
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectoryPoint

from crane_sim.runtime.trajectory import JOINTS

DEMO = CONFIG / 'antisway_demo.yaml'
CONTROLLER = CONFIG / 'trajectory_controller.yaml'
ACTION = '/crane_trajectory_controller/follow_joint_trajectory'
STATUS_TOPIC = f'{ACTION}/_action/status'
FORWARD = '/crane_velocity_controller/commands'
# The crane of antisway_demo.yaml: its limits and the schema's max_rate.* / max_accel.*.
Q0 = np.array([0.0, 1.3692771582990166, 2.0, 1.5])
Q_LOW = np.array([-np.inf, 1.20, 1.80, 0.30])
Q_HIGH = np.array([np.inf, 2.00, 3.20, 3.00])
MAX_RATE = np.array([0.5, 0.2, 0.5, 1.0])
MAX_ACCEL = np.array([1.0, 0.4, 1.0, 2.0])
STATE_INDEX = (0, 1, 3, 4)   # slew, luff_cylinder, telescope, winch in joint_states
POSITION_ATOL = 1e-9
"""Positions may touch a limit: the controller brakes onto it, the crane integrates the rates
in float64 (1e-9 m is a thousand times the rounding of a few thousand steps' sums)."""
RATE_RTOL = 1e-9
"""|rate| <= max_rate (1 + RATE_RTOL): the controller clips its rates to max_rate exactly; the
crane reports the rate it applied (its kinematic actuators follow the command), so only the
float64 round trip through the messages is left."""
ACCEL_RTOL = 1e-6
"""|dv / dt| <= max_accel (1 + ACCEL_RTOL) between consecutive joint_states: the controller
changes each rate by at most max_accel * period a tick, and a lockstep crane applies each tick's
command for its step only; dt is from the integer-ns stamps (exact), dv a difference of two
float64 rates of order 1 (rounding 1e-16, divided by dt = 0.02 s: 1e-14). 1e-6 leaves room for
the rates being summed through the controller's ramps, and is far below what a skipped ramp
would show (a factor of 2 or more). Pairs across a reset (the stamp goes back) are skipped:
the crane itself sets its rates to zero there."""
TERMINAL = {GoalStatus.STATUS_SUCCEEDED: 'SUCCEEDED', GoalStatus.STATUS_CANCELED: 'CANCELED',
            GoalStatus.STATUS_ABORTED: 'ABORTED'}

VANISHING_CLIENT = """
import sys, rclpy
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionClient
from trajectory_msgs.msg import JointTrajectoryPoint
rclpy.init()
node = rclpy.create_node('vanishing_client')
client = ActionClient(node, FollowJointTrajectory, sys.argv[1])
client.wait_for_server()
goal = FollowJointTrajectory.Goal()
goal.trajectory.joint_names = sys.argv[2].split(',')
p = JointTrajectoryPoint()
p.positions = [float(x) for x in sys.argv[3].split(',')]
p.velocities = [0.0] * 4
p.time_from_start.sec = int(sys.argv[4])
goal.trajectory.points = [p]
future = client.send_goal_async(goal)
rclpy.spin_until_future_complete(node, future)
handle = future.result()
print('accepted' if handle.accepted else 'rejected', bytes(handle.goal_id.uuid).hex(),
      flush=True)
while True:
    rclpy.spin_once(node, timeout_sec=1.0)
"""
"""A client in a process of its own: sends one goal, prints whether it was accepted and its
goal id, then spins until it is killed."""


def rss_kib(pid: int) -> int:
    """Resident memory of a process, KiB (VmRSS of /proc/PID/status)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    raise ValueError(f'no VmRSS in /proc/{pid}/status')


def point(q: Any, t_s: float, v: Any = None) -> JointTrajectoryPoint:
    p = JointTrajectoryPoint()
    p.positions = [float(x) for x in q]
    if v is not None:
        p.velocities = [float(x) for x in v]
    p.time_from_start.sec, p.time_from_start.nanosec = divmod(int(round(t_s * NS)), NS)
    return p


@dataclass
class Report:
    """What a stream did and what it broke."""

    seed: int
    sent: int = 0
    accepted: int = 0
    rejected: int = 0
    killed_clients: int = 0
    forward: int = 0
    pauses: int = 0
    resets: int = 0
    cancels: int = 0
    silent: int = 0      # invalid goals accepted
    codes: Counter = field(default_factory=Counter)      # terminal status name -> count
    error_codes: Counter = field(default_factory=Counter)   # result.error_code -> count
    rss_kib: list[tuple[int, int]] = field(default_factory=list)   # (goals sent, VmRSS)
    states: int = 0
    problems: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    def summary(self) -> str:
        return (f'seed {self.seed}: {self.sent} goals sent, {self.accepted} accepted, '
                f'{self.rejected} rejected, terminal {dict(self.codes)}, error codes '
                f'{dict(self.error_codes)}, {self.cancels} cancels, {self.killed_clients} '
                f'clients killed, {self.forward} forward commands, {self.pauses} pauses, '
                f'{self.resets} resets, {self.states} joint_states, memory '
                f'{self.rss_kib[0][1] if self.rss_kib else 0} -> '
                f'{self.rss_kib[-1][1] if self.rss_kib else 0} KiB, {self.wall_s:.0f} s')


class Graph:
    """crane_dynamics (lockstep, paced) and the controller, each in its own process, and an
    observer with the action client (a context manager)."""

    def __init__(self, env: dict[str, str], folder: Path, rtf: float = 2.0,
                 controller_args: tuple[str, ...] = ()) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.env, self.folder = env, folder
        self.kids = Children(env, folder)
        self.observer = Observer(env, 'hostile_client')
        obs = self.observer
        obs.subscribe('/joint_states', JointState, depth=100000)
        self.statuses: dict[bytes, list[int]] = defaultdict(list)   # goal id -> terminal seen
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        obs.node.create_subscription(GoalStatusArray, STATUS_TOPIC, self._on_status, qos)
        self.dyn = self.kids.start('dynamics', node_argv(
            'dynamics', '--params-file', str(DEMO), '-p', 'lockstep:=true',
            '-p', f'real_time_factor:={rtf}'))
        self.ctl = self.kids.start('controller', node_argv(
            'trajectory_controller', '--params-file', str(DEMO), '--params-file',
            str(CONTROLLER), *controller_args))
        self.children = [self.dyn, self.ctl]
        # Deep response queues: goals go out at up to 100 a second while this process spins
        # slowly (rclpy's depth 10 would drop responses beyond the last 10).
        deep = QoSProfile(depth=1000)
        self.client = ActionClient(obs.node, FollowJointTrajectory, ACTION,
                                   goal_service_qos_profile=deep,
                                   result_service_qos_profile=deep,
                                   cancel_service_qos_profile=deep,
                                   feedback_sub_qos_profile=QoSProfile(depth=10))
        self.forward = obs.node.create_publisher(Float64MultiArray, FORWARD, 100)
        self.pause = obs.node.create_client(SetBool, '/crane_dynamics/pause')
        self.reset = obs.node.create_client(Trigger, '/crane_dynamics/reset')
        obs.spin_until(lambda: (self.client.server_is_ready() and self.pause.service_is_ready()
                                and self.reset.service_is_ready()),
                       what='the action server and the crane services', children=self.children)
        obs.spin_until(lambda: obs.last('/joint_states') is not None,
                       what='the first joint_states', children=self.children)
        obs.spin_until(lambda: "the crane's joint_states arrive" in self.ctl.output,
                       what='the controller taking goals', children=self.children)

    def __enter__(self) -> Graph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.kids.__exit__(*exc)
        self.observer.close()

    def _on_status(self, msg: GoalStatusArray) -> None:
        for status in msg.status_list:
            if status.status in TERMINAL:
                seen = self.statuses[bytes(status.goal_info.goal_id.uuid)]
                if not seen or seen[-1] != status.status:
                    seen.append(status.status)

    def spin(self, wall_s: float) -> None:
        end = time.monotonic() + wall_s
        while True:
            self.observer.executor.spin_once(timeout_sec=max(0.0, min(0.01, end
                                                                      - time.monotonic())))
            if time.monotonic() >= end:
                return

    def clear_states(self) -> None:
        """Forget the joint_states received but the newest (a long run's memory)."""
        kept = self.observer.messages['/joint_states']
        del kept[:-1]

    def here(self) -> np.ndarray:
        msg = self.observer.last('/joint_states')
        return np.array([msg.position[i] for i in STATE_INDEX])


def random_goal(rng: random.Random, here: np.ndarray) -> tuple[FollowJointTrajectory.Goal, str]:
    """A goal from here: mostly good moves of 0.05 to 3 s, some that fail their checks."""
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = list(JOINTS)
    kind = rng.choices(['move', 'multi', 'fast', 'nan', 'order', 'beyond', 'names'],
                       [50, 15, 10, 5, 5, 10, 5])[0]
    span = (Q_HIGH - Q_LOW)
    span[0] = 2.0

    def target() -> np.ndarray:
        q = here + np.array([rng.uniform(-0.5, 0.5) * s * 0.3 for s in span])
        return np.clip(q, Q_LOW + 0.01, Q_HIGH - 0.01)
    if kind == 'move':
        goal.trajectory.points = [point(target(), rng.uniform(1.5, 4.0), [0.0] * 4)]
    elif kind == 'multi':
        times = np.cumsum([rng.uniform(1.0, 2.0) for _ in range(rng.randint(2, 6))])
        goal.trajectory.points = [point(target(), t) for t in times]
        goal.trajectory.points[-1].velocities = [0.0] * 4
    elif kind == 'fast':   # may ask for more than max_rate: rejected, or followed within it
        goal.trajectory.points = [point(target(), rng.uniform(0.05, 0.5), [0.0] * 4)]
    elif kind == 'nan':
        q = target()
        q[rng.randrange(4)] = rng.choice([np.nan, np.inf])
        goal.trajectory.points = [point(q, 1.0)]
    elif kind == 'order':
        goal.trajectory.points = [point(target(), 2.0), point(target(), 1.0)]
    elif kind == 'beyond':
        q = here.copy()
        i = rng.randrange(1, 4)
        q[i] = rng.choice([Q_LOW[i] - 0.2, Q_HIGH[i] + 0.2])
        goal.trajectory.points = [point(q, 10.0, [0.0] * 4)]
    else:
        goal.trajectory.joint_names = ['slew', 'luff_cylinder', 'jib', 'winch']
        goal.trajectory.points = [point(target(), 2.0, [0.0] * 4)]
    return goal, kind


def run_stream(graph: Graph, seed: int, goals: int, report: Report | None = None,
               kill_clients: int = 2, rss_every: int = 50) -> Report:
    """One generated stream of `goals` goals with the other operations between them."""
    rng = random.Random(seed)
    report = report or Report(seed)
    obs, started = graph.observer, time.monotonic()
    ours: list[tuple[Any, Any]] = []   # (goal handle, result future)
    pending: list[tuple[Any, str]] = []   # (goal response future, kind of goal)
    vanished: list[bytes] = []         # goal ids of killed clients' accepted goals
    paused = False
    kill_at = sorted(rng.sample(range(1, max(2, goals)), min(kill_clients, max(0, goals - 1))))
    report.rss_kib.append((report.sent, rss_kib(graph.ctl.proc.pid)))
    for n in range(goals):
        if n in kill_at:
            vanished += _vanishing_client(graph, rng, report)
        goal, kind = random_goal(rng, graph.here())
        pending.append((graph.client.send_goal_async(goal), kind))
        report.sent += 1
        # Between two goals: 0 to 0.3 s (a burst at 100 a second now and then), and maybe
        # a cancel, a forward command, a pause or a reset.
        graph.spin(rng.choice([0.01, 0.01, 0.02, 0.05, 0.1, 0.3]))
        for entry in [e for e in pending if e[0].done()]:
            pending.remove(entry)
            _answered(entry, ours, report)
        roll = rng.random()
        if roll < 0.15 and ours:
            handle, _ = rng.choice(ours[-5:])
            handle.cancel_goal_async()
            report.cancels += 1
        elif roll < 0.30:
            rates = [rng.uniform(-1.2, 1.2) * m for m in MAX_RATE]   # some beyond max_rate
            if rng.random() < 0.1:
                rates = rates[:rng.randrange(4)]                   # too few: refused
            graph.forward.publish(Float64MultiArray(data=rates))
            report.forward += 1
        elif roll < 0.33 or (paused and roll > 0.7):   # pauses of a few operations
            paused = not paused
            graph.pause.call_async(SetBool.Request(data=paused))
            report.pauses += 1
        elif roll < 0.35:
            graph.reset.call_async(Trigger.Request())
            report.resets += 1
        elif roll > 0.97 and not paused:   # now and then a goal left to end by itself
            obs.spin_until(lambda: all(f.done() for _, f in ours), timeout=30.0,
                           what=f'the running goal to end (seed {seed})',
                           children=graph.children)
        if report.sent % rss_every == 0:
            report.rss_kib.append((report.sent, rss_kib(graph.ctl.proc.pid)))
    if paused:
        graph.pause.call_async(SetBool.Request(data=False))
    obs.spin_until(lambda: all(f.done() for f, _ in pending), what='the goal responses',
                   children=graph.children)
    for entry in pending:
        _answered(entry, ours, report)
    for handle, _ in ours[-3:]:   # the last goals cancelled: the run ends sooner
        handle.cancel_goal_async()
    obs.spin_until(lambda: all(f.done() for _, f in ours), timeout=120.0,
                   what=f'the results of {len(ours)} accepted goals (seed {seed})',
                   children=graph.children)
    for handle, future in ours:
        response = future.result()
        report.codes[TERMINAL.get(response.status, f'status {response.status}')] += 1
        report.error_codes[response.result.error_code] += 1
        seen = graph.statuses.get(bytes(handle.goal_id.uuid), [])
        if len(set(seen)) > 1:
            report.problems.append(f'goal {bytes(handle.goal_id.uuid).hex()}: terminal '
                                   f'statuses {seen} on the status topic')
        code = response.result.error_code
        if (response.status == GoalStatus.STATUS_SUCCEEDED) != (code == 0) and (
                response.status != GoalStatus.STATUS_CANCELED):
            report.problems.append(f'goal {bytes(handle.goal_id.uuid).hex()}: status '
                                   f'{response.status} beside error_code {code}')
        if not response.result.error_string:
            report.problems.append(f'goal {bytes(handle.goal_id.uuid).hex()}: no error_string')
        if response.status not in TERMINAL:
            report.problems.append(f'goal {bytes(handle.goal_id.uuid).hex()}: result with '
                                   f'status {response.status}')
        elif seen and seen[-1] != response.status:
            report.problems.append(f'goal {bytes(handle.goal_id.uuid).hex()}: result '
                                   f'{response.status}, status topic {seen}')
    for uuid in vanished:
        obs.spin_until(lambda u=uuid: graph.statuses.get(u), timeout=120.0,
                       what=f"a terminal status of a killed client's goal {uuid.hex()}",
                       children=graph.children)
        seen = graph.statuses[uuid]
        if len(set(seen)) > 1:
            report.problems.append(f"killed client's goal {uuid.hex()}: terminal statuses "
                                   f'{seen} on the status topic')
        status = seen[-1]
        report.codes[TERMINAL.get(status, f'status {status}')] += 1
        report.accepted += 1
        if status not in TERMINAL:
            report.problems.append(f"killed client's goal {uuid.hex()}: status {status}")
    report.rss_kib.append((report.sent, rss_kib(graph.ctl.proc.pid)))
    if not graph.ctl.alive():
        report.problems.append(f'the controller exited ({graph.ctl.proc.returncode})')
    report.wall_s += time.monotonic() - started
    return report


INVALID_KINDS = frozenset({'nan', 'order', 'beyond', 'names'})
"""Goals random_goal makes that fail their checks: accepted, they are a silent acceptance."""


def _answered(entry: tuple[Any, str], ours: list[tuple[Any, Any]], report: Report) -> None:
    future, kind = entry
    handle = future.result()
    if handle.accepted:
        report.accepted += 1
        ours.append((handle, handle.get_result_async()))
        if kind in INVALID_KINDS:
            report.silent += 1
            report.problems.append(f'a goal of kind {kind} (invalid) was accepted')
    else:
        report.rejected += 1


def _vanishing_client(graph: Graph, rng: random.Random, report: Report) -> list[bytes]:
    """A client process sends a goal and is killed (SIGKILL) while it runs: its goal id if
    the goal was accepted."""
    target = np.clip(graph.here() + np.array([0.3, 0.05, 0.1, 0.2]) * rng.choice([-1, 1]),
                     Q_LOW + 0.01, Q_HIGH - 0.01)
    child = graph.kids.start('vanishing', [
        sys.executable, '-c', VANISHING_CLIENT, ACTION, ','.join(JOINTS),
        ','.join(repr(float(x)) for x in target), '4'])
    graph.observer.spin_until(lambda: child.output.split('\n')[0].startswith(
        ('accepted', 'rejected')) or not child.alive(), what="the vanishing client's goal",
        children=graph.children)
    words = child.output.split('\n')[0].split()
    graph.spin(rng.uniform(0.0, 1.0))   # killed at a random moment of its goal
    if child.alive():
        os.kill(child.proc.pid, signal.SIGKILL)
    else:
        report.problems.append(f'a vanishing client exited by itself: {child.output[-800:]}')
    child.stop()
    report.killed_clients += 1
    report.sent += 1
    if words and words[0] == 'accepted':
        return [bytes.fromhex(words[1])]
    report.rejected += 1
    return []


def check_joint_states(graph: Graph, report: Report) -> None:
    """Limits, max_rate and max_accel on every joint_states received (into report)."""
    msgs = [m for _, m in graph.observer.messages['/joint_states']]
    report.states = len(msgs)
    stamps = np.array([stamp_ns(m) for m in msgs])
    q = np.array([[m.position[i] for i in STATE_INDEX] for m in msgs])
    v = np.array([[m.velocity[i] for i in STATE_INDEX] for m in msgs])
    low = q < Q_LOW - POSITION_ATOL
    high = q > Q_HIGH + POSITION_ATOL
    if low.any() or high.any():
        k = int(np.argmax((low | high).any(axis=1)))
        report.problems.append(f'joints outside their limits at t = {stamps[k] / NS:.3f} s: '
                               f'{q[k].tolist()}')
    fast = np.abs(v) > MAX_RATE * (1 + RATE_RTOL)
    if fast.any():
        k = int(np.argmax(fast.any(axis=1)))
        report.problems.append(f'rates beyond max_rate at t = {stamps[k] / NS:.3f} s: '
                               f'{v[k].tolist()}')
    dt = np.diff(stamps) / NS
    forward = dt > 0   # a reset sends the stamp back; a repeated stamp is no step
    accel = np.abs(np.diff(v, axis=0)[forward]) / dt[forward, None]
    over = accel > MAX_ACCEL * (1 + ACCEL_RTOL)
    if over.any():
        k = int(np.flatnonzero(forward)[int(np.argmax(over.any(axis=1)))])
        report.problems.append(
            f'acceleration beyond max_accel between t = {stamps[k] / NS:.3f} and '
            f'{stamps[k + 1] / NS:.3f} s: {accel[np.argmax(over.any(axis=1))].tolist()} '
            f'(rates {v[k].tolist()} -> {v[k + 1].tolist()})')

