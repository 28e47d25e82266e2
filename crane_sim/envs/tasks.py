"""The tasks of the crane environments: what reset(seed) draws, the target, the reference
motion a reference policy follows, and when the task is done (docs/envs.md).

Every task asks for the hook at a target point with the load at rest. Its cost rate (1/s) is
1 + (d / d_ref)^2 + (A / A_ref)^2, capped at kernel.COST_CAP, and a step's reward is minus the
cost rate times the control period: d the hook's distance from the target (m), d_ref its
distance at the start (at least MIN_DISTANCE_REF_M), A the sway amplitude
sqrt(theta_r^2 + theta_t^2 + (theta_r'^2 + theta_t'^2) / omega^2) (rad; the radial and
tangential sway, their rates, omega^2 = g / l on the rope length l), A_ref = sway_scale_deg.
The constant 1 rewards finishing early. The task is done (terminated) when d <
position_tolerance_m, A < sway_tolerance_deg and every commanded rate is within
rate_tolerance of its max_rate.* limit (for hold_in_gust only after the gust); an actuator
commanded past its position limit, or a failure of the model, ends the episode (terminated)
at COST_CAP for every second left; the time limit truncates it.

- slew: the slew turns by an angle drawn from slew_rad (either sign); the target is the hook
  hanging at rest at the new angle. Reference motion: one trapezoid slew pulse at
  reference_rates[0] with ramps of ramp_s.
- transfer: the target is the hook hanging at rest at actuator positions drawn from the slew
  range, the inner part (transfer_fraction) of the luffing cylinder's and telescope's ranges
  and rope_length_m. Reference motion: one pulse per actuator at its reference rate.
- hold_in_gust: the crane holds still; a gust (wind.* of the params files, with drag on) of a
  speed drawn from gust_speed_m_per_s, towards a direction drawn from all around, starts at a
  time drawn from gust_start_s. Reference motion: none (hold the positions).
All tasks draw the rope length from rope_length_m and an initial sway of up to
initial_sway_deg in a random direction.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError
from crane_sim.model.enums import HookDepth
from crane_sim.model.params import DutyCycle, DynamicsParams, Pulse
from crane_sim.model.profiles import NS, to_ns
from crane_sim.model.registry import initial_hook, parameter_vector

Vec = npt.NDArray[np.float64]

TASKS = ('slew', 'transfer', 'hold_in_gust')
"""The tasks by name."""

MIN_DISTANCE_REF_M = 0.1
"""The cost's distance scale is the hook's distance from the target at the start, at least
this (m)."""


@dataclass(frozen=True)
class TaskSettings:
    """A task and its options (docs/envs.md lists them with their defaults)."""

    name: str = 'slew'
    time_limit_s: float = 30.0
    rope_length_m: tuple[float, float] = (1.0, 2.0)
    initial_sway_deg: float = 2.0
    slew_rad: tuple[float, float] = (0.5, 1.5)
    transfer_fraction: float = 0.6
    gust_speed_m_per_s: tuple[float, float] = (5.0, 15.0)
    gust_start_s: tuple[float, float] = (1.0, 3.0)
    gust_duration_s: float = 4.0
    reference_rates: tuple[float, float, float, float] = (0.2, 0.04, 0.1, 0.1)
    ramp_s: float = 0.5
    position_tolerance_m: float = 0.03
    sway_tolerance_deg: float = 0.5
    rate_tolerance: float = 0.02
    sway_scale_deg: float = 2.0


DEFAULT_TIME_LIMIT_S = {'slew': 30.0, 'transfer': 40.0, 'hold_in_gust': 30.0}


def task_settings(name: str, options: dict[str, Any] | None, params: DynamicsParams,
                  where: str) -> TaskSettings:
    """The checked settings of task name with options (TaskSettings' fields) over its
    defaults.

    Raises:
        ParameterError: an unknown task or option, or a value out of its range, naming it.
    """
    if name not in TASKS:
        raise ParameterError(f'{where}: task = {name!r}: unknown task; allowed: one of '
                             f'{", ".join(TASKS)}')
    known = {f.name for f in dataclasses.fields(TaskSettings)} - {'name'}
    given = dict(options or {})
    unknown = sorted(set(given) - known)
    if unknown:
        raise ParameterError(f'{where}: task_options {unknown[0]!r}: unknown option; allowed: '
                             f'{", ".join(sorted(known))}')
    given.setdefault('time_limit_s', DEFAULT_TIME_LIMIT_S[name])
    values: dict[str, Any] = {}
    for key, value in given.items():
        default = getattr(TaskSettings, key)
        if isinstance(default, tuple):
            try:
                values[key] = tuple(float(x) + 0.0 for x in value)   # -0.0: 0.0
            except (TypeError, ValueError):
                values[key] = None
            if values[key] is None or len(values[key]) != len(default):
                raise ParameterError(f'{where}: task_options {key} = {value!r}: not '
                                     f'{len(default)} numbers')
        else:
            try:
                values[key] = float(value) + 0.0     # -0.0 as 0.0 (numpy's draws)
            except (TypeError, ValueError) as err:
                raise ParameterError(f'{where}: task_options {key} = {value!r}: not a '
                                     'number') from err
            if not math.isfinite(values[key]):
                raise ParameterError(f'{where}: task_options {key} = {value!r}: not finite')
    s = TaskSettings(name=name, **values)
    _check(s, params, where)
    return s


def _check(s: TaskSettings, params: DynamicsParams, where: str) -> None:
    def refuse(key: str, allowed: str) -> None:
        raise ParameterError(f'{where}: task_options {key} = {getattr(s, key)!r}: allowed: '
                             f'{allowed}')
    step_s = params.step_ns / NS
    if not s.time_limit_s >= 2 * step_s:
        refuse('time_limit_s', f'>= two control periods ({2 * step_s:g} s)')
    low, high = params.q_low[3], params.q_high[3]
    a, b = s.rope_length_m
    if not low <= a <= b <= high:
        refuse('rope_length_m', f'[low, high] with {low:g} <= low <= high <= {high:g} m '
               '(crane.winch_limits_m)')
    if not 0.0 <= s.initial_sway_deg < 60.0:
        refuse('initial_sway_deg', '0 <= value < 60 deg')
    if not 0.0 <= s.slew_rad[0] <= s.slew_rad[1]:
        refuse('slew_rad', '[low, high] with 0 <= low <= high rad')
    if not 0.0 <= s.transfer_fraction <= 1.0:
        refuse('transfer_fraction', '0 <= value <= 1')
    if not 0.0 <= s.gust_speed_m_per_s[0] <= s.gust_speed_m_per_s[1]:
        refuse('gust_speed_m_per_s', '[low, high] with 0 <= low <= high m/s')
    if not 0.0 <= s.gust_start_s[0] <= s.gust_start_s[1]:
        refuse('gust_start_s', '[low, high] with 0 <= low <= high s')
    if not s.gust_duration_s > 0.0:
        refuse('gust_duration_s', '> 0 s')
    if not all(r > 0.0 for r in s.reference_rates):
        refuse('reference_rates', 'four rates > 0 (rad/s, m/s, m/s, m/s)')
    if not s.ramp_s >= step_s:
        refuse('ramp_s', f'>= one control period ({step_s:g} s)')
    for key in ('position_tolerance_m', 'sway_tolerance_deg', 'rate_tolerance',
                'sway_scale_deg'):
        if not getattr(s, key) > 0.0:
            refuse(key, '> 0')


@dataclass(frozen=True)
class Episode:
    """What reset drew for one episode.

    Attributes:
        params: the crane and load of the episode (rope length, initial sway, gust drawn).
        p: its parameter vector.
        target_m: the hook's target (3,), world, m.
        q_target: the actuator positions at which the hook hangs at the target (4,).
        distance_ref_m: the cost's distance scale, m.
        reference: the reference motion (a duty cycle from t = 0).
        done_from_ns: the task cannot be done before this time (ns).
        end_ns: the time limit (ns).
        overrides: the crane_dynamics parameters (dotted names) that, over the environment's,
            give params (what a recorded episode stores).
    """

    params: DynamicsParams
    p: Vec
    target_m: Vec
    q_target: tuple[float, float, float, float]
    distance_ref_m: float
    reference: DutyCycle
    done_from_ns: int
    end_ns: int
    overrides: dict[str, Any]


def _pulse(travel: float, speed: float, ramp: float) -> tuple[Pulse, ...]:
    """One trapezoid pulse from t = 0 moving by travel at up to speed (none for no travel)."""
    if travel == 0.0:
        return ()
    length = max(abs(travel) / speed + ramp, 2.0 * ramp)
    return (Pulse(0.0, length, travel / (length - ramp), ramp),)


def rest_hook(params: DynamicsParams, q: tuple[float, float, float, float]) -> Vec:
    """Where the hook hangs at rest below the tip at actuator positions q (3,), m."""
    rest = dataclasses.replace(params, q0=q, initial=dataclasses.replace(
        params.initial, eta_m=0.0, xi_m=0.0, hook_depth=HookDepth.STATIC))
    hook, _ = initial_hook(rest, parameter_vector(rest))
    return hook


def draw(s: TaskSettings, params: DynamicsParams, rng: np.random.Generator) -> Episode:
    """An episode of task s on params, drawn with rng (the same draws in the same order for
    every task: rope length, sway angle and direction, then the task's own)."""
    length = float(rng.uniform(*s.rope_length_m))
    sway = math.radians(float(rng.uniform(0.0, s.initial_sway_deg)))
    heading = float(rng.uniform(-math.pi, math.pi))
    q0 = (params.q0[0], params.q0[1], params.q0[2], length)
    offset = length * math.sin(sway)
    initial = dataclasses.replace(params.initial, eta_m=offset * math.cos(heading),
                                  xi_m=offset * math.sin(heading), hook_depth=HookDepth.STATIC,
                                  hook_velocity_m_per_s=(0.0, 0.0, 0.0))
    overrides: dict[str, Any] = {
        'crane.initial_rope_length_m': length, 'initial_load.eta_m': initial.eta_m,
        'initial_load.xi_m': initial.xi_m, 'initial_load.hook_depth': 'static',
        'initial_load.hook_velocity_m_per_s': [0.0, 0.0, 0.0]}
    wind = params.wind
    done_from = 0.0
    q_target = q0
    if s.name == 'slew':
        angle = float(rng.uniform(*s.slew_rad)) * (1.0 if rng.uniform() < 0.5 else -1.0)
        q_target = (q0[0] + angle, q0[1], q0[2], q0[3])
    elif s.name == 'transfer':
        f = s.transfer_fraction
        angle = float(rng.uniform(-s.slew_rad[1], s.slew_rad[1]))
        inner = []
        for i in (1, 2):
            mid = 0.5 * (params.q_low[i] + params.q_high[i])
            half = 0.5 * f * (params.q_high[i] - params.q_low[i])
            inner.append(float(rng.uniform(mid - half, mid + half)))
        q_target = (q0[0] + angle, inner[0], inner[1], float(rng.uniform(*s.rope_length_m)))
    else:
        speed = float(rng.uniform(*s.gust_speed_m_per_s))
        start = float(rng.uniform(*s.gust_start_s))
        direction = float(rng.uniform(-180.0, 180.0))
        wind = dataclasses.replace(wind, drag=True, gust_speed_m_per_s=speed,
                                   direction_rad=math.radians(direction), gust_start_s=start,
                                   gust_duration_s=s.gust_duration_s)
        overrides |= {'wind.drag': True, 'wind.gust_speed_m_per_s': speed,
                      'wind.direction_deg': direction, 'wind.gust_start_s': start,
                      'wind.gust_duration_s': s.gust_duration_s}
        done_from = start + s.gust_duration_s
    episode_params = dataclasses.replace(params, q0=q0, initial=initial, wind=wind)
    pulses = tuple(_pulse(q_target[i] - q0[i], s.reference_rates[i], s.ramp_s)
                   for i in range(4))
    reference = DutyCycle(pulses, s.time_limit_s, params.rate_hz, False)
    target = rest_hook(episode_params, q_target)
    start_hook = rest_hook(episode_params, q0)
    distance = max(float(np.linalg.norm(target - start_hook)), MIN_DISTANCE_REF_M)
    return Episode(episode_params, parameter_vector(episode_params), target, q_target,
                   distance, reference, to_ns(done_from), to_ns(s.time_limit_s), overrides)
