"""Helpers (not fixtures) of the node tests: child processes and an observer node.

Every child runs with the environment of the `ros_env` fixture (its own ROS_DOMAIN_ID, DDS on
loopback); the observer joins the same domain through its own rclpy Context. Waits are on
conditions with generous deadlines, never fixed sleeps.
"""
from __future__ import annotations

import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from crane_sim.launcher import stop_process

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config'
PAPER = CONFIG / 'paper_cycle.yaml'

SHORT_CYCLE = """/**/control_profiles:
  ros__parameters:
    cycle_duration_s: 4.0
    slew: {start_s: [0.0], stop_s: [2.0], peak_velocity: [0.2]}
    luff_cylinder: {start_s: [1.0], stop_s: [3.0], peak_velocity: [0.04]}
    telescope: {start_s: [2.0], stop_s: [4.0], peak_velocity: [0.1]}
    winch: {start_s: [2.0], stop_s: [4.0], peak_velocity: [0.1]}
"""
"""Four seconds of all four motions: the duty cycle of the quick runs through the graph."""


def short_cycle(tmp_path: Path) -> list[Path]:
    """Params files of the paper's crane on SHORT_CYCLE (written into tmp_path)."""
    extra = tmp_path / 'short.yaml'
    extra.write_text(SHORT_CYCLE)
    return [PAPER, extra]


DEADLINE_S = 60.0
NS = 1_000_000_000


class Child:
    """A node in a process of its own; stdout and stderr go to files (no pipe to fill)."""

    def __init__(self, argv: list[str], env: dict[str, str], folder: Path, name: str) -> None:
        self.out_path = folder / f'{name}.out'
        self.err_path = folder / f'{name}.err'
        self._out = self.out_path.open('w')
        self._err = self.err_path.open('w')
        self.proc = subprocess.Popen(argv, env=env, stdout=self._out, stderr=self._err,
                                     cwd=REPO)

    @property
    def stderr(self) -> str:
        return self.err_path.read_text()

    @property
    def output(self) -> str:
        """stdout and stderr (rclpy logs to stderr)."""
        return self.out_path.read_text() + self.err_path.read_text()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait(self, timeout: float = DEADLINE_S) -> int:
        return self.proc.wait(timeout)

    def stop(self) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL, as crane-sim run stops its children."""
        code = stop_process(self.proc)
        self._out.close()
        self._err.close()
        return code


def node_argv(module: str, *ros_args: str) -> list[str]:
    """python -m crane_sim.nodes.MODULE --ros-args ROS_ARGS."""
    return [sys.executable, '-m', f'crane_sim.nodes.{module}', '--ros-args', *ros_args]


class Children:
    """Children started in a test, all stopped in its finally (a context manager)."""

    def __init__(self, env: dict[str, str], folder: Path) -> None:
        self.env, self.folder = env, folder
        self.children: list[Child] = []

    def start(self, name: str, argv: list[str]) -> Child:
        child = Child(argv, self.env, self.folder, f'{name}{len(self.children)}')
        self.children.append(child)
        return child

    def __enter__(self) -> Children:
        return self

    def __exit__(self, *exc: object) -> None:
        for child in reversed(self.children):
            child.stop()


class Observer:
    """An rclpy node in the test process, in the children's domain, that records messages."""

    def __init__(self, env: dict[str, str], name: str = 'observer') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.messages: dict[str, list[tuple[float, Any]]] = defaultdict(list)

    def subscribe(self, topic: str, msg_class: type, depth: int = 1000) -> Any:
        """Keep every message of topic with its arrival time; returns the subscription."""
        def keep(msg: Any) -> None:
            self.messages[topic].append((time.perf_counter(), msg))
        return self.node.create_subscription(msg_class, topic, keep, depth)

    def spin_until(self, condition: Callable[[], Any], timeout: float = DEADLINE_S,
                   what: str = 'condition', children: list[Child] | None = None) -> Any:
        """Spin until condition() is truthy; fail with what (and the children's logs)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            value = condition()
            if value:
                return value
            self.executor.spin_once(timeout_sec=0.05)
            for child in children or []:
                if not child.alive():
                    raise AssertionError(f'{what}: a child exited ({child.proc.returncode}):\n'
                                         + child.output[-3000:])
        logs = ''.join(child.output[-3000:] for child in children or [])
        raise AssertionError(f'timed out after {timeout:g} s waiting for {what}\n{logs}')

    def call(self, srv_type: type, name: str, request: Any, timeout: float = DEADLINE_S) -> Any:
        """Call a service once it is available and return the response."""
        client = self.node.create_client(srv_type, name)
        self.spin_until(lambda: client.service_is_ready(), timeout, f'service {name}')
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f'response of {name}')
        self.node.destroy_client(client)
        return future.result()

    def last(self, topic: str) -> Any:
        return self.messages[topic][-1][1] if self.messages[topic] else None

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def stamp_ns(msg: Any) -> int:
    """Header stamp (or Clock time) of a message, ns."""
    stamp = msg.clock if hasattr(msg, 'clock') else msg.header.stamp
    return int(stamp.sec) * NS + int(stamp.nanosec)


def diag_values(msg: Any) -> dict[str, str]:
    """key -> value of the first status of a DiagnosticArray ({} for None)."""
    return {} if msg is None else {kv.key: kv.value for kv in msg.status[0].values}


def diag_level(msg: Any) -> int | None:
    """Level of the first status of a DiagnosticArray (None for None)."""
    return None if msg is None else msg.status[0].level[0]
