"""The feedback anti-sway controller: it follows the reference motion and damps the sway by
pole placement on the linearised crane-pendulum model, scheduled on the rope length and the
boom's configuration (docs/control.md).

The model of one swing plane: the boom tip moves horizontally by the actuators, the load swings
below it as a pendulum of the load's slowest sway mode w (shaping.sway_modes: the particle's
pendulum, the rigid body's first compound-pendulum mode), of equivalent length l_e = g / w^2:

    theta'' = -w^2 theta - a_tip / l_e,

theta the sway in the plane (radial or tangential, positive away from the slew axis or towards
+slew), a_tip the tip's acceleration in that plane. Tangentially a_tip = R phi'' (R the tip's
distance from the slew axis); radially a_tip = dR/ds s'' + dR/dL L'' (luffing cylinder and
telescope). The actuators are driven by rate commands that ramp across the control period, so
over a period each actuator's acceleration u is constant: the model discretised with u held
(exactly what the crane integrates) is, per plane,

    x = (e, e', theta, theta'),  e = the actuator's (or the radial combination's) error from the
    reference motion,  x_{k+1} = A x_k + B (u_k - a_ref),

and the command is u_k = a_ref - K x_k, K placing the closed-loop poles of A - B K at
z = exp(s dt): the sway pair at s = w_s (-zeta_s +- j sqrt(1 - zeta_s^2)), w_s = f_s w, and the
tracking pair at w_t = f_t w with zeta_t (Ackermann's formula: one input per loop). The radial
plane has two actuators for one direction: the radial combination e_R = dR/ds e_s + dR/dL e_L
gets the four-state design, the combination that leaves the tip's radius unchanged a tracking
loop of its own, both split over the two actuators in proportion to their rate limits. The
winch follows its reference with a tracking loop. Rates are held within rate_margin times the
max_rate.* limits, and each period's change of rate from the last command within rate_margin
times what max_accel.* lets a drive change in a period. The gains are recomputed as the rope
length and the boom move (the rope length rounded to 1 cm, the cylinder and telescope to 1 mm:
a few hundred designs in a run).
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from crane_sim.control.measurement import ControlSetup, Measurement
from crane_sim.errors import ParameterError
from crane_sim.model.enums import InputShaper
from crane_sim.model.params import DynamicsParams
from crane_sim.model.shaping import shape_cycle, sway_modes

Vec = npt.NDArray[np.float64]

EI_TOLERANCE = 0.05
"""The residual vibration of the ei reference shaper at its design frequency."""


def pendulum_model(omega_rad_per_s: float, gain_m: float,
                   gravity_m_per_s2: float) -> tuple[Vec, Vec]:
    """The continuous model (A (4, 4), B (4,)) of one swing plane: x = (e, e', theta, theta'),
    input the actuator's acceleration; gain_m: the tip's displacement per unit of the actuator
    (m/rad for the slew, m/m radially); omega: the sway frequency, rad/s; the equivalent
    pendulum's length l_e = g / omega^2 (g in m/s^2)."""
    a = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                  [0.0, 0.0, -omega_rad_per_s ** 2, 0.0]])
    b = np.array([0.0, 1.0, 0.0, -gain_m * omega_rad_per_s ** 2 / gravity_m_per_s2])
    return a, b


def discretise(omega_rad_per_s: float, gain_m: float, gravity_m_per_s2: float,
               dt_s: float) -> tuple[Vec, Vec]:
    """pendulum_model with the input held over dt_s (s), exactly: (A_d (4, 4), B_d (4,))."""
    w, c = omega_rad_per_s, gain_m * omega_rad_per_s ** 2 / gravity_m_per_s2
    cw, sw = math.cos(w * dt_s), math.sin(w * dt_s)
    a = np.array([[1.0, dt_s, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, cw, sw / w],
                  [0.0, 0.0, -w * sw, cw]])
    b = np.array([0.5 * dt_s * dt_s, dt_s, -c * (1.0 - cw) / (w * w), -c * sw / w])
    return a, b


def ackermann(a: Vec, b: Vec, poles: Vec) -> Vec:
    """The gain K (n,) that gives A - B K the poles (n,) (repeated ones allowed).

    Raises:
        ParameterError: the pair (A, B) is not controllable.
    """
    n = len(a)
    ctrb = np.column_stack([np.linalg.matrix_power(a, i) @ b for i in range(n)])
    if np.linalg.cond(ctrb) > 1e12:
        raise ParameterError('feedback: the linear model is not controllable (no sway to damp '
                             'or no actuator moving the tip)')
    coeffs = np.real(np.poly(poles))
    p_a = sum(c * np.linalg.matrix_power(a, n - i) for i, c in enumerate(coeffs))
    last = np.zeros(n)
    last[-1] = 1.0
    return np.asarray(np.linalg.solve(ctrb.T, last) @ p_a)


def pole_pair(omega_rad_per_s: float, zeta: float) -> Vec:
    """The continuous poles (2,) of a second-order mode of natural frequency omega (rad/s) and
    damping ratio zeta."""
    root = np.sqrt(complex(zeta * zeta - 1.0))
    return np.array([omega_rad_per_s * (-zeta + root), omega_rad_per_s * (-zeta - root)])


class Feedback:
    """The feedback anti-sway controller (the module docstring); parameters feedback.*.

    Raises:
        ParameterError: zero gravity (nothing sways: no model to design on).
    """

    def __init__(self, setup: ControlSetup) -> None:
        v = setup.settings
        if setup.params.gravity_m_per_s2 <= 0.0:
            raise ParameterError(
                f'feedback: gravity_m_per_s2 = {setup.params.gravity_m_per_s2:g} m/s^2: the '
                'load does not sway, there is no model to design on; allowed: > 0, or another '
                'controller')
        self.setup = setup
        self.params = setup.params
        self.dt = setup.period_s
        self.length_factor = v.num('feedback.tuning_rope_length_factor')
        self.sway = (v.num('feedback.sway_frequency_factor'), v.num('feedback.sway_damping_ratio'))
        self.tracking = (v.num('feedback.tracking_frequency_factor'),
                         v.num('feedback.tracking_damping_ratio'))
        self.limits = np.array(setup.max_rates) * v.num('feedback.rate_margin')
        self.reach = np.array(setup.max_accels) * v.num('feedback.rate_margin') * self.dt
        """The largest change of rate a period (4,), rad/s or m/s."""
        shaper = v.choice('feedback.reference_shaper', InputShaper)
        self.cycle = shape_cycle(setup.cycle, setup.params, shaper, EI_TOLERANCE,
                                 self.length_factor)
        self._design = lru_cache(maxsize=4096)(self._gains)
        self._sway_ref = np.zeros((2, 2))     # (tangential, radial) x (theta, theta')
        self._next_ns: int | None = None
        self._last = np.zeros(4)              # the last command's rates

    # -- the design ---------------------------------------------------------------------------

    def sway_frequency(self, rope_length_m: float, radial: bool) -> float:
        """The slowest sway mode (rad/s) the design rests on, for the rope length (m) times
        tuning_rope_length_factor, swinging radially or tangentially (the body turning with the
        slew: its swing axes as at the initial slew angle)."""
        phi = self.params.q0[0]
        c, s = math.cos(phi), math.sin(phi)
        axis = (-s, c, 0.0) if radial else (c, s, 0.0)
        return sway_modes(self.params, self.length_factor * rope_length_m, axis)[0]

    def targets(self, omega: float) -> tuple[Vec, Vec]:
        """The discrete closed-loop poles (z) of the sway loop (4,) and of a tracking loop (2,)
        for a load swinging at omega (rad/s)."""
        sway = pole_pair(self.sway[0] * omega, self.sway[1])
        track = pole_pair(self.tracking[0] * omega, self.tracking[1])
        return np.exp(np.concatenate([sway, track]) * self.dt), np.exp(track * self.dt)

    def plane(self, omega: float, gain_m: float) -> tuple[Vec, Vec, Vec]:
        """One swing plane discretised over the period and its gain: (A_d (4, 4), B_d (4,),
        K (4,)), x = (e, e', theta, theta') to the actuator's acceleration."""
        a, b = discretise(omega, gain_m, self.params.gravity_m_per_s2, self.dt)
        return a, b, ackermann(a, b, self.targets(omega)[0])

    def tracking_gain(self, omega: float) -> Vec:
        """K (2,) of a tracking loop (e, e') of a double integrator."""
        a = np.array([[1.0, self.dt], [0.0, 1.0]])
        b = np.array([0.5 * self.dt * self.dt, self.dt])
        return ackermann(a, b, self.targets(omega)[1])

    def _gains(self, key: tuple[float, ...]) -> Design:
        length, s, telescope = key
        radius, d_radius = tip_radius(self.params, s, telescope)
        omega_t = self.sway_frequency(length, radial=False)
        omega_r = self.sway_frequency(length, radial=True)
        # The radial split: directions in (s, L) scaled by the rate limits. A drive whose
        # limit is 0 (held still: an environment driving only some actuators) takes no part;
        # with one radial drive left there is no combination that keeps the radius, with none
        # no radial command at all.
        scale = self.limits[1:3]
        jz = d_radius * scale
        reach = float(jz @ jz)
        along = scale * jz / reach if reach > 0.0 else np.zeros(2)   # the radius by 1 m
        across = scale * np.array([-jz[1], jz[0]])     # leaves the radius unchanged
        norm = float(np.linalg.norm(across))
        across = across / norm if norm > 0.0 else np.zeros(2)
        split = np.column_stack([along, across])       # (s, L) = split @ (e_R, e_N)
        unsplit = np.linalg.inv(split) if norm > 0.0 else np.linalg.pinv(split)
        return Design(self.plane(omega_t, radius), self.plane(omega_r, 1.0),
                      self.tracking_gain(omega_r), self.tracking_gain(omega_t), split,
                      unsplit, radius, d_radius, min(omega_t, omega_r))

    # -- the command --------------------------------------------------------------------------

    def command(self, m: Measurement) -> Vec:
        """The rates at the command's stamp (4,): the shaped reference's rates plus the
        feedback on the errors from the shaped reference and on the sway beyond the sway the
        linear model predicts for that reference."""
        q, v = m.position, m.rate
        d = self._design((round(float(q[3]), 2), round(float(q[1]), 3), round(float(q[2]), 3)))
        if self._next_ns != m.t_ns:
            self._sway_ref[:] = 0.0      # the first period, or the clock jumped: at rest
            self._last = np.array(v, dtype=float)
        self._next_ns = m.t_ns + m.period_ns
        ref = self.setup.reference(m.t_ns, self.cycle)
        nxt = self.setup.reference(m.t_ns + m.period_ns, self.cycle)
        e, e_rate = q - ref.position, v - ref.rate
        ff = (nxt.rate - ref.rate) / self.dt           # the reference's acceleration
        sway = np.array([m.sway[1], m.sway[0]]) - self._sway_ref[:, 0]
        sway_rate = np.array([m.sway_rate[1], m.sway_rate[0]]) - self._sway_ref[:, 1]
        u = ff.copy()
        u[0] -= d.tangential[2] @ np.array([e[0], e_rate[0], sway[0], sway_rate[0]])
        radial, radial_rate = d.unsplit @ e[1:3], d.unsplit @ e_rate[1:3]
        u_radial = -d.radial[2] @ np.array([radial[0], radial_rate[0], sway[1], sway_rate[1]])
        u_null = -d.null @ np.array([radial[1], radial_rate[1]])
        u[1:3] += d.split @ np.array([u_radial, u_null])
        u[3] -= d.winch @ np.array([e[3], e_rate[3]])
        # The sway the linear model predicts for the reference, one period on; once the
        # reference rests in a plane it fades at the closed-loop sway's rate, so that what the
        # shaper leaves (detuned by rounding to the period) is damped, not followed.
        fade = math.exp(-self.sway[0] * self.sway[1] * d.omega * self.dt)
        moving = (np.abs(nxt.rate) + np.abs(ref.rate)) > 0.0
        for j, (plane, accel, own) in enumerate((
                (d.tangential, ff[0], moving[0]),
                (d.radial, float(d.d_radius @ ff[1:3]), moving[1] or moving[2]))):
            a, b, _ = plane
            self._sway_ref[j] = a[2:, 2:] @ self._sway_ref[j] + b[2:] * accel
            if not own:
                self._sway_ref[j] *= fade
        # The drives' acceleration limits bound the change from the last command (the rate
        # the drive holds now), then the rate limits the rate.
        rates = np.clip(v + u * self.dt, self._last - self.reach, self._last + self.reach)
        self._last = np.clip(rates, -self.limits, self.limits)
        return self._last.copy()


class Design(NamedTuple):
    """The gains at one configuration: each swing plane's (A_d, B_d, K), the tracking gains
    of the radial combination that leaves the radius unchanged and of the winch, the radial
    split (s, L) = split @ (e_R, e_N) and its inverse, the tip radius R (m) and (dR/ds, dR/dL),
    the slower sway frequency of the two planes (rad/s).
    """

    tangential: tuple[Vec, Vec, Vec]
    radial: tuple[Vec, Vec, Vec]
    null: Vec
    winch: Vec
    split: Vec
    unsplit: Vec
    radius_m: float
    d_radius: Vec
    omega: float


def tip_radius(params: DynamicsParams, cylinder_m: float,
               telescope_m: float) -> tuple[float, Vec]:
    """The boom tip's distance from the slew axis R (m) and its derivatives (dR/ds, dR/dL) (2,)
    at luffing cylinder length s and telescope length L (m)."""
    crane = params.crane
    alpha = crane.boom_angle(cylinder_m)
    a, d = crane.cylinder_base_distance_m, crane.cylinder_boom_distance_m
    gamma = alpha + crane.cylinder_base_angle_rad
    d_alpha = cylinder_m / (a * d * math.sin(gamma))
    hx, hy, _ = crane.heel_pivot_m
    x = hx + telescope_m * math.cos(alpha)
    radius = math.hypot(x, hy)
    d_x = np.array([-telescope_m * math.sin(alpha) * d_alpha, math.cos(alpha)])
    return radius, d_x * (x / radius)
