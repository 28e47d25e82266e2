"""The parameter dataclasses: frozen, typed values built from dotted parameter names (a
flattened ros__parameters mapping, crane_sim.params_file reads one) and checked on construction
against the schema and the geometry. Every model choice is an enum (crane_sim.model.enums).

Whether a fixed RK4 step integrates a set, and what a run may cost, are the builders' checks
(crane_sim.model.stability), not a constructor's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError
from crane_sim.model import schema
from crane_sim.model.enums import (
    Body,
    Coupling,
    HookDepth,
    Method,
    Orientation,
    RopeModel,
    Suspension,
)
from crane_sim.model.loads import four_slings
from crane_sim.model.outriggers import StabilityParams
from crane_sim.model.outriggers import check as check_outriggers
from crane_sim.model.schema import ACTUATORS
from crane_sim.model.torsion import TorsionParams
from crane_sim.model.torsion import check as check_torsion
from crane_sim.model.wind import WindParams

Vec = npt.NDArray[np.float64]


def _vec3(values: tuple[float, ...]) -> tuple[float, float, float]:
    return values[0], values[1], values[2]


@dataclass(frozen=True)
class CraneGeometry:
    """Boom heel, luffing cylinder pins, as in docs/model.md section 2 (m, rad)."""

    heel_pivot_m: tuple[float, float, float]
    cylinder_base_distance_m: float
    cylinder_base_angle_rad: float
    cylinder_boom_distance_m: float

    def cylinder_length(self, boom_angle_rad: float) -> float:
        """Luffing cylinder length s (m) giving the boom angle alpha (rad)."""
        a, d = self.cylinder_base_distance_m, self.cylinder_boom_distance_m
        gamma = boom_angle_rad + self.cylinder_base_angle_rad
        return math.sqrt(a * a + d * d - 2.0 * a * d * math.cos(gamma))

    def boom_angle(self, cylinder_length_m: float) -> float:
        """Boom angle alpha (rad) above horizontal for a cylinder length s (m)."""
        a, d = self.cylinder_base_distance_m, self.cylinder_boom_distance_m
        cos_gamma = (a * a + d * d - cylinder_length_m ** 2) / (2.0 * a * d)
        return math.acos(cos_gamma) - self.cylinder_base_angle_rad

    def cylinder_tilt(self, boom_angle_rad: float) -> float:
        """Angle of the luffing cylinder above the horizontal (rad), lower pin to upper pin,
        for the boom angle alpha (rad), in the boom plane."""
        a, beta, d = (self.cylinder_base_distance_m, self.cylinder_base_angle_rad,
                      self.cylinder_boom_distance_m)
        return math.atan2(d * math.sin(boom_angle_rad) + a * math.sin(beta),
                          d * math.cos(boom_angle_rad) - a * math.cos(beta))

    def cylinder_tilt_rate(self, boom_angle_rad: float, boom_angle_rate: float) -> float:
        """Time derivative of cylinder_tilt (rad/s) for alpha (rad) and alpha' (rad/s)."""
        a, beta, d = (self.cylinder_base_distance_m, self.cylinder_base_angle_rad,
                      self.cylinder_boom_distance_m)
        dx = d * math.cos(boom_angle_rad) - a * math.cos(beta)
        dz = d * math.sin(boom_angle_rad) + a * math.sin(beta)
        # d/dt atan2(dz, dx) with dx' = -d sin(alpha) alpha', dz' = d cos(alpha) alpha'
        return d * boom_angle_rate * (dx * math.cos(boom_angle_rad)
                                      + dz * math.sin(boom_angle_rad)) / (dx * dx + dz * dz)

    def cylinder_range_m(self) -> tuple[float, float]:
        """Open interval of cylinder lengths the pin triangle allows (m)."""
        a, d = self.cylinder_base_distance_m, self.cylinder_boom_distance_m
        return abs(a - d), a + d


@dataclass(frozen=True)
class RopeParams:
    """Rope model and constants (N/m, N s/m, rad/s)."""

    model: RopeModel
    stiffness_n_per_m: float
    damping_n_s_per_m: float
    constraint_stabilisation_rad_per_s: float


@dataclass(frozen=True)
class LoadParams:
    """The load: model, coupling, orientation coordinates, mass (kg) and cuboid size (m)."""

    model: Body
    coupling: Coupling
    orientation: Orientation
    mass_kg: float
    size_m: tuple[float, float, float]
    min_cos_theta: float

    def inertia_centre(self) -> Vec:
        """J_C (kg m^2), 3x3, about the centre of mass in the body frame."""
        a, b, c = self.size_m
        m = self.mass_kg
        return np.diag([m / 12 * (b * b + c * c), m / 12 * (a * a + c * c),
                        m / 12 * (a * a + b * b)])

    def hook_offset(self) -> Vec:
        """r_h (m): the hook-up point, centre of the top face, in the body frame."""
        return np.array([0.0, 0.0, self.size_m[2] / 2.0])

    def inertia_hook(self) -> Vec:
        """J_H (kg m^2), 3x3, about the hook-up point in the body frame."""
        r = self.hook_offset()
        return self.inertia_centre() + self.mass_kg * (r @ r * np.eye(3) - np.outer(r, r))


@dataclass(frozen=True)
class InitialLoad:
    """Initial placement and motion of the load (docs/model.md section 6)."""

    eta_m: float
    xi_m: float
    hook_depth: HookDepth
    zeta_m: float
    hook_velocity_m_per_s: tuple[float, float, float]
    bryant_angles_rad: tuple[float, float, float]
    angular_velocity_rad_per_s: tuple[float, float, float]


@dataclass(frozen=True)
class DynamicsParams:
    """Everything crane_dynamics and the offline runs need to build and step the model (how the
    node is driven is NodeOptions)."""

    rate_hz: float
    substeps: int
    gravity_m_per_s2: float
    crane: CraneGeometry
    q0: tuple[float, float, float, float]
    q_low: tuple[float, float, float, float]
    q_high: tuple[float, float, float, float]
    rope: RopeParams
    load: LoadParams
    initial: InitialLoad
    method: Method
    rtol: float
    atol: float
    suspension: four_slings.SlingParams = four_slings.SlingParams()
    wind: WindParams = WindParams()
    torsion: TorsionParams = TorsionParams()
    stability: StabilityParams = StabilityParams()

    @property
    def step_ns(self) -> int:
        """Output (and command) period in integer nanoseconds."""
        return int(round(1e9 / self.rate_hz))

    @classmethod
    def from_parameters(cls, given: dict[str, Any]) -> DynamicsParams:
        """Build from dotted parameter names (a flattened ros__parameters mapping).

        Raises:
            ParameterError: a value is of the wrong type, out of range, or geometrically
                infeasible (cylinder triangle, limits, initial state).
        """
        v = schema.resolve(schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY, given,
                           schema.DYNAMICS_NODE)
        crane = CraneGeometry(
            heel_pivot_m=_vec3(v.vec('crane.heel_pivot_m')),
            cylinder_base_distance_m=v.num('crane.cylinder_base_distance_m'),
            cylinder_base_angle_rad=math.radians(v.num('crane.cylinder_base_angle_deg')),
            cylinder_boom_distance_m=v.num('crane.cylinder_boom_distance_m'),
        )
        limits: dict[str, tuple[float, float]] = {}
        for name in ('luff_cylinder', 'telescope', 'winch'):
            key = f'crane.{name}_limits_m'
            low, high = v.vec(key)
            if not low < high:
                raise ParameterError(
                    f'parameter {key} = {v.raw(key)!r} m: lower limit not below upper limit; '
                    'allowed: [low, high] with low < high')
            limits[name] = (low, high)
        s_min, s_max = crane.cylinder_range_m()
        s_low, s_high = limits['luff_cylinder']
        if not (s_min < s_low and s_high < s_max):
            raise ParameterError(
                f'parameter crane.luff_cylinder_limits_m = {[s_low, s_high]!r} m: outside the '
                f'pin triangle of a = {crane.cylinder_base_distance_m:g} m, '
                f'd = {crane.cylinder_boom_distance_m:g} m; allowed: limits strictly inside '
                f'({s_min:g}, {s_max:g}) m')
        alpha0 = math.radians(v.num('crane.initial_boom_angle_deg'))
        s0 = crane.cylinder_length(alpha0)
        q0 = (v.num('crane.initial_slew_rad'), s0, v.num('crane.initial_telescope_m'),
              v.num('crane.initial_rope_length_m'))
        names = ('crane.initial_boom_angle_deg', 'crane.initial_telescope_m',
                 'crane.initial_rope_length_m')
        for i, (name, key) in enumerate(zip(('luff_cylinder', 'telescope', 'winch'), names)):
            low, high = limits[name]
            if not low <= q0[i + 1] <= high:
                shown = (f'{v.raw(key)!r} (cylinder length {s0:.6f} m)' if i == 0
                         else repr(v.raw(key)))
                raise ParameterError(
                    f'parameter {key} = {shown}: initial {name} outside its limits; allowed: '
                    f'crane.{name}_limits_m = [{low:g}, {high:g}] m')
        load = LoadParams(
            model=v.choice('load.model', Body), coupling=v.choice('load.coupling', Coupling),
            orientation=v.choice('load.orientation', Orientation),
            mass_kg=v.num('load.mass_kg'),
            size_m=_vec3(v.vec('load.size_m')), min_cos_theta=v.num('load.min_cos_theta'))
        initial = InitialLoad(
            eta_m=v.num('initial_load.eta_m'), xi_m=v.num('initial_load.xi_m'),
            hook_depth=v.choice('initial_load.hook_depth', HookDepth),
            zeta_m=v.num('initial_load.zeta_m'),
            hook_velocity_m_per_s=_vec3(v.vec('initial_load.hook_velocity_m_per_s')),
            bryant_angles_rad=_vec3(v.vec('initial_load.bryant_angles_rad')),
            angular_velocity_rad_per_s=_vec3(v.vec('initial_load.angular_velocity_rad_per_s')))
        l0 = q0[3]
        offset = math.hypot(initial.eta_m, initial.xi_m)
        if initial.hook_depth is not HookDepth.GIVEN and not offset < l0:
            raise ParameterError(
                f'parameter initial_load.eta_m = {initial.eta_m!r} m (with xi = '
                f'{initial.xi_m!r} m): horizontal hook offset {offset:g} m not shorter than the '
                f'rope (crane.initial_rope_length_m = {l0!r} m); allowed: sqrt(eta^2 + xi^2) '
                f'< {l0!r} m')
        theta0 = initial.bryant_angles_rad[1]
        if abs(math.cos(theta0)) < load.min_cos_theta:
            raise ParameterError(
                f'parameter initial_load.bryant_angles_rad = {list(initial.bryant_angles_rad)!r}'
                f' rad: Theta at the Bryant-angle singularity; allowed: |cos(Theta)| >= '
                f'load.min_cos_theta = {load.min_cos_theta:g}')
        suspension, wind = _suspension_and_wind(v, load)
        torsion = TorsionParams(
            on=v.flag('rope.torsion'),
            stiffness_n_m_per_rad=v.num('rope.torsion_stiffness_n_m_per_rad'),
            damping_n_m_s_per_rad=v.num('rope.torsion_damping_n_m_s_per_rad'))
        check_torsion(torsion, load.model, suspension.kind)
        stability = StabilityParams(
            outputs=v.flag('stability.outputs'), pad_x_m=v.num('stability.pad_x_m'),
            pad_y_m=v.num('stability.pad_y_m'),
            carrier_mass_kg=v.num('stability.carrier_mass_kg'),
            carrier_position_m=_vec3(v.vec('stability.carrier_position_m')),
            superstructure_mass_kg=v.num('stability.superstructure_mass_kg'),
            superstructure_position_m=_vec3(v.vec('stability.superstructure_position_m')),
            boom_base_mass_kg=v.num('stability.boom_base_mass_kg'),
            boom_fly_mass_kg=v.num('stability.boom_fly_mass_kg'),
            luff_cylinder_mass_kg=v.num('stability.luff_cylinder_mass_kg'),
            rated_fraction=v.num('stability.rated_fraction'),
            limiter=v.flag('stability.limiter'), limit=v.num('stability.limit'),
            hysteresis=v.num('stability.hysteresis'))
        params = cls(
            suspension=suspension, wind=wind, torsion=torsion, stability=stability,
            rate_hz=v.num('rate_hz'), substeps=v.integer('substeps'),
            gravity_m_per_s2=v.num('gravity_m_per_s2'),
            crane=crane, q0=q0,
            q_low=(-math.inf, limits['luff_cylinder'][0], limits['telescope'][0],
                   limits['winch'][0]),
            q_high=(math.inf, limits['luff_cylinder'][1], limits['telescope'][1],
                    limits['winch'][1]),
            rope=RopeParams(
                model=v.choice('rope.model', RopeModel),
                stiffness_n_per_m=v.num('rope.stiffness_n_per_m'),
                damping_n_s_per_m=v.num('rope.damping_n_s_per_m'),
                constraint_stabilisation_rad_per_s=v.num(
                    'rope.constraint_stabilisation_rad_per_s')),
            load=load, initial=initial,
            method=v.choice('integrator.method', Method), rtol=v.num('integrator.rtol'),
            atol=v.num('integrator.atol'))
        check_stability(params)
        return params


def check_stability(params: DynamicsParams) -> None:
    """The stability parameters against the crane (outriggers.check).

    Raises:
        ParameterError: as outriggers.check.
    """
    crane = params.crane
    check_outriggers(params.stability, crane.heel_pivot_m,
                     (crane.cylinder_base_distance_m, crane.cylinder_base_angle_rad,
                      crane.cylinder_boom_distance_m), params.q0)


@dataclass(frozen=True)
class NodeOptions:
    """How a run through ROS is driven, not what it integrates: crane_dynamics' own options
    (an offline bag follows diagnostics_rate_hz, publish_tf and frame_prefix as the node would;
    rate_hz and substeps are the model's, DynamicsParams).

    max_rates are the largest |rate| of each actuator (rad/s or m/s, in the order of ACTUATORS)
    with the names of their parameters in max_rate_names.
    """

    diagnostics_rate_hz: float
    real_time_factor: float
    lockstep: bool
    publish_tf: bool
    frame_prefix: str
    stop_at_s: float
    lockstep_warn_after_s: float
    max_rate_names: tuple[str, ...]
    max_rates: tuple[float, ...]

    @classmethod
    def from_parameters(cls, given: dict[str, Any]) -> NodeOptions:
        """Build from dotted crane_dynamics parameter names (the model's are checked too).

        Raises:
            ParameterError: a value of the wrong type or out of range.
        """
        v = schema.resolve(schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY, given,
                           schema.DYNAMICS_NODE)
        rates = schema.max_rates(given)
        return cls(
            diagnostics_rate_hz=v.num('diagnostics_rate_hz'),
            real_time_factor=v.num('real_time_factor'), lockstep=v.flag('lockstep'),
            publish_tf=v.flag('publish_tf'), frame_prefix=v.text('frame_prefix'),
            stop_at_s=v.num('stop_at_s'), lockstep_warn_after_s=v.num('lockstep_warn_after_s'),
            max_rate_names=tuple(name for name, _ in rates),
            max_rates=tuple(value for _, value in rates))


def _suspension_and_wind(v: schema.Values,
                         load: LoadParams) -> tuple[four_slings.SlingParams, WindParams]:
    """load.suspension, hook_block.*, slings.* and wind.*, checked (four_slings.check)."""
    slings = four_slings.SlingParams(
        kind=v.choice('load.suspension', Suspension), hook_mass_kg=v.num('hook_block.mass_kg'),
        stiffness_n_per_m=v.num('slings.stiffness_n_per_m'),
        damping_n_s_per_m=v.num('slings.damping_n_s_per_m'), length_m=v.num('slings.length_m'))
    four_slings.check(slings, load.model, load.coupling, v.choice('rope.model', RopeModel),
                      load.size_m)
    wind = WindParams(
        drag=v.flag('wind.drag'), mean_speed_m_per_s=v.num('wind.mean_speed_m_per_s'),
        direction_rad=math.radians(v.num('wind.direction_deg')),
        gust_speed_m_per_s=v.num('wind.gust_speed_m_per_s'),
        gust_start_s=v.num('wind.gust_start_s'), gust_duration_s=v.num('wind.gust_duration_s'),
        air_density_kg_per_m3=v.num('wind.air_density_kg_per_m3'),
        drag_coefficient=v.num('wind.drag_coefficient'),
        block_drag_coefficient=v.num('hook_block.drag_coefficient'),
        block_diameter_m=v.num('hook_block.diameter_m'),
        live_timeout_s=v.num('wind.live_timeout_s'))
    return slings, wind


@dataclass(frozen=True)
class Pulse:
    """One trapezoid velocity pulse: start t0, stop t1 (s), peak V (rad/s or m/s), ramp tr (s)."""

    start_s: float
    stop_s: float
    peak_velocity: float
    ramp_s: float


@dataclass(frozen=True)
class DutyCycle:
    """The pulses of each actuator, in the order of ACTUATORS, and the cycle's timing.

    duration_s includes the return leg (return_leg_s long, after cycle_duration_s) that
    return_to_start adds.
    """

    pulses: tuple[tuple[Pulse, ...], ...]
    duration_s: float
    rate_hz: float
    repeat: bool
    return_leg_s: float = 0.0

    def travel(self) -> tuple[float, ...]:
        """Net travel of each actuator over one cycle (rad or m), in the order of ACTUATORS."""
        return tuple(sum(p.peak_velocity * (p.stop_s - p.start_s - p.ramp_s) for p in own)
                     for own in self.pulses)

    @classmethod
    def from_parameters(cls, given: dict[str, Any]) -> DutyCycle:
        """Build from dotted control_profiles parameter names.

        Raises:
            ParameterError: lists of unequal length, a pulse shorter than its two ramps, or a
                pulse outside the cycle.
        """
        v = schema.resolve(schema.CONTROL_PROFILES, given, schema.CONTROL_NODE)
        ramp = v.num('ramp_time_s')
        duration = v.num('cycle_duration_s')
        pulses = []
        for actuator in ACTUATORS:
            starts, stops, peaks = (v.vec(f'{actuator}.{k}') for k in
                                    ('start_s', 'stop_s', 'peak_velocity'))
            if not len(starts) == len(stops) == len(peaks):
                raise ParameterError(
                    f'parameters {actuator}.start_s = {list(starts)!r} s, .stop_s = '
                    f'{list(stops)!r} s, .peak_velocity = {list(peaks)!r}: {len(starts)}, '
                    f'{len(stops)}, {len(peaks)} elements; allowed: one of each per pulse')
            own = []
            for i, (t0, t1, peak) in enumerate(zip(starts, stops, peaks)):
                if t1 - t0 < 2.0 * ramp:
                    raise ParameterError(
                        f'parameter {actuator}.stop_s[{i}] = {t1!r} s: pulse from {t0!r} s '
                        f'shorter than its two ramps; allowed: stop_s >= start_s + '
                        f'2 * ramp_time_s = {t0 + 2 * ramp:g} s')
                if t1 > duration:
                    raise ParameterError(
                        f'parameter {actuator}.stop_s[{i}] = {t1!r} s: after the end of the '
                        f'cycle; allowed: <= cycle_duration_s = {duration:g} s')
                own.append(Pulse(float(t0), float(t1), float(peak), ramp))
            pulses.append(tuple(own))
        cycle = cls(tuple(pulses), duration, v.num('rate_hz'), v.flag('repeat'))
        return cycle.with_return_leg(ramp) if v.flag('return_to_start') else cycle

    def with_return_leg(self, ramp_s: float) -> DutyCycle:
        """This cycle followed by a return leg: from its end, each actuator that travelled
        drives back by one trapezoid pulse (ramps ramp_s) at its largest peak velocity, so
        that the cycle ends where it starts; the cycle lasts until the slowest is back."""
        pulses, longest = [], 0.0
        for own, travel in zip(self.pulses, self.travel()):
            if travel == 0.0:
                pulses.append(own)
                continue
            speed = max(abs(p.peak_velocity) for p in own)
            length = max(abs(travel) / speed + ramp_s, 2.0 * ramp_s)
            back = Pulse(self.duration_s, self.duration_s + length,
                         -travel / (length - ramp_s), ramp_s)
            pulses.append(own + (back,))
            longest = max(longest, length)
        return DutyCycle(tuple(pulses), self.duration_s + longest, self.rate_hz, self.repeat,
                         longest)
