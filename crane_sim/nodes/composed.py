"""composed: crane_dynamics, its commander and the recorder in one process, one executor.

As a ROS component container loads composable nodes, `crane-sim run --composed` starts

    python -m crane_sim.nodes.composed [--ros-args GLOBAL --] NODE --ros-args ARGS -- NODE ...

where each NODE (dynamics, recorder, or a commander: control_profiles, trajectory_controller,
antisway_controller) takes the ROS arguments it takes as its own process (`python -m
crane_sim.nodes.NODE --ros-args ARGS`), and GLOBAL (a namespace's remaps) apply to every node.
The nodes are built in the order given; the crane's executor serves them all
(CraneDynamics.serve) and the crane's own loop runs it (CraneDynamics.run).

The recorder takes the crane's state topics, `clock` and /tf as the crane publishes them: the
CDR bytes of its templates and their simulation time (CraneDynamics.on_published,
Recorder.take_directly), with no subscription and so no executor wake-up; their log time is
their simulation time. The crane still publishes them, for every other subscriber. What the
other nodes publish (crane/command, diagnostics, robot_description) the recorder records
through subscriptions that the executor does not wait on (Recorder(polled=True): each wait
of the executor costs for every entity in it): the recorder takes what they received at each
publication of `clock`, at every flush and when it stops.

SIGINT and SIGTERM stop it cleanly, the bag finished. Exit code 0; 2 for a bad argument or
parameter; 1 if the recorder failed (its ERROR log line says why) or the crane tipped (one
line: crane_sim.errors.TippingError's message; the bag finished, up to the tipping step).
"""
from __future__ import annotations

import importlib
import signal
import sys
from typing import Any

from rclpy.node import Node

from crane_sim import contract
from crane_sim.errors import CraneSimError
from crane_sim.nodes import _ros

NODES = {
    'dynamics': 'CraneDynamics',
    'recorder': 'Recorder',
    'control_profiles': 'ControlProfiles',
    'trajectory_controller': 'TrajectoryController',
    'antisway_controller': 'AntiswayController',
}
"""The nodes a composition can hold: module under crane_sim.nodes -> node class."""
COMMANDERS = ('control_profiles', 'trajectory_controller', 'antisway_controller')


def parse(argv: list[str]) -> tuple[list[str], list[tuple[str, list[str]]]]:
    """The global ROS arguments and the nodes, each with its ROS arguments, of a command line
    (argv[0] left out).

    Raises:
        CraneSimError: an unknown node, no crane, two cranes, recorders or commanders.
    """
    shared: list[str] = []
    nodes: list[tuple[str, list[str]]] = []
    args = argv[1:]
    i = 0
    while i < len(args):
        if args[i] == '--ros-args':
            end = args.index('--', i) if '--' in args[i:] else len(args)
            (nodes[-1][1] if nodes else shared).extend(args[i:end])
            i = end + 1
            continue
        if args[i] not in NODES:
            raise CraneSimError(f'unknown node {args[i]!r}; allowed: {", ".join(NODES)}, each '
                                'followed by --ros-args ARGS --')
        nodes.append((args[i], []))
        i += 1
    names = [name for name, _ in nodes]
    commanders = [name for name in names if name in COMMANDERS]
    if names.count('dynamics') != 1 or names.count('recorder') > 1 or len(commanders) > 1:
        raise CraneSimError(f'nodes {", ".join(names) or "none"}: a composition holds one '
                            'dynamics, at most one recorder and at most one commander')
    return shared, nodes


class Composition:
    """The nodes of a command line (see parse), built in order, run by the crane's loop."""

    def __init__(self, program: str, nodes: list[tuple[str, list[str]]]) -> None:
        self._program = program
        self._plan = nodes
        self.nodes: list[Node] = []
        self.crane: Any = None
        self.recorder: Any = None
        self._takes: dict[str, Any] = {}
        self._clock = ''

    def make(self) -> Node:
        """Build every node (their parameters checked as in their own processes) and join
        the recorder to the crane; returns the crane. A node that cannot be built stops the
        others (the bag finished)."""
        try:
            for module, args in self._plan:
                node_class = getattr(importlib.import_module(f'crane_sim.nodes.{module}'),
                                     NODES[module])
                # What a node reads of its own command line (its params files), as if alone.
                _ros._ARGV[:] = [self._program, *args]
                # The recorder's subscriptions are taken at every step (_published), not
                # waited on: every wait of the one executor costs less.
                own = {'polled': True} if module == 'recorder' else {}
                node = node_class(cli_args=args, **own)
                self.nodes.append(node)
                if module == 'dynamics':
                    self.crane = node
                elif module == 'recorder':
                    self.recorder = node
        except BaseException:
            self.destroy()
            raise
        if self.recorder is not None:
            crane = self.crane
            topics = contract.STATE_TOPICS + contract.model_topics(crane.params) + (
                contract.CLOCK, contract.TF)
            published = {pub.topic_name for pub in crane.publishers}
            for topic in topics:
                name = crane.resolve_topic_name(topic.name)
                if name in published:
                    self._takes[name] = self.recorder.take_directly(name)
            self._clock = crane.resolve_topic_name(contract.CLOCK.name)
            crane.on_published = self._published
        return self.crane

    def _published(self, publisher: Any, cdr: bytes, time_ns: int) -> None:
        name = publisher.topic_name
        if name == self._clock:   # a step: what the others published since the last one
            self.recorder.take_waiting()
        if name not in self._takes:   # a topic of a model built by ~/reset
            self._takes[name] = self.recorder.take_directly(name)
        take = self._takes[name]
        if take is not None:
            take(cdr, time_ns)

    def run(self, crane: Any) -> None:
        """Serve every node from the crane's executor and run the crane's loop until
        shutdown (SIGINT, SIGTERM: the recorder, if any, stops between callbacks)."""
        for node in self.nodes:
            if node is not crane:
                crane.serve(node)
        if self.recorder is not None:
            signal.signal(signal.SIGINT, self.recorder.request_stop)
            signal.signal(signal.SIGTERM, self.recorder.request_stop)
        try:
            crane.run()
        finally:
            if self.recorder is not None:
                # What the crane published through its subscriptions last (a tipping's
                # diagnostics: the crane had them acknowledged) goes into the bag too.
                self.recorder.take_waiting()
            self.destroy()

    def destroy(self) -> None:
        """Destroy every node but the crane (run_main destroys it), the last built first."""
        for node in reversed(self.nodes):
            if node is not self.crane:
                node.destroy_node()
        self.nodes = [node for node in self.nodes if node is self.crane]


USAGE = ('usage: python -m crane_sim.nodes.composed [-h] [--ros-args GLOBAL --] NODE --ros-args '
         'ARGS [-- NODE --ros-args ARGS ...]\n'
         '   no ros2 run form: not a console script; `crane-sim run --composed` starts it\n'
         'parameters: none of its own; each NODE takes its own (python -m '
         'crane_sim.nodes.NODE --help lists them)\n\n')
"""The first lines of --help: how to run it, and where its nodes' parameters are listed."""


def main(args: list[str] | None = None) -> int:
    """Run a composition (python -m crane_sim.nodes.composed NODE --ros-args ... -- ...)."""
    argv = list(sys.argv if args is None else args)
    if any(arg in ('-h', '--help') for arg in _ros.plain_arguments(argv)):
        print(USAGE + __doc__, end='', flush=True)
        return 0
    try:
        shared, nodes = parse(argv)
    except CraneSimError as err:
        print(f'composed: {err}', file=sys.stderr, flush=True)
        return 2
    composition = Composition(argv[0], nodes)
    code = _ros.run_main(composition.make, [argv[0], *shared], spin=composition.run,
                         label='composed')
    recorder = composition.recorder
    return 1 if code == 0 and recorder is not None and recorder.failure else code


if __name__ == '__main__':
    raise SystemExit(main())
