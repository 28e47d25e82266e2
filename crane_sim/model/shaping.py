"""Input shaping of the duty cycle: each pulse convolved with the impulses of a shaper tuned to
the load's sway.

A shaper is a few impulses of positive amplitudes A_i summing to one at times t_i (the first at
0). Convolving a trapezoid pulse with it gives the same trapezoid, scaled by A_i and delayed by
t_i, summed over i: the shaped command is again a sum of trapezoid pulses, so it is continuous,
never faster nor more accelerated than the raw pulse, travels as far, and goes through the same
feasibility check and the same integrators. A linear, undamped oscillator of frequency w left
at rest by the raw pulse swings after the shaped one with V(w) = |sum_i A_i exp(i w t_i)| times
the raw pulse's residual amplitude (the residual vibration).

The sway frequencies come from the commanded configuration at the start of each move (the rope
length l of the unshaped cycle there, plus the rope's static stretch m g / k): the pendulum
sqrt(g / (l + m g / k)) for the particle; for the rigid body, the two normal modes of the
compound pendulum (the rope, and the body about its hook-up point) in the plane of the swing
(tangential for a slew, radial for the others), of the body's initial orientation. The winch
changes l while it moves: its shaper is tuned to the length at the middle of its move, which
for ZVD gives the least worst-case residual vibration over the frequencies the move spans
(docs/antisway.md gives the figures). Impulse times are rounded to the command period, so the
node's sampled commands hold the shaped profile exactly and offline and ROS runs agree: each
mode's half period is rounded down, which detunes the shaper by under 2 % at 50 Hz (ZVD then
leaves under 0.1 % of the raw sway) and never lengthens the move.
"""
from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from crane_sim.errors import ParameterError
from crane_sim.model import schema
from crane_sim.model.enums import Body, Coupling, InputShaper, RopeModel
from crane_sim.model.params import DutyCycle, DynamicsParams, Pulse
from crane_sim.model.profiles import actuator_state
from crane_sim.model.rotations import bryant_matrix
from crane_sim.model.schema import ACTUATORS

TWO_MODE = (InputShaper.ZVD2,)
"""Shapers that need two sway modes (the rigid body's compound pendulum)."""


@dataclass(frozen=True)
class Shaper:
    """Impulses of amplitudes (positive, sum 1) at times_s (s, increasing, the first 0)."""

    amplitudes: tuple[float, ...]
    times_s: tuple[float, ...]

    @property
    def duration_s(self) -> float:
        """Time from the first to the last impulse: the move-time penalty, s."""
        return self.times_s[-1]

    def residual_vibration(self, omega_rad_per_s: float) -> float:
        """V(w) = |sum_i A_i exp(i w t_i)|: the undamped residual sway of an oscillator of
        frequency omega (rad/s) after a shaped move, relative to the raw move's."""
        return abs(sum(a * cmath.exp(1j * omega_rad_per_s * t)
                       for a, t in zip(self.amplitudes, self.times_s)))

    def convolve(self, other: Shaper) -> Shaper:
        """This shaper followed by other (impulses at equal times merged)."""
        merged: dict[float, float] = {}
        for a, t in zip(self.amplitudes, self.times_s):
            for b, u in zip(other.amplitudes, other.times_s):
                key = round(t + u, 12)
                merged[key] = merged.get(key, 0.0) + a * b
        times = sorted(merged)
        return Shaper(tuple(merged[t] for t in times), tuple(times))


def half_period(omega_rad_per_s: float, grid_s: float = 0.0) -> float:
    """Half the period of a mode (s), rounded down to a multiple of grid_s (s; 0: exact): a
    shaper on the grid never lasts longer than the exact one."""
    half = math.pi / omega_rad_per_s
    return max(1, math.floor(half / grid_s + 1e-9)) * grid_s if grid_s > 0.0 else half


def zv(omega_rad_per_s: float, grid_s: float = 0.0) -> Shaper:
    """Zero vibration: 1/2, 1/2 half a period apart; V(w) = |cos(pi w / (2 w_d))|."""
    half = half_period(omega_rad_per_s, grid_s)
    return Shaper((0.5, 0.5), (0.0, half))


def zvd(omega_rad_per_s: float, grid_s: float = 0.0) -> Shaper:
    """Zero vibration and derivative: 1/4, 1/2, 1/4 half a period apart;
    V(w) = cos^2(pi w / (2 w_d))."""
    half = half_period(omega_rad_per_s, grid_s)
    return Shaper((0.25, 0.5, 0.25), (0.0, half, 2.0 * half))


def ei(omega_rad_per_s: float, tolerance: float, grid_s: float = 0.0) -> Shaper:
    """Extra insensitive: V(w_d) = tolerance, zero on both sides of w_d, over one period."""
    half = half_period(omega_rad_per_s, grid_s)
    return Shaper(((1.0 + tolerance) / 4.0, (1.0 - tolerance) / 2.0, (1.0 + tolerance) / 4.0),
                  (0.0, half, 2.0 * half))


def design(name: InputShaper, omegas_rad_per_s: tuple[float, ...], ei_tolerance: float,
           grid_s: float = 0.0) -> Shaper:
    """The shaper called name for sway modes omegas (rad/s, slowest first).

    zv, zvd and ei are tuned to the slowest mode; zvd2 is ZVD on the two slowest, convolved.
    With grid_s (s) each mode's half period is rounded down to a multiple of it, so every
    impulse falls on the command grid and the shaper is only detuned, by under grid_s / half.
    """
    w = omegas_rad_per_s
    if name is InputShaper.NONE:
        return Shaper((1.0,), (0.0,))
    if name is InputShaper.ZV:
        return zv(w[0], grid_s)
    if name is InputShaper.ZVD:
        return zvd(w[0], grid_s)
    if name is InputShaper.EI:
        return ei(w[0], ei_tolerance, grid_s)
    if name is InputShaper.ZVD2:
        return zvd(w[0], grid_s).convolve(zvd(w[1], grid_s))
    raise ValueError(f'no shaper {name!r}')


def static_stretch_m(params: DynamicsParams) -> float:
    """The rope's stretch under the static load, m g / k (m; 0 for the rigid rope)."""
    if params.rope.model is not RopeModel.ELASTIC:
        return 0.0
    return params.load.mass_kg * params.gravity_m_per_s2 / params.rope.stiffness_n_per_m


def sway_modes(params: DynamicsParams, rope_length_m: float,
               swing_axis: tuple[float, float, float]) -> tuple[float, ...]:
    """The load's linear sway frequencies (rad/s, slowest first) on an unstretched rope length.

    Args:
        params: the crane and load.
        rope_length_m: unstretched rope length l, m (the static stretch is added).
        swing_axis: horizontal unit vector, world, about which the load swings (for a radial
            swing the tangential direction, and the other way round).
    Returns:
        The particle: (sqrt(g / (l + m g / k)),). The rigid body, full coupling: the two
        eigenfrequencies of the compound pendulum (massless rope of length l + m g / k, body
        of mass m, hook-up point to centre of mass a, inertia J about the axis through the
        centre of mass); one_way coupling: the hook's pendulum and sqrt(m g a / (J + m a^2)),
        the body about its moving hook-up point.
    """
    g, m = params.gravity_m_per_s2, params.load.mass_kg
    rope = rope_length_m + static_stretch_m(params)
    pendulum = math.sqrt(g / rope)
    if params.load.model is Body.PARTICLE:
        return (pendulum,)
    rot = bryant_matrix(*params.initial.bryant_angles_rad)
    axis = rot.T @ np.asarray(swing_axis, dtype=float)
    inertia = float(axis @ params.load.inertia_centre() @ axis)
    a = float(np.linalg.norm(params.load.hook_offset()))
    if params.load.coupling is Coupling.ONE_WAY:
        return tuple(sorted((pendulum, math.sqrt(m * g * a / (inertia + m * a * a)))))
    mass = np.array([[m * rope * rope, m * rope * a], [m * rope * a, m * a * a + inertia]])
    stiffness = np.diag([m * g * rope, m * g * a])
    squares = np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real
    return tuple(float(w) for w in np.sqrt(np.sort(squares)))


def move_modes(params: DynamicsParams, cycle: DutyCycle, actuator: int,
               pulse: Pulse, rope_length_factor: float = 1.0) -> tuple[float, ...]:
    """The sway modes (rad/s) a pulse of actuator (index in ACTUATORS) is shaped for: at the
    commanded configuration of the unshaped cycle at the pulse's start (for the winch, at its
    middle), the swing tangential for the slew and radial for the others, on the rope length
    there times rope_length_factor (1: the true length)."""
    t = 0.5 * (pulse.start_s + pulse.stop_s) if ACTUATORS[actuator] == 'winch' else pulse.start_s
    q, _, _ = actuator_state(cycle, params.q0, t)
    phi = float(q[0])
    radial = (math.cos(phi), math.sin(phi), 0.0)
    tangential = (-math.sin(phi), math.cos(phi), 0.0)
    # The slew swings the load tangentially, about the radial axis; the others radially.
    return sway_modes(params, rope_length_factor * float(q[3]),
                      radial if ACTUATORS[actuator] == 'slew' else tangential)


def shaper_settings(control: dict[str, Any]) -> tuple[InputShaper, float, float]:
    """(shaper, EI tolerance, tuning rope length factor) of control_profiles parameters
    (dotted names), checked.

    Raises:
        ParameterError: as schema.resolve.
    """
    v = schema.resolve(schema.CONTROL_PROFILES, control, schema.CONTROL_NODE)
    return (v.choice('shaper', InputShaper), v.num('shaper_ei_tolerance'),
            v.num('tuning_rope_length_factor'))


def shape_cycle(cycle: DutyCycle, params: DynamicsParams | None, shaper: InputShaper,
                ei_tolerance: float, rope_length_factor: float = 1.0) -> DutyCycle:
    """The duty cycle with every pulse convolved with the shaper tuned to its move.

    A shaped pulse ends later than the raw one by the shaper's duration; the cycle is
    lengthened to its last shaped pulse where that ends after it (a return leg included).

    Args:
        cycle: the raw duty cycle.
        params: the crane and load the sway frequencies come from; None: not known.
        shaper: the input shaper.
        ei_tolerance: the EI shaper's residual vibration at its design frequency.
        rope_length_factor: the shaper is tuned for the rope length times this.
    Raises:
        ParameterError: a shaper without the crane's parameters, one that needs two sway modes
            on a load with one (zvd2 on the particle), or no sway to shape (zero gravity).
    """
    if shaper is InputShaper.NONE:
        return cycle
    if params is None:
        raise ParameterError(
            f"parameter shaper = '{shaper}': the sway frequencies need the crane and load, and "
            'the params files hold no crane_dynamics section; allowed: shaper none, or params '
            'files with the crane_dynamics section')
    if params.gravity_m_per_s2 <= 0.0:
        raise ParameterError(
            f"parameter shaper = '{shaper}': with gravity_m_per_s2 = "
            f'{params.gravity_m_per_s2:g} m/s^2 the load does not sway, there is no frequency '
            'to shape for; allowed: shaper none, or gravity_m_per_s2 > 0')
    if shaper in TWO_MODE and params.load.model is not Body.RIGID_BODY:
        raise ParameterError(
            f"parameter shaper = '{shaper}': a two-mode shaper for the rope-and-body double "
            f"pendulum, and load.model = '{params.load.model}' sways in one mode; allowed: "
            f'{", ".join(s.text for s in InputShaper if s not in TWO_MODE)} for the particle')
    period = 1.0 / cycle.rate_hz
    pulses, end = [], cycle.duration_s
    for i, own in enumerate(cycle.pulses):
        shaped = []
        for pulse in own:
            modes = move_modes(params, cycle, i, pulse, rope_length_factor)
            impulses = design(shaper, modes, ei_tolerance, period)
            for a, t in zip(impulses.amplitudes, impulses.times_s):
                shaped.append(Pulse(pulse.start_s + t, pulse.stop_s + t,
                                    a * pulse.peak_velocity, pulse.ramp_s))
                end = max(end, pulse.stop_s + t)
        pulses.append(tuple(shaped))
    leg = cycle.return_leg_s + (end - cycle.duration_s) if cycle.return_leg_s else 0.0
    return replace(cycle, pulses=tuple(pulses), duration_s=end, return_leg_s=leg)


def commanded_cycle(control: dict[str, Any], params: DynamicsParams | None) -> DutyCycle:
    """The duty cycle control_profiles commands (and offline runs integrate): the pulses of
    its parameters, shaped by its shaper for the crane and load of params.

    Raises:
        ParameterError: as DutyCycle.from_parameters and shape_cycle.
    """
    shaper, tolerance, factor = shaper_settings(control)
    return shape_cycle(DutyCycle.from_parameters(control), params, shaper, tolerance, factor)
