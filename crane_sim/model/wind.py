"""Wind and air drag (docs/model.md section 10).

Air drag is switched on explicitly (``wind.drag``); without it nothing here runs and every
result is the same as without these parameters, to the last bit. The wind is horizontal and
uniform: w(t) = (W_mean + G(t)) (cos psi_w, sin psi_w, 0), G the 1-cosine gust; a live wind
(the dynamics node's ``wind`` topic) replaces it while fresh (``LiveWind``). The box takes
F_d = 1/2 rho C_d (b c |v_bx| + a c |v_by| + a b |v_bz|) v_r at its centre of mass, v_r = w - v
and v_b = R^T v_r; the hook block F_K = 1/2 rho C_d,K (pi d_K^2 / 4) |v_r| v_r; the rope none.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from crane_sim.model._jit import local, njit
from crane_sim.model.layout import Layout
from crane_sim.model.rotations import to_body
from crane_sim.model.vectors import (
    N_P,
    P_BLOCK_DRAG,
    P_BOX_DRAG,
    P_DRAG_ON,
    P_GUST,
    P_GUST_T,
    P_GUST_T0,
    P_WIND_DIR,
    P_WIND_LIVE,
    P_WIND_LIVE_ON,
    P_WIND_MEAN,
)

Vec = npt.NDArray[np.float64]
COLUMNS = Layout(
    ('drag', 3, 'air drag on the load, world (0 with drag off)', 'N'),
    ('block_drag', 3, 'air drag on the hook block, world (0 with drag off)', 'N'),
    ('wind', 3, 'the wind in effect, world (0 with drag off)', 'm/s'),
)
"""The drag's output columns (outputs.OUTPUTS)."""


@dataclass(frozen=True)
class WindParams:
    """wind.*: the drag switch, the mean wind and its gust, the air and the drag coefficients.

    Speeds m/s, direction rad (psi_w, where the air moves towards, from +x counter-clockwise),
    times s, density kg/m^3, live_timeout_s the freshness window of the live wind (s of
    simulation time).
    """

    drag: bool = False
    mean_speed_m_per_s: float = 0.0
    direction_rad: float = 0.0
    gust_speed_m_per_s: float = 0.0
    gust_start_s: float = 0.0
    gust_duration_s: float = 4.0
    air_density_kg_per_m3: float = 1.225
    drag_coefficient: float = 1.05
    block_drag_coefficient: float = 0.47
    block_diameter_m: float = 0.10
    live_timeout_s: float = 2.0

    def at(self, t_s: float) -> Vec:
        """The configured wind velocity (3,) at t_s (s), world, m/s."""
        out = np.zeros(3)
        p = np.zeros(N_P)
        pack(self, (1.0, 1.0, 1.0), p)
        wind_velocity(p, t_s, out)
        return out


def pack(wind: WindParams, size_m: tuple[float, float, float], p: Vec) -> None:
    """Write the wind's block of the parameter vector p (vectors.PARAMS)."""
    a, b, c = size_m
    half = 0.5 * wind.air_density_kg_per_m3
    p[P_DRAG_ON] = 1.0 if wind.drag else 0.0
    p[P_WIND_MEAN] = wind.mean_speed_m_per_s
    p[P_WIND_DIR] = math.cos(wind.direction_rad)
    p[P_WIND_DIR + 1] = math.sin(wind.direction_rad)
    p[P_GUST] = wind.gust_speed_m_per_s
    p[P_GUST_T0] = wind.gust_start_s
    p[P_GUST_T] = wind.gust_duration_s
    p[P_BOX_DRAG:P_BOX_DRAG + 3] = half * wind.drag_coefficient * np.array([b * c, a * c, a * b])
    p[P_BLOCK_DRAG] = (half * wind.block_drag_coefficient * math.pi
                       * wind.block_diameter_m ** 2 / 4.0)


@njit
def drag_on(p):
    """True with air drag switched on."""
    return p[P_DRAG_ON] != 0.0


@njit
def wind_velocity(p, t, out):
    """The wind velocity in effect at t (s): the live one while it overrides, else mean plus
    the 1-cosine gust along psi_w (world, m/s)."""
    if p[P_WIND_LIVE_ON] != 0.0:
        for i in range(3):
            out[i] = p[P_WIND_LIVE + i]
        return
    speed = p[P_WIND_MEAN]
    t0, period = p[P_GUST_T0], p[P_GUST_T]
    if p[P_GUST] != 0.0 and t0 <= t <= t0 + period:
        speed += 0.5 * p[P_GUST] * (1.0 - math.cos(2.0 * math.pi * (t - t0) / period))
    out[0] = speed * p[P_WIND_DIR]
    out[1] = speed * p[P_WIND_DIR + 1]
    out[2] = 0.0


@njit
def box_drag(p, wind, rot, v, out):
    """Drag (N, world) on the box of orientation rot moving with v (m/s) in the wind (m/s)."""
    v_r = local(3)
    for i in range(3):
        v_r[i] = wind[i] - v[i]
    v_b = local(3)
    to_body(rot, v_r, v_b)
    scale = (p[P_BOX_DRAG] * abs(v_b[0]) + p[P_BOX_DRAG + 1] * abs(v_b[1])
             + p[P_BOX_DRAG + 2] * abs(v_b[2]))
    for i in range(3):
        out[i] = scale * v_r[i]


@njit
def sphere_drag(p, wind, v, out):
    """Drag (N, world) on the hook block, a sphere, moving with v (m/s) in the wind (m/s)."""
    v_r = local(3)
    for i in range(3):
        v_r[i] = wind[i] - v[i]
    speed = math.sqrt(v_r[0] ** 2 + v_r[1] ** 2 + v_r[2] ** 2)
    for i in range(3):
        out[i] = p[P_BLOCK_DRAG] * speed * v_r[i]


class LiveWind:
    """The live wind of the dynamics node: the latest message overrides the configured wind
    while it is fresh, that is for timeout_s of simulation time after it arrived; then the
    configured wind (mean and gust) is back, until the next message.

    Args:
        timeout_s: freshness window, s of simulation time (wind.live_timeout_s).
    """

    def __init__(self, timeout_s: float) -> None:
        self.timeout_ns = int(round(timeout_s * 1e9))
        self.velocity: Vec | None = None
        self.received_ns = 0

    def receive(self, t_ns: int, velocity: Vec) -> None:
        """A message with velocity (3,) m/s arrived at simulation time t_ns."""
        self.velocity = np.array(velocity, dtype=float)
        self.received_ns = t_ns

    def current(self, t_ns: int) -> Vec | None:
        """The overriding velocity at t_ns, or None when there is none fresh."""
        if self.velocity is None or t_ns - self.received_ns > self.timeout_ns:
            return None
        return self.velocity


def apply_live(p: Vec, velocity: Vec | None) -> None:
    """Set (or clear, with None) the live-wind override in the parameter vector p."""
    if velocity is None:
        p[P_WIND_LIVE_ON] = 0.0
        p[P_WIND_LIVE:P_WIND_LIVE + 3] = 0.0
    else:
        p[P_WIND_LIVE_ON] = 1.0
        p[P_WIND_LIVE:P_WIND_LIVE + 3] = velocity

