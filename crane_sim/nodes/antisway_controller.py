"""antisway_controller: a controller of crane_sim.control in the loop through ROS.

A commander like control_profiles: it publishes crane/command, lockstep with the crane. It
measures from the crane's topics (joint_states, load/sway, load/sway_rate, load/hook): once it
holds all four stamped t_k, it gives the controller the Measurement of t_k (through the sensors'
noise and delay of its parameters, as offline) and publishes the command stamped
t_k + 1 / rate_hz that holds the rates the controller returned. The reference motion is
control_profiles' duty cycle (shaped by its shaper), read with the crane from the crane_dynamics
and control_profiles sections of the same params files, so the node and an offline run
(crane-sim simulate --commander NAME) compute the same commands from the same numbers. A clock
repeated with the time of the last measurement (a lockstep crane waiting for its command) is
answered again with the same command. A controller that raises, or returns NaN or a rate beyond
its max_rate.* limit, is not obeyed: the node holds (publishes no more commands, so a lockstep
crane waits) and reports ERROR on diagnostics, naming the controller and what it returned
(repeated every wall second while it holds).
One commander at a time: if another node publishes crane/command (at the first command, and
once a simulated second after), the node stops, naming it.

Run: python -m crane_sim.nodes.antisway_controller --ros-args --params-file config/benchmarks/
antisway_demo.yaml [-p controller:=feedback]
"""
from __future__ import annotations

import traceback
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from crane_sim import contract
from crane_sim.control.interface import ControllerError, build_controller, checked_command
from crane_sim.control.loop import control_setup, controller_specs
from crane_sim.control.measurement import (
    CONTROLLER_NODE,
    Measurement,
    Sensors,
    SensorSettings,
)
from crane_sim.model import schema
from crane_sim.model.scenario import load_scenario
from crane_sim.model.schema import ACTUATORS
from crane_sim.nodes import _ros, conversions
from crane_sim.nodes.serialized import Template
from crane_sim.timebase import NS

TOPICS = {'joint_states': JointState, 'load/sway': Vector3Stamped,
          'load/sway_rate': Vector3Stamped, 'load/hook': PointStamped}
"""What the controller measures, by topic."""
FAILURE_REPEAT_S = 1.0
"""Period of the ERROR status repeated while the node holds after a failure, wall s."""


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * NS + int(msg.header.stamp.nanosec)


def _vector(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


class AntiswayController(Node):
    """The antisway_controller node (see the module docstring).

    Raises:
        ParameterError: a bad parameter, params files without the crane's or the duty cycle's
            sections, or a controller that cannot be built.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(CONTROLLER_NODE, **kwargs)
        # The controller named by the overrides may declare parameters of its own (NAME.PARAM).
        named = _ros._override(self, 'controller')
        specs = controller_specs({} if named is None else {'controller': named})
        _ros.declare(self, specs)
        if 'use_sim_time' not in _ros._overrides(self):
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        flat = _ros.read(self, specs)
        settings = schema.resolve(specs, flat, CONTROLLER_NODE)
        scenario = load_scenario(_ros.params_files(_ros.argv()))
        self.setup = control_setup(scenario, settings)
        self.name = settings.text('controller')
        self.controller = build_controller(self.name, self.setup)
        self.sensors = Sensors(SensorSettings.from_values(settings))
        self._waits = settings.integer('wait_for_subscribers')
        self._latest: dict[str, dict[int, Any]] = {t: {} for t in TOPICS}
        self._last_ns = -1
        self._last_clock_ns = -1
        self._last_command: dict[str, Any] | None = None
        self._commands = 0
        self.failure: str | None = None
        self._pub = self.create_publisher(JointState, contract.COMMAND.name, _ros.TOPIC_QOS)
        self._diag = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS.name,
                                           _ros.TOPIC_QOS)
        self._template: Template | None = None
        for topic, kind in TOPICS.items():
            self.create_subscription(kind, topic, lambda m, t=topic: self._on_state(t, m),
                                     _ros.TOPIC_QOS)
        self.create_subscription(Clock, contract.CLOCK.name, self._on_clock, _ros.TOPIC_QOS)
        self.get_logger().info(
            f'controller {self.name}, period {self.setup.period_s:g} s, reference of '
            f"{self.setup.cycle.duration_s:g} s; waiting for the crane's state")

    def _on_state(self, topic: str, msg: Any) -> None:
        t = _stamp(msg)
        self._latest[topic][t] = msg
        self._try(t)

    def _try(self, t: int) -> None:
        """Command from the measurements stamped t, once all have arrived (and, with
        wait_for_subscribers, once that many subscriptions hear the commands)."""
        if t <= self._last_ns or not all(t in held for held in self._latest.values()):
            return
        if self._pub.get_subscription_count() < self._waits:
            return     # a lockstep crane repeats its clock: tried again then
        messages = {k: held.pop(t) for k, held in self._latest.items()}
        for held in self._latest.values():   # older stamps are never needed again
            for old in [s for s in held if s < t]:
                del held[old]
        self._control(t, messages)

    def _on_clock(self, msg: Clock) -> None:
        t = int(msg.clock.sec) * NS + int(msg.clock.nanosec)
        back = t < self._last_clock_ns    # the clock's own order (not the state's: topics
        self._last_clock_ns = t           # arrive in no order between them)
        if back:
            self.get_logger().info(f'clock went back to {t / NS:.3f} s: the controller starts '
                                   'again')
            self._last_ns, self._last_command = -1, None
            self.controller = build_controller(self.name, self.setup)
            self.sensors = Sensors(self.sensors.settings)
        if t == self._last_ns and self._last_command is not None and self.failure is None:
            self._send(self._last_command)
        else:
            self._try(t)

    def _control(self, t: int, messages: dict[str, Any]) -> None:
        if self.failure is not None:
            return
        joints = messages['joint_states']
        index = {name: i for i, name in enumerate(joints.name)}
        step = self.setup.period_ns
        exact = Measurement(
            t, step, np.array([joints.position[index[a]] for a in ACTUATORS], dtype=float),
            np.array([joints.velocity[index[a]] for a in ACTUATORS], dtype=float),
            _vector(messages['load/sway'].vector), _vector(messages['load/sway_rate'].vector),
            _vector(messages['load/hook'].point), self.setup.reference(t),
            self.setup.reference(t + step))
        self._last_ns = t
        try:
            rates = checked_command(self.name, self.controller, self.sensors(exact),
                                    self.setup.max_rates)
        except ControllerError as err:
            self.failure = f'{err}; holding: no more commands'
            self.get_logger().error(self.failure)
            # The controller's own frames, for whoever reads the node's log.
            self.get_logger().error(''.join(traceback.format_exception(err)).rstrip())
            report = conversions.build(DiagnosticArray, {
                'header': {'stamp': contract.stamp(t), 'frame_id': ''},
                'status': [{'level': contract.DIAGNOSTIC_ERROR, 'name': CONTROLLER_NODE,
                            'message': self.failure, 'hardware_id': 'crane_sim',
                            'values': []}]})
            self._diag.publish(report)
            # Repeated every wall second (as diagnostic_updater does), so a subscriber that
            # discovers the node later, or the held crane's, still hears why.
            self.create_timer(FAILURE_REPEAT_S, lambda: self._diag.publish(report),
                              clock=RosClock(clock_type=ClockType.STEADY_TIME))
            return
        if self._commands % max(1, round(NS / step)) == 0:
            _ros.check_single_commander(self, contract.COMMAND.name)
        self._commands += 1
        self._last_command = contract.command(t + step, rates)
        self._send(self._last_command)

    def _send(self, fields: dict[str, Any]) -> None:
        if self._template is None:
            self._template = Template(JointState, fields)
        self._pub.publish(self._template.serialize(fields))


def main(args: list[str] | None = None) -> int:
    """Run antisway_controller (python -m crane_sim.nodes.antisway_controller --ros-args ...)."""
    parameters = ('parameters (tabled with their meaning in docs/interface.md#parameters; the '
                  "crane's and the duty cycle's come from the crane_dynamics and "
                  'control_profiles sections of the same params files):\n'
                  + _ros.spec_lines(schema.ANTISWAY_CONTROLLER))
    return _ros.run_main(AntiswayController, args,
                         help_text=_ros.usage('antisway_controller', __doc__ or '', parameters))


if __name__ == '__main__':
    raise SystemExit(main())
