"""What a controller is given and measures: its setup (ControlSetup), the record of one control
period, the rope angles' rates, and the sensors' realism (noise, delay).

The record holds only what a real controller could measure on the crane (the actuators'
positions and rates, the rope angle from the vertical with its radial and tangential parts and
their rates, the hook position) and the reference motion it should follow. Offline it is built
from the model's output row; through ROS from the topics joint_states, load/sway,
load/sway_rate and load/hook, which crane_dynamics fills from the same row with the same
functions, so both see the same numbers.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from crane_sim.model import kernels as kn
from crane_sim.model import schema
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import NS, actuator_state

Vec = npt.NDArray[np.float64]

_OUT = kn.OUTPUTS
CONTROLLER_NODE = schema.ANTISWAY_NODE


class Reference(NamedTuple):
    """The reference motion at one time: actuator positions (4,) rad or m, rates (4,) rad/s or
    m/s, accelerations (4,) rad/s^2 or m/s^2, in the order of schema.ACTUATORS."""

    position: Vec
    rate: Vec
    accel: Vec


@dataclass(frozen=True)
class ControlSetup:
    """What a controller is built from.

    Attributes:
        params: the crane and load (the model a design may rest on).
        cycle: the reference motion: the duty cycle of control_profiles' parameters (shaped by
            its shaper).
        period_ns: the control period, ns (the crane's step).
        max_rates: the largest |rate| of each actuator (4,), rad/s or m/s (max_rate.*).
        settings: the checked antisway_controller parameters (schema.ANTISWAY_CONTROLLER).
        max_accels: the largest |acceleration| of each drive (4,), rad/s^2 or m/s^2
            (max_accel.*; infinity: none): the crane ramps a command that asks for more at
            that acceleration (model.drives).
    """

    params: DynamicsParams
    cycle: DutyCycle
    period_ns: int
    max_rates: tuple[float, ...]
    settings: schema.Values
    max_accels: tuple[float, ...] = (math.inf,) * 4

    @property
    def period_s(self) -> float:
        """The control period, s."""
        return self.period_ns / NS

    def reference(self, t_ns: int, cycle: DutyCycle | None = None) -> Reference:
        """The reference motion at t_ns (ns since the run's start): of the duty cycle, or of
        cycle (a controller's own version of it, e.g. shaped)."""
        cycle = cycle or self.cycle
        tau = t_ns / NS
        if cycle.repeat:
            tau = math.fmod(tau, cycle.duration_s)
        return Reference(*actuator_state(cycle, self.params.q0, tau))


@dataclass(frozen=True)
class Measurement:
    """What the controller knows at the stamp t_ns of one control period.

    Attributes:
        t_ns: the measurements' stamp, ns (simulation time).
        period_ns: the control period, ns: the command computed from this record is stamped
            t_ns + period_ns and holds the actuator rates at that time.
        position: actuator positions (4,), rad or m (phi, s, L, l).
        rate: actuator rates (4,), rad/s or m/s.
        sway: radial sway, tangential sway, rope angle from the vertical (3,), rad.
        sway_rate: their rates (3,), rad/s.
        hook: the hook (the rope's lower end) in the world frame (3,), m.
        reference: the reference motion at t_ns.
        reference_next: the reference motion at t_ns + period_ns (the command's stamp).
    """

    t_ns: int
    period_ns: int
    position: Vec
    rate: Vec
    sway: Vec
    sway_rate: Vec
    hook: Vec
    reference: Reference
    reference_next: Reference

    @property
    def t_s(self) -> float:
        """The stamp, s."""
        return self.t_ns / 1e9

    @property
    def period_s(self) -> float:
        """The control period, s."""
        return self.period_ns / 1e9


def sway_rates(rows: Vec) -> Vec:
    """The rates of the radial sway, tangential sway and rope angle (n, 3) or (3,), rad/s, of
    output rows (n, N_OUT) or one row (N_OUT,) (kernels.sway_rates_row: the environments'
    observation computes the same, compiled)."""
    table = np.ascontiguousarray(np.atleast_2d(rows), dtype=np.float64)
    out = np.empty((table.shape[0], 3))
    kn.sway_rates_table(table, out)
    return out if np.ndim(rows) == 2 else out[0]


def measure(row: Vec, t_ns: int, period_ns: int, reference: Reference,
            reference_next: Reference) -> Measurement:
    """The record of one output row (N_OUT,) of the model, exact (no noise, no delay)."""
    return Measurement(
        t_ns, period_ns, row[_OUT.slice('q')].copy(), row[_OUT.slice('q_rate')].copy(),
        row[_OUT.slice('sway')].copy(), sway_rates(row), row[_OUT.slice('hook')].copy(),
        reference, reference_next)


@dataclass(frozen=True)
class SensorSettings:
    """Sensor realism: noise standard deviations per signal (units as Measurement's), the
    noise's seed, and the delay in control periods."""

    seed: int = 0
    position_std: float = 0.0
    rate_std: float = 0.0
    sway_std_rad: float = 0.0
    sway_rate_std_rad_per_s: float = 0.0
    hook_std_m: float = 0.0
    delay_periods: int = 0

    @classmethod
    def from_values(cls, v: schema.Values) -> SensorSettings:
        """From checked antisway_controller parameters (schema.ANTISWAY_CONTROLLER)."""
        return cls(v.integer('noise.seed'), v.num('noise.position_std'),
                   v.num('noise.rate_std'), v.num('noise.sway_std_rad'),
                   v.num('noise.sway_rate_std_rad_per_s'), v.num('noise.hook_std_m'),
                   v.integer('delay_periods'))

    @property
    def noisy(self) -> bool:
        """Whether any signal has noise."""
        return any(x > 0.0 for x in (self.position_std, self.rate_std, self.sway_std_rad,
                                     self.sway_rate_std_rad_per_s, self.hook_std_m))


class Sensors:
    """The measurements as the controller receives them: exact records in, each with seeded
    Gaussian noise added, out delay_periods control periods later (until then the first record
    is repeated). One instance per run; the same seed gives the same noise offline and in the
    node, which draw in the same order (one record per control period)."""

    def __init__(self, settings: SensorSettings) -> None:
        self.settings = settings
        self._rng = np.random.default_rng(settings.seed)
        self._queue: deque[Measurement] = deque()

    def __call__(self, exact: Measurement) -> Measurement:
        """The record the controller gets at exact.t_ns (stamped delay_periods earlier)."""
        noisy = self._noisy(exact) if self.settings.noisy else exact
        if not self._queue:
            self._queue.extend([noisy] * self.settings.delay_periods)
        self._queue.append(noisy)
        return self._queue.popleft()

    def _noisy(self, m: Measurement) -> Measurement:
        st, rng = self.settings, self._rng

        def add(x: Vec, std: float) -> Vec:
            return x + rng.normal(0.0, std, x.shape) if std > 0.0 else x

        return replace(m, position=add(m.position, st.position_std),
                       rate=add(m.rate, st.rate_std), sway=add(m.sway, st.sway_std_rad),
                       sway_rate=add(m.sway_rate, st.sway_rate_std_rad_per_s),
                       hook=add(m.hook, st.hook_std_m))

