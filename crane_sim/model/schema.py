"""Every parameter crane_sim reads, with its default, unit and allowed values.

The nodes declare their ROS parameters from these tables and the offline runs check YAML files
against them, so a name, a default or a range is written once, here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, TypeVar

from crane_sim.errors import ParameterError
from crane_sim.model.enums import Choice, InputShaper

ParamValue = bool | int | float | str | list[float] | list[int] | list[str]

E = TypeVar('E', bound=Choice)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: dotted ROS name, default, unit, and the values allowed.

    kind is one of 'bool', 'int', 'float', 'str', 'float_array', 'int_array', 'str_array'.
    low/high bound every element of numeric kinds; choices bound 'str'; length fixes an array's
    size (0: any size); or_zero allows 0 too, outside [low, high] (a value that switches a
    feature off, such as real_time_factor 0: free running).
    """

    name: str
    kind: str
    default: ParamValue
    unit: str
    description: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    choices: tuple[str, ...] = ()
    length: int = 0
    or_zero: bool = False

    def allowed(self) -> str:
        """Human-readable statement of the allowed values."""
        if self.choices:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        if self.kind in ('bool', 'str', 'str_array'):
            return f'a {self.kind}'
        lo = '(' if self.low_open else '['
        rng = f'{lo}{self.low:g}, {self.high:g}]'
        if self.or_zero:
            rng = f'{rng}, or 0'
        if self.kind.endswith('_array'):
            size = f'{self.length} ' if self.length else ''
            return f'a list of {size}numbers, each in {rng}'
        return f'a number in {rng}'

    def check(self, value: Any) -> ParamValue:
        """Return value converted to this parameter's kind, or raise ParameterError."""
        unit = f' {self.unit}' if self.unit else ''

        def fail(why: str) -> ParameterError:
            return ParameterError(
                f'parameter {self.name} = {value!r}{unit}: {why}; allowed: {self.allowed()}')

        if self.kind == 'bool':
            if not isinstance(value, bool):
                raise fail('not a bool')
            return value
        if self.kind == 'str':
            if not isinstance(value, str):
                raise fail('not a string')
            if self.choices and value not in self.choices:
                raise fail('unknown value')
            return value
        if self.kind == 'str_array':
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise fail('not a list of strings')
            return list(value)
        if self.kind in ('int', 'float'):
            return self._number(value, fail)
        if not isinstance(value, (list, tuple)):
            raise fail('not a list')
        if self.length and len(value) != self.length:
            raise fail(f'has {len(value)} elements')
        return [self._number(v, fail) for v in value]

    def _number(self, value: Any, fail: Any) -> float | int:
        integer = self.kind.startswith('int')
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail('not a number')
        if integer and not isinstance(value, int):
            raise fail('not an integer')
        if not math.isfinite(value):
            raise fail('not finite')
        if self.or_zero and value == 0:
            return 0 if integer else 0.0
        below = value <= self.low if self.low_open else value < self.low
        if below or value > self.high:
            raise fail('out of range')
        return int(value) if integer else float(value)


def _f(name: str, default: float, unit: str, description: str, low: float = -math.inf,
       high: float = math.inf, low_open: bool = False) -> ParamSpec:
    return ParamSpec(name, 'float', default, unit, description, low, high, low_open)


def _v(name: str, default: list[float], unit: str, description: str, low: float = -math.inf,
       high: float = math.inf, length: int = 0) -> ParamSpec:
    return ParamSpec(name, 'float_array', default, unit, description, low, high, length=length)


def _s(name: str, default: str, description: str, choices: tuple[str, ...]) -> ParamSpec:
    return ParamSpec(name, 'str', default, '', description, choices=choices)


DYNAMICS_NODE = 'crane_dynamics'
CONTROL_NODE = 'control_profiles'
ANTISWAY_NODE = 'antisway_controller'
"""Node name of the controller in the loop (crane_sim.nodes.antisway_controller)."""
TRAJECTORY_NODE = 'crane_trajectory_controller'
"""Node name of the trajectory controller (crane_sim.nodes.trajectory_controller)."""
NODES: tuple[str, ...] = (DYNAMICS_NODE, CONTROL_NODE, ANTISWAY_NODE, TRAJECTORY_NODE,
                          'recorder', 'replay')
"""The names of crane_sim's nodes, as params-file sections name them."""

MIN_RATE_HZ = 1e-3
"""Slowest rate of any node (Hz): one step per 1000 s; a step is stored in integer ns."""

DYNAMICS: tuple[ParamSpec, ...] = (
    _f('rate_hz', 50.0, 'Hz', 'output and command rate of the fixed-rate integration',
       MIN_RATE_HZ, 10000.0),
    ParamSpec('substeps', 'int', 20, '', 'RK4 substeps per output step', 1, 10000),
    _f('diagnostics_rate_hz', 1.0, 'Hz', 'diagnostics publishing rate, simulation time',
       MIN_RATE_HZ, 10000.0),
    # A paced step waits step / factor wall seconds; below 1e-3 that is no pace anyone waits
    # for (1e-300 asked rclpy for a timer of 2e310 ns), and the pacer waits in short slices.
    ParamSpec('real_time_factor', 'float', 1.0, '', 'simulated seconds per wall second; 0 runs'
              ' free (as fast as it goes)', 1e-3, 1e6, or_zero=True),
    ParamSpec('lockstep', 'bool', False, '', 'integrate step k only once the command for step k'
              ' has arrived'),
    ParamSpec('publish_tf', 'bool', True, '', 'broadcast /tf where tf2_msgs imports'),
    ParamSpec('frame_prefix', 'str', '', '', 'prefix of every frame id (world, crane links, load),'
              ' to tell two cranes apart on one /tf'),
    _f('gravity_m_per_s2', 9.81, 'm/s^2', 'gravitational acceleration along -z', 0.0, 100.0),
    _v('crane.heel_pivot_m', [0.30, 0.0, 1.50], 'm', 'boom heel pivot in the platform frame',
       -100.0, 100.0, 3),
    _f('crane.cylinder_base_distance_m', 0.90, 'm',
       'a: heel pivot to the luffing cylinder lower pin', 0.0, 100.0, low_open=True),
    _f('crane.cylinder_base_angle_deg', 60.0, 'deg',
       'beta: lower pin angle below the horizontal, towards +x', -90.0, 90.0),
    _f('crane.cylinder_boom_distance_m', 1.20, 'm',
       'd: heel pivot to the cylinder upper pin on the boom axis', 0.0, 100.0, low_open=True),
    _f('crane.initial_slew_rad', 0.0, 'rad', 'phi at t = 0', -1e3, 1e3),
    _f('crane.initial_boom_angle_deg', 20.0, 'deg', 'alpha at t = 0; fixes the initial'
       ' cylinder length s0', -90.0, 90.0),
    _f('crane.initial_telescope_m', 2.00, 'm', 'L at t = 0', 0.0, 100.0, low_open=True),
    _f('crane.initial_rope_length_m', 1.50, 'm', 'unstretched rope length l at t = 0',
       0.0, 100.0, low_open=True),
    _v('crane.luff_cylinder_limits_m', [1.20, 2.00], 'm', 'luffing cylinder stroke range s',
       0.0, 100.0, 2),
    _v('crane.telescope_limits_m', [1.80, 3.20], 'm', 'telescopic boom length range L',
       0.0, 100.0, 2),
    _v('crane.winch_limits_m', [0.30, 3.00], 'm', 'unstretched rope length range l',
       0.0, 100.0, 2),
    _s('rope.model', 'elastic', 'elastic (tension only, may go slack) or rigid (inextensible)',
       ('elastic', 'rigid')),
    _f('rope.stiffness_n_per_m', 1.0e5, 'N/m', 'k: axial stiffness of the elastic rope',
       0.0, 1e12, low_open=True),
    _f('rope.damping_n_s_per_m', 500.0, 'N s/m', 'c: axial damping of the elastic rope',
       0.0, 1e9),
    _f('rope.constraint_stabilisation_rad_per_s', 50.0, 'rad/s',
       'Baumgarte frequency of the rigid-rope constraint', 0.0, 1e6),
    _s('load.model', 'rigid_body', 'particle or rigid_body', ('particle', 'rigid_body')),
    _s('load.coupling', 'one_way', 'rigid_body coupling: full (Newton-Euler) or one_way'
       ' (the paper: the hook moves as a particle, the body hangs from it)',
       ('full', 'one_way')),
    _s('load.orientation', 'quaternion', 'orientation coordinates integrated',
       ('quaternion', 'bryant')),
    _f('load.mass_kg', 50.0, 'kg', 'load mass m', 0.0, 1e6, low_open=True),
    _v('load.size_m', [0.5, 0.5, 0.5], 'm', 'cuboid edges a, b, c along body x, y, z',
       1e-3, 100.0, 3),
    _f('load.min_cos_theta', 1e-2, '', 'smallest |cos(Theta)| the Bryant-angle integration'
       ' accepts before it reports the singularity', 0.0, 1.0, low_open=True),
    _f('initial_load.eta_m', 0.5, 'm', "eta: hook offset along +x from below the tip"
       " (the paper's eta)", -100.0, 100.0),
    _f('initial_load.xi_m', 0.0, 'm', "xi: hook offset along -y (the paper's xi)",
       -100.0, 100.0),
    _s('initial_load.hook_depth', 'unstretched', 'how deep the hook starts below the tip:'
       ' unstretched rope, rope stretched by the static load m g / k, or zeta_m as given',
       ('unstretched', 'static', 'given')),
    _f('initial_load.zeta_m', 1.5, 'm', "zeta: hook depth below the tip when hook_depth is"
       " 'given' (the paper's literal zeta = rho0)", 0.0, 100.0, low_open=True),
    _v('initial_load.hook_velocity_m_per_s', [0.0, 0.0, 0.0], 'm/s', 'initial hook velocity',
       -1e3, 1e3, 3),
    _v('initial_load.bryant_angles_rad', [0.0, 0.0, 0.0], 'rad', 'initial Psi, Theta, Phi',
       -10.0, 10.0, 3),
    _v('initial_load.angular_velocity_rad_per_s', [0.0, 0.0, 0.0], 'rad/s',
       'initial angular velocity in the body frame', -1e3, 1e3, 3),
    _s('integrator.method', 'adaptive', 'offline integrator: adaptive (DOP853 landing on every'
       ' breakpoint and output step) or fixed_step (RK4 with substeps, as the node)',
       ('adaptive', 'fixed_step')),
    _f('integrator.rtol', 1e-9, '', 'adaptive integrator relative tolerance', 1e-14, 1e-2),
    _f('integrator.atol', 1e-10, '', 'adaptive integrator absolute tolerance (SI units)',
       1e-16, 1e-2),
) + (
    # The hook block on four slings (docs/model.md, "Hook block and four slings").
    _s('load.suspension', 'single', 'single: the rope ends at the centre of the top face (the'
       " paper's); four_slings: a hook block on the rope, four slings to the top corners",
       ('single', 'four_slings')),
    _f('hook_block.mass_kg', 5.0, 'kg', 'm_K: hook block mass (four_slings)', 0.0, 1e6,
       low_open=True),
    _f('hook_block.diameter_m', 0.10, 'm', 'd_K: hook block diameter, a sphere for air drag',
       0.0, 100.0, low_open=True),
    _f('hook_block.drag_coefficient', 0.47, '', 'C_d of the hook block', 0.0, 10.0),
    _f('slings.stiffness_n_per_m', 1.0e5, 'N/m', 'k_s: axial stiffness of each sling', 0.0,
       1e12, low_open=True),
    _f('slings.damping_n_s_per_m', 200.0, 'N s/m', 'c_s: axial damping of each sling', 0.0,
       1e9),
    _f('slings.length_m', 0.60, 'm', 'l_s: unstretched sling length, hook block to a top'
       ' corner; longer than half the top face diagonal', 0.0, 100.0, low_open=True),
    # Rope torsion (docs/model.md, "Rope torsion").
    ParamSpec('rope.torsion', 'bool', False, '', "a torsion spring and damper about the rope's"
              ' direction on a rigid body on one rope; off: the torsion parameters are not'
              ' used'),
    _f('rope.torsion_stiffness_n_m_per_rad', 0.0, 'N m/rad', "k_t: the rope's torsional"
       ' stiffness, about the rope, against the load turning relative to the slew', 0.0, 1e9),
    _f('rope.torsion_damping_n_m_s_per_rad', 0.0, 'N m s/rad', "c_t: the rope's torsional"
       " damping, against the load's angular velocity about the rope", 0.0, 1e9),
    # Wind and air drag (docs/model.md, "Wind and air drag").
    ParamSpec('wind.drag', 'bool', False, '', 'air drag on the load and the hook block (also'
              ' in still air); off: the wind parameters are not used'),
    _f('wind.mean_speed_m_per_s', 0.0, 'm/s', 'W_mean: mean wind speed', 0.0, 100.0),
    _f('wind.direction_deg', 0.0, 'deg', 'psi_w: where the air moves towards, from +x'
       ' counter-clockwise', -360.0, 360.0),
    _f('wind.gust_speed_m_per_s', 0.0, 'm/s', 'W_gust: peak of the 1-cosine gust', 0.0, 100.0),
    _f('wind.gust_start_s', 0.0, 's', 't_g: start of the gust', 0.0, 1e7),
    _f('wind.gust_duration_s', 4.0, 's', 'T_g: duration of the gust', 0.0, 1e4,
       low_open=True),
    _f('wind.air_density_kg_per_m3', 1.225, 'kg/m^3', 'rho: air density', 0.0, 100.0),
    _f('wind.drag_coefficient', 1.05, '', 'C_d of the box', 0.0, 10.0),
    _f('wind.live_timeout_s', 2.0, 's', 'crane_dynamics: a message on `wind` overrides the'
       ' configured wind for this long (simulation time) after it arrives', 0.0, 1e6,
       low_open=True),
    # The crane on its outriggers (docs/model.md, "The crane on its outriggers").
    ParamSpec('stability.outputs', 'bool', True, '', 'the support outputs: pad forces, centre of'
              ' pressure, tipping margin, tipping load, utilisation (one-way: the trajectory is'
              ' the same with them off, to the bit); a run stops where the crane tips'),
    _f('stability.pad_x_m', 1.20, 'm', "x_o: half the outrigger pads' spacing along world x",
       0.0, 100.0, low_open=True),
    _f('stability.pad_y_m', 0.90, 'm', "y_o: half the outrigger pads' spacing along world y",
       0.0, 100.0, low_open=True),
    _f('stability.carrier_mass_kg', 400.0, 'kg', 'the carrier (chassis, outrigger beams)',
       0.0, 1e7),
    _v('stability.carrier_position_m', [-0.25, 0.0, 0.40], 'm', "the carrier's centre of"
       ' gravity, world', -100.0, 100.0, 3),
    _f('stability.superstructure_mass_kg', 160.0, 'kg', 'the superstructure (platform, cab,'
       ' counterweight), slewing', 0.0, 1e7),
    _v('stability.superstructure_position_m', [-0.40, 0.0, 1.10], 'm', "the superstructure's"
       ' centre of gravity, platform frame', -100.0, 100.0, 3),
    _f('stability.boom_base_mass_kg', 30.0, 'kg', 'the boom base section, at h + 0.90 m'
       ' u(alpha)', 0.0, 1e7),
    _f('stability.boom_fly_mass_kg', 15.0, 'kg', 'the telescopic fly section, at'
       ' h + (L - 0.80 m) u(alpha)', 0.0, 1e7),
    _f('stability.luff_cylinder_mass_kg', 10.0, 'kg', 'the luffing cylinder, at the midpoint'
       ' of its pins', 0.0, 1e7),
    _f('stability.rated_fraction', 0.85, '', 'f_r: the share of the static tipping load rated'
       " (the utilisation is the rope's vertical pull over f_r P_tip)", 0.0, 1.0,
       low_open=True),
    ParamSpec('stability.limiter', 'bool', False, '', 'the load moment limiter: while active,'
              ' a command that would raise the utilisation is replaced by zero'),
    _f('stability.limit', 1.0, '', 'u_lim: the limiter is active from u >= this', 0.0, 10.0,
       low_open=True),
    _f('stability.hysteresis', 0.05, '', 'the limiter stays active until u < limit -'
       ' hysteresis (below the limit)', 0.0, 10.0),
)

EXECUTORS: tuple[str, ...] = ('single_threaded', 'events')
"""Values of the nodes' parameter executor: rclpy's SingleThreadedExecutor, or
rclpy.experimental.EventsExecutor (docs/ros.md, "Speed")."""
EXECUTOR = _s('executor', 'single_threaded', 'the rclpy executor serving the node, read at'
              ' start: single_threaded (SingleThreadedExecutor) or events'
              ' (rclpy.experimental.EventsExecutor: fewer wake-ups; refused where the installed'
              ' rclpy lacks it)', EXECUTORS)
"""The parameter executor, shared by crane_dynamics and the commanders; offline runs ignore
it."""
COMMANDS_AHEAD = ParamSpec(
    'commands_ahead', 'int', 0, 'periods', 'publish each command this many command periods'
    ' before its stamp, so that a lockstep crane holds it before it asks (no round trip a'
    ' step); 0: on the tick just before it. A crane without lockstep applies commands as they'
    ' arrive, this many periods early: use it with lockstep (crane-sim run does)', 0, 100)
"""The parameter commands_ahead of the feed-forward commanders (docs/ros.md, "Command
semantics"); offline runs ignore it."""

DYNAMICS_NODE_ONLY: tuple[ParamSpec, ...] = (
    ParamSpec('stop_at_s', 'float', 0.0, 's', 'pause once simulation time reaches this'
              ' (the end of a run started by crane-sim run); 0: never', 0.0, 1e7),
    # The largest rate of each actuator; a faster command is rejected like a NaN one. Defaults:
    # round values of this class of machine, 2.5 to 10 times the paper cycle's peaks (0.2 rad/s,
    # 0.04, 0.1 and 0.1 m/s), so the cycle and moderately faster ones pass.
    _f('max_rate.slew_rad_per_s', 0.5, 'rad/s', 'largest |slew rate| a command may hold',
       0.0, 1e3, low_open=True),
    _f('max_rate.luff_cylinder_m_per_s', 0.2, 'm/s', 'largest |luffing cylinder rate| a'
       ' command may hold', 0.0, 1e3, low_open=True),
    _f('max_rate.telescope_m_per_s', 0.5, 'm/s', 'largest |telescope rate| a command may hold',
       0.0, 1e3, low_open=True),
    _f('max_rate.winch_m_per_s', 1.0, 'm/s', 'largest |winch rate| a command may hold',
       0.0, 1e3, low_open=True),
    # The largest acceleration of each drive; a command asking for more is followed at this
    # acceleration (the rate ramps at the limit, as a drive does). Defaults: each drive reaches
    # its max_rate in the paper's ramp time of 0.5 s (docs/model.md, "Actuator limits"), 2.5 to
    # 10 times the paper cycle's accelerations (0.4 rad/s^2, 0.08, 0.2 and 0.2 m/s^2).
    _f('max_accel.slew_rad_per_s2', 1.0, 'rad/s^2', 'largest |slew acceleration| of the slewing'
       ' drive', 0.0, 1e4, low_open=True),
    _f('max_accel.luff_cylinder_m_per_s2', 0.4, 'm/s^2', 'largest |luffing cylinder'
       ' acceleration|', 0.0, 1e4, low_open=True),
    _f('max_accel.telescope_m_per_s2', 1.0, 'm/s^2', 'largest |telescope acceleration|', 0.0,
       1e4, low_open=True),
    _f('max_accel.winch_m_per_s2', 2.0, 'm/s^2', 'largest |winch acceleration| (rope paid out'
       ' or hauled in)', 0.0, 1e4, low_open=True),
    _f('lockstep_warn_after_s', 5.0, 's', 'a lockstep crane that has waited this long (wall'
       ' time) for a command says so with WARN on diagnostics', 0.0, 1e6, low_open=True),
    ParamSpec('wait_for_subscribers', 'int', 0, '', 'publish the first clock and state only once'
              ' this many subscriptions (a controller, a recorder) have matched joint_states and'
              ' those of every topic have settled (1 s unchanged), so that each of them gets the'
              ' initial state; offline runs ignore it', 0, 1000),
    EXECUTOR,
)
"""crane_dynamics parameters of how a run through ROS is driven, not of the model: offline
runs accept them, so one params file serves both, and check the duty cycle against max_rate.*
and max_accel.*."""

ACTUATORS: tuple[str, ...] = ('slew', 'luff_cylinder', 'telescope', 'winch')
"""The four actuated coordinates, in the order of q = (phi, s, L, l)."""

ACTUATOR_UNITS: dict[str, str] = {
    'slew': 'rad/s', 'luff_cylinder': 'm/s', 'telescope': 'm/s', 'winch': 'm/s'}

MAX_RATE_PREFIX = 'max_rate.'
"""crane_dynamics parameters max_rate.<actuator>_<unit>: the largest rate of each actuator."""


MAX_ACCEL_PREFIX = 'max_accel.'
"""crane_dynamics parameters max_accel.<actuator>_<unit>: the largest acceleration of each
actuator."""


def _per_actuator(prefix: str, given: dict[str, Any]) -> tuple[tuple[str, float], ...]:
    """(parameter name, value) of each actuator's parameter prefix<actuator>_<unit>, in the
    order of ACTUATORS, from given over the defaults; empty if the schema has none."""
    specs = {spec.name: spec for spec in DYNAMICS_NODE_ONLY if spec.name.startswith(prefix)}
    out = []
    for actuator in ACTUATORS:
        name = next((n for n in specs if n.startswith(f'{prefix}{actuator}_')), None)
        if name is None:
            return ()
        value = specs[name].check(given.get(name, specs[name].default))
        assert isinstance(value, float)
        out.append((name, value))
    return tuple(out)


def max_rates(given: dict[str, Any]) -> tuple[tuple[str, float], ...]:
    """(parameter name, largest rate) of each actuator, in the order of ACTUATORS, from given
    crane_dynamics parameters over the defaults; empty if the schema has no such parameters.

    Raises:
        ParameterError: a rate that is not a number in its range.
    """
    return _per_actuator(MAX_RATE_PREFIX, given)


def max_accels(given: dict[str, Any]) -> tuple[tuple[str, float], ...]:
    """(parameter name, largest acceleration in rad/s^2 or m/s^2) of each actuator, in the
    order of ACTUATORS, from given crane_dynamics parameters over the defaults.

    Raises:
        ParameterError: an acceleration that is not a number in its range.
    """
    return _per_actuator(MAX_ACCEL_PREFIX, given)


def _pulse_specs(actuator: str) -> tuple[ParamSpec, ...]:
    unit = ACTUATOR_UNITS[actuator]
    return (
        _v(f'{actuator}.start_s', [], 's', f'{actuator} pulse start times t0', 0.0, 1e7),
        _v(f'{actuator}.stop_s', [], 's', f'{actuator} pulse stop times t1', 0.0, 1e7),
        _v(f'{actuator}.peak_velocity', [], unit, f'{actuator} pulse peak velocities V',
           -1e3, 1e3),
    )


SHAPERS: tuple[str, ...] = tuple(s.text for s in InputShaper)
"""Input shapers of control_profiles (crane_sim.model.shaping; zvd2: ZVD on two modes)."""

CONTROL_PROFILES: tuple[ParamSpec, ...] = (
    _f('rate_hz', 50.0, 'Hz', 'command publishing rate', MIN_RATE_HZ, 10000.0),
    _f('ramp_time_s', 0.5, 's', 'tr: start-up and braking time of every pulse', 0.0, 1e3,
       low_open=True),
    _f('cycle_duration_s', 50.0, 's', 'duty cycle length; zero velocity after the pulses',
       0.0, 1e7, low_open=True),
    ParamSpec('repeat', 'bool', False, '', 'start the cycle again when it ends (every'
              ' repetition must stay within the crane limits: end where it starts)'),
    ParamSpec('return_to_start', 'bool', False, '', 'after cycle_duration_s, drive every'
              ' actuator back to where the cycle started (a return leg of trapezoid pulses at'
              " the actuator's largest peak velocity), so that the cycle can repeat"),
    _s('shaper', 'none', 'input shaper convolved with every pulse, tuned to the sway at the'
       ' start of its move: none, zv, zvd, ei (the slowest mode) or zvd2 (ZVD on the rigid'
       " body's two modes)", SHAPERS),
    _f('shaper_ei_tolerance', 0.05, '', "the ei shaper's residual vibration at its design"
       ' frequency (a fraction of the raw sway)', 0.0, 0.5, low_open=True),
    _f('tuning_rope_length_factor', 1.0, '', 'the shaper is tuned for the rope length times'
       ' this (1: the true length; else a mistuned shaper, for robustness studies)', 0.1, 10.0,
       low_open=True),
    ParamSpec('wait_for_subscribers', 'int', 0, '', 'start the cycle only once this many'
              ' subscriptions (the crane, a recorder) have matched crane/command, so that each'
              ' of them gets the first command; offline runs ignore it', 0, 1000),
    COMMANDS_AHEAD,
    EXECUTOR,
) + tuple(spec for a in ACTUATORS for spec in _pulse_specs(a))


def check_ros_types(specs: tuple[ParamSpec, ...], given: dict[str, Any], section: str) -> None:
    """Refuse what a ROS 2 node refuses on declaring its parameters: an integer (or a list of
    integers) for a double parameter.

    Raises:
        ParameterError: naming the parameter, the value, the unit and what is allowed.
    """
    for spec in specs:
        value = given.get(spec.name)
        values: list[Any] = value if isinstance(value, list) else [value]
        if spec.kind.startswith('float') and values and all(
                isinstance(v, int) and not isinstance(v, bool) for v in values):
            unit = f' {spec.unit}' if spec.unit else ''
            raise ParameterError(
                f'{section}: parameter {spec.name} = {value!r}{unit}: an integer where ROS 2 '
                f'expects a double (write it with a decimal point, e.g. {float(values[0])!r}); '
                f'allowed: {spec.allowed()}')


def flatten(mapping: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested YAML mapping to dotted ROS parameter names."""
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


class Values:
    """Checked parameter values with typed access by dotted name."""

    def __init__(self, values: dict[str, ParamValue]) -> None:
        self._values = values

    def raw(self, name: str) -> ParamValue:
        """The value as checked."""
        return self._values[name]

    def num(self, name: str) -> float:
        """A float (or int) parameter."""
        value = self._values[name]
        assert isinstance(value, (int, float))
        return float(value)

    def integer(self, name: str) -> int:
        """An int parameter."""
        value = self._values[name]
        assert isinstance(value, int)
        return value

    def text(self, name: str) -> str:
        """A string parameter."""
        value = self._values[name]
        assert isinstance(value, str)
        return value

    def flag(self, name: str) -> bool:
        """A bool parameter."""
        value = self._values[name]
        assert isinstance(value, bool)
        return value

    def choice(self, name: str, kind: type[E]) -> E:
        """A 'str' parameter with choices, as its member of the enum kind."""
        return kind.from_text(self.text(name))

    def vec(self, name: str) -> tuple[float, ...]:
        """A float-array parameter."""
        value = self._values[name]
        assert isinstance(value, list)
        return tuple(float(v) for v in value)  # type: ignore[arg-type]


def resolve(specs: tuple[ParamSpec, ...], given: dict[str, Any], section: str) -> Values:
    """Defaults overlaid with the given values, each checked; unknown names are refused.

    Args:
        specs: the parameter table.
        given: dotted names to values (already flattened).
        section: the node name, for error messages.
    Returns:
        Every parameter of the table with its checked value.
    Raises:
        ParameterError: naming the parameter, its value, unit and what is allowed.
    """
    known = {spec.name: spec for spec in specs}
    unknown = sorted(set(given) - set(known) - {'use_sim_time'})
    if unknown:
        raise ParameterError(
            f'{section}: unknown parameter {unknown[0]} = {given[unknown[0]]!r}; known: '
            + ', '.join(sorted(known)))
    return Values({name: spec.check(given.get(name, spec.default))
                   for name, spec in known.items()})


ANTISWAY_CONTROLLER: tuple[ParamSpec, ...] = (
    ParamSpec('controller', 'str', 'feedback', '', 'the controller run in the loop: a name of'
              ' crane_sim.control.CONTROLLERS (profiles, feedback) or module:attribute of a'
              " user's controller class on the Python path"),
    _f('feedback.tuning_rope_length_factor', 1.0, '', 'feedback is designed for the rope length'
       ' times this (1: the measured length; else mistuned, for robustness studies)', 0.1, 10.0,
       low_open=True),
    _s('feedback.reference_shaper', 'zv', 'the shaper feedback applies to the reference'
       ' motion it follows (tuned as control_profiles tunes it, at feedback.'
       'tuning_rope_length_factor); none: the reference as given (already shaped, say)',
       SHAPERS),
    _f('feedback.sway_damping_ratio', 0.8, '', 'closed-loop damping ratio of the sway mode',
       0.05, 2.0),
    _f('feedback.sway_frequency_factor', 1.0, '', 'closed-loop sway frequency over the'
       " load's own (open-loop) sway frequency", 0.1, 10.0, low_open=True),
    _f('feedback.tracking_frequency_factor', 0.5, '', 'closed-loop frequency of the actuator'
       " tracking modes over the load's sway frequency", 0.01, 10.0, low_open=True),
    _f('feedback.tracking_damping_ratio', 1.0, '', 'closed-loop damping ratio of the actuator'
       ' tracking modes', 0.05, 2.0),
    _f('feedback.rate_margin', 0.95, '', 'feedback commands at most this fraction of each'
       ' max_rate.* limit, and changes its rates by at most this fraction of each max_accel.*'
       ' limit', 0.0, 1.0, low_open=True),
    ParamSpec('noise.seed', 'int', 0, '', 'seed of the measurement noise (equal seeds: equal'
              ' noise, offline and through ROS)', 0, 2**31 - 1),
    _f('noise.position_std', 0.0, 'rad or m', 'standard deviation of the noise on each'
       ' actuator position', 0.0, 1e3),
    _f('noise.rate_std', 0.0, 'rad/s or m/s', 'standard deviation of the noise on each'
       ' actuator rate', 0.0, 1e3),
    _f('noise.sway_std_rad', 0.0, 'rad', 'standard deviation of the noise on each sway angle',
       0.0, 10.0),
    _f('noise.sway_rate_std_rad_per_s', 0.0, 'rad/s', 'standard deviation of the noise on each'
       ' sway angle rate', 0.0, 1e3),
    _f('noise.hook_std_m', 0.0, 'm', 'standard deviation of the noise on each hook coordinate',
       0.0, 1e3),
    ParamSpec('delay_periods', 'int', 0, '', 'the controller sees the measurements this many'
              ' control periods late (0: the command stamped t_k+1 comes from the measurements'
              ' stamped t_k)', 0, 1000),
    ParamSpec('wait_for_subscribers', 'int', 0, '', 'start commanding only once this many'
              ' subscriptions (the crane, a recorder) have matched crane/command; offline runs'
              ' ignore it', 0, 1000),
)
"""antisway_controller (and crane-sim simulate --commander): the controller in the loop, its
design, and the sensors' realism. The reference motion is control_profiles' duty cycle."""
TRAJECTORY_CONTROLLER: tuple[ParamSpec, ...] = (
    _f('rate_hz', 50.0, 'Hz', "command rate: one command per crane step (the crane's rate_hz)",
       MIN_RATE_HZ, 10000.0),
    ParamSpec('joints', 'str_array', list(ACTUATORS), '', 'the joints, in the order of the'
              ' rates of crane_velocity_controller/commands; the four actuated joints, each'
              ' once'),
    ParamSpec('allow_partial_joints_goal', 'bool', False, '', 'accept goals for a subset of'
              ' the joints (the others hold), as joint_trajectory_controller'),
    ParamSpec('allow_nonzero_velocity_at_trajectory_end', 'bool', False, '', 'accept'
              ' trajectories whose last point has a velocity (the crane then stops within'
              ' max_accel.* after it)'),
    _f('constraints.stopped_velocity_tolerance', 0.01, 'rad/s or m/s', 'default goal velocity'
       ' tolerance: at the goal every joint moves slower than this', 0.0, 1e3),
    _f('constraints.goal_time', 0.0, 's', 'default goal_time_tolerance: how long after the'
       ' end the joints may take to get within the goal tolerance (0: no limit)', 0.0, 1e6),
) + tuple(
    _f(f'constraints.{joint}.{which}', 0.0, 'rad or m', f'default {what} position tolerance'
       f' of {joint} (0: not checked)', 0.0, 1e3)
    for joint in ACTUATORS for which, what in (('trajectory', 'path'), ('goal', 'goal'))
) + tuple(
    _f(f'gains.{joint}.p', 0.0, '1/s', f'k_p of {joint}: the command adds k_p (desired -'
       ' measured position) to the desired velocity (0: feed-forward only, as the'
       " controller's default gains)", 0.0, 1e3)
    for joint in ACTUATORS
) + (
    _s('shaper', 'none', "input shaper convolved with every trajectory's velocity, each"
       " joint tuned to the sway it excites (as control_profiles' shaper): the goal ends"
       " later by the shaper's duration", SHAPERS),
    _f('shaper_ei_tolerance', 0.05, '', "the ei shaper's residual vibration at its design"
       ' frequency (a fraction of the raw sway)', 0.0, 0.5, low_open=True),
    ParamSpec('trajectory_file', 'str', '', '', 'a JointTrajectory in YAML followed from the'
              ' first clock tick (crane-sim run --commander trajectory); empty: none'),
    ParamSpec('wait_for_subscribers', 'int', 0, '', 'start trajectory_file only once this'
              ' many subscriptions have matched crane/command (as control_profiles)', 0, 1000),
    _s('invalid_goals', 'reject', 'what a goal that fails its checks gets: reject (refused at'
       ' goal time, accepted = False, the reason in the log, as joint_trajectory_controller) or'
       ' abort (accepted, then aborted at once with its result code and error_string)',
       ('reject', 'abort')),
    _f('state_timeout', 2.0, 's', "wall time without the crane's joint_states after which an"
       ' active goal is aborted (INVALID_GOAL) and the crane held; goals are rejected until'
       ' joint_states arrive again', 0.05, 3600.0),
    _f('result_timeout', 10.0, 's', "time of the node's clock (the crane's) the action server"
       ' keeps an ended goal (its status and result for get_result), then forgets it, as'
       " Jazzy's rclcpp_action servers do after 10 s (rclpy's default, 900 s, kept every goal"
       ' of 15 minutes in memory and in each status message); after a ~/reset of the crane a'
       ' goal ended before it is kept until the clock passes its end again', 0.1, 3600.0),
    _f('cmd_timeout', 0.0, 's', 'crane time after the last forward command on'
       ' crane_velocity_controller/commands after which the controller stops within max_accel.*'
       ' and holds (0: off, the last command holds until the next)', 0.0, 1e6),
    _f('constraints.unchecked_goal_warning', 0.01, 'rad or m', 'a goal whose joint has no goal'
       ' tolerance (0) and ends farther than this from its target still succeeds (as'
       ' joint_trajectory_controller), but its error_string and a WARN line say so'
       ' (0: never)', 0.0, 1e3),
)
"""Parameters of the trajectory controller; names as ros2_controllers'
joint_trajectory_controller has them where it has them."""
