"""control_profiles: publishes the trapezoid actuator commands of a duty cycle on crane/command.

A feed-forward trajectory generator on simulation time. It ticks on the crane's `clock` topic
(relative, so it follows the crane's namespace) at rate_hz: the cycle starts at the first clock
message it receives, at t_0, and on the tick t_k = t_0 + k / rate_hz it publishes the command
stamped t_k + 1 / rate_hz that holds the actuator rates v(t_k + 1 / rate_hz) of the cycle
(crane_sim.model.profiles.actuator_state): a command holds the rates AT its stamp, and the
dynamics node ramps to it across the step that ends there (docs/ros.md). After the cycle it
commands zero; with repeat it starts the cycle again (with return_to_start the cycle ends with
a return leg to where it started, so that it can repeat). With the parameter shaper (zv, zvd,
ei, zvd2) every pulse is convolved with an input shaper tuned to the load's sway at the start
of its move (crane_sim.model.shaping: the cycle offline runs integrate). At start the whole
(shaped) motion is checked against the crane's position, rate and acceleration limits, read
from the crane_dynamics section of the same params files: an infeasible cycle (with repeat: in
any repetition) is refused. When the clock jumps back (the crane was reset) the cycle starts
again from that time. With wait_for_subscribers the cycle starts only once that many
subscriptions have matched crane/command (crane-sim run: the crane and the recorder, so the bag
holds the first command).
A clock message repeated with the same time (a lockstep crane waiting for its command) is
answered again with the same command. With commands_ahead N it sends each command N ticks
earlier (the first tick sends the next N + 1), so a lockstep crane holds it before it asks
(docs/ros.md, "Command semantics"); the stamps and rates are those of N = 0. With executor it
is served by the executor named (crane_sim.nodes._ros.make_executor).

Run: python -m crane_sim.nodes.control_profiles --ros-args --params-file config/paper_cycle.yaml
"""
from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from crane_sim import contract
from crane_sim.errors import ParameterError
from crane_sim.model import schema
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import actuator_state, check_cycle_limits
from crane_sim.model.schema import CONTROL_NODE, DYNAMICS_NODE
from crane_sim.model.shaping import commanded_cycle
from crane_sim.nodes import _ros
from crane_sim.nodes.serialized import Template
from crane_sim.params_file import node_parameters, read_params_files, section_matches
from crane_sim.timebase import NS, stamp_ns


def crane_parameters(files: list[str]) -> dict[str, Any] | None:
    """The crane_dynamics parameters of the params files (None: no section for it)."""
    sections = read_params_files(files)
    if not any(section_matches(key, DYNAMICS_NODE) for key in sections):
        return None
    return node_parameters(sections, DYNAMICS_NODE)


def checked_cycle(flat: dict[str, Any], crane: dict[str, Any] | None) -> DutyCycle:
    """The duty cycle of control_profiles parameters, shaped by its shaper (the one
    implementation offline runs use, shaping.commanded_cycle), checked against the crane's
    position, rate and acceleration limits (with repeat: in every repetition) when its
    parameters are known.

    Raises:
        ParameterError: as shaping.commanded_cycle and profiles.check_cycle_limits.
    """
    dynamics = DynamicsParams.from_parameters(crane) if crane is not None else None
    cycle = commanded_cycle(flat, dynamics)
    if dynamics is not None:
        check_cycle_limits(dynamics, cycle, schema.max_rates(crane), schema.max_accels(crane))
    return cycle


class ControlProfiles(Node):
    """The control_profiles node (see the module docstring).

    Raises:
        ParameterError: a parameter is of the wrong type, unknown, or out of range, or the
            pulses do not fit (unequal lists, a pulse shorter than its ramps, past the cycle),
            or the cycle drives the crane (its crane_dynamics section in the same params
            files) past a position, rate or acceleration limit, with repeat in any
            repetition.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(CONTROL_NODE, **kwargs)
        _ros.declare(self, schema.CONTROL_PROFILES)
        if 'use_sim_time' not in _ros._overrides(self):
            # The contract: every node but the crane runs on simulation time.
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        self._flat = _ros.read(self, schema.CONTROL_PROFILES)
        self._crane = crane_parameters(_ros.params_files(_ros.argv()))
        self.cycle = checked_cycle(self._flat, self._crane)   # commands_ahead, executor too
        self._executor = _ros.make_executor(self, self._flat['executor'])
        self._origin_ns: int | None = None
        self._last_tick = -1
        self._last_clock_ns = -1
        self.commands_published = 0
        self._pub = self.create_publisher(JointState, contract.COMMAND.name, _ros.TOPIC_QOS)
        self._template: Template | None = None
        self.create_subscription(Clock, contract.CLOCK.name, self._on_clock, _ros.TOPIC_QOS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        pulses = sum(len(p) for p in self.cycle.pulses)
        checked = ('checked against the crane limits' if self._crane is not None else
                   'not checked against the crane limits (no crane_dynamics section in the '
                   'params files)')
        self.get_logger().info(
            f'duty cycle of {self.cycle.duration_s:g} s (return leg {self.cycle.return_leg_s:g}'
            f' s), {pulses} pulses, shaper {self._flat["shaper"]}, {self.cycle.rate_hz:g} Hz, '
            f'repeat {self.cycle.repeat}, '
            f'{checked}; waiting for the clock')

    @property
    def period_ns(self) -> int:
        """Command period, ns."""
        return int(round(NS / self.cycle.rate_hz))

    def cycle_time_ns(self, since_start_ns: int) -> int:
        """Time into the duty cycle (ns) of a time since the cycle started (ns)."""
        duration = int(round(self.cycle.duration_s * NS))
        if self.cycle.repeat:
            return since_start_ns % duration
        return since_start_ns

    def _on_clock(self, msg: Clock) -> None:
        t = stamp_ns(msg.clock)
        if (self._origin_ns is None
                and self._pub.get_subscription_count() < self._flat['wait_for_subscribers']):
            return   # a lockstep crane repeats its clock until the cycle starts
        if self._origin_ns is None or t < self._last_clock_ns:
            if self._origin_ns is not None:
                self.get_logger().info(f'clock went back to {t / NS:.3f} s: cycle restarts')
            self._origin_ns, self._last_tick = t, -1
        repeated = t == self._last_clock_ns
        self._last_clock_ns = t
        tick = (t - self._origin_ns) // self.period_ns
        if tick > self._last_tick or repeated:
            # The command for the next tick, and commands_ahead more: those not sent yet (a
            # repeated clock: all again, the crane has lost or not yet taken one).
            ahead = self._flat['commands_ahead']
            first = tick + 1 if repeated else max(tick + 1, self._last_tick + 2 + ahead)
            if self._last_tick < 0 or tick > self._last_tick + 1:
                first = tick + 1   # a start, a restart, or ticks missed
            self._last_tick = tick
            for k in range(first, tick + 2 + ahead):
                self.publish_command(self._origin_ns + k * self.period_ns)

    def publish_command(self, stamp_ns: int) -> None:
        """Publish the command stamped stamp_ns: the cycle's rates at that time."""
        tau = self.cycle_time_ns(stamp_ns - (self._origin_ns or 0))
        _, rates, _ = actuator_state(self.cycle, (0.0, 0.0, 0.0, 0.0), tau / NS)
        fields = contract.command(stamp_ns, rates)
        if self._template is None:
            self._template = Template(JointState, fields)
        self._pub.publish(self._template.serialize(fields))
        self.commands_published += 1

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        fixed = _ros.refuse_fixed(params)
        if fixed:
            return SetParametersResult(successful=False, reason=fixed)
        flat = _ros.candidate(self._flat, [p for p in params if p.name != 'use_sim_time'])
        try:
            cycle = checked_cycle(flat, self._crane)   # the check the same values get at start
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        except Exception as err:  # noqa: BLE001 - a value no check foresaw: refuse, stay up
            names = ', '.join(sorted(p.name for p in params))
            return SetParametersResult(successful=False, reason=(
                f'{names}: refused: {type(err).__name__}: {err}'))
        self._flat, self.cycle = flat, cycle
        return SetParametersResult(successful=True)


def main(args: list[str] | None = None) -> int:
    """Run control_profiles (python -m crane_sim.nodes.control_profiles --ros-args ...)."""
    parameters = ('parameters (tabled with their meaning in docs/interface.md#parameters):\n'
                  + _ros.spec_lines(schema.CONTROL_PROFILES))
    return _ros.run_main(ControlProfiles, args, spin=_ros.spin,
                         help_text=_ros.usage('control_profiles', __doc__ or '', parameters))


if __name__ == '__main__':
    raise SystemExit(main())
