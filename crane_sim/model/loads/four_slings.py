"""`four_slings` (load.suspension, docs/model.md section 9): a hook block on the rope and four
elastic, tension-only slings from it to the top corners of the box.

m_K K'' = -T u + sum_i T_i u_i + m_K g (+ the block's drag)
m x_C'' = -sum_i T_i u_i + m g (+ the box's drag)
J_C w' + w x (J_C w) = sum_i r_i x (R^T (-T_i u_i))
with u_i the unit vector from K to corner P_i = x_C + R r_i, e_i = |P_i - K| - l_s,
e_i' = u_i . (v_Pi - v_K), T_i = max(0, k_s e_i + c_s e_i') while e_i > 0, else 0.
Only `rigid_body` with coupling `full` takes four slings.

State: [x_C (3), v_C (3), orientation (rotations.ORIENT_AT on), K (3), v_K (3)].
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError
from crane_sim.model._jit import local, local_matrix, njit
from crane_sim.model.enums import (
    Body,
    Coupling,
    HookDepth,
    LoadModel,
    Orientation,
    RopeModel,
    Suspension,
    typed_fields,
)
from crane_sim.model.forces import point_mass_rates, slung_wrench
from crane_sim.model.layout import Layout
from crane_sim.model.loads.full import CENTRE
from crane_sim.model.loads.one_way import orientation_layout
from crane_sim.model.rope import elastic_tension, rope_state
from crane_sim.model.rotations import ORIENT_AT, euler_rates, orientation, orientation_rates
from crane_sim.model.vectors import (
    AUX_SLING_E,
    AUX_STRETCH,
    AUX_STRETCH_RATE,
    AUX_TENSION,
    P_C,
    P_CORNERS,
    P_G,
    P_HOOK_MASS,
    P_JC,
    P_JC_INV,
    P_K,
    P_MASS,
    P_ORIENT,
    P_SLING_C,
    P_SLING_K,
    P_SLING_L,
)

Vec = npt.NDArray[np.float64]
KIND = LoadModel.FOUR_SLINGS
BLOCK = Layout(('block', 3, 'hook block K, m'), ('block_vel', 3, "K', m/s"))
COLUMNS = Layout(
    ('block', 3, "the rope's end: the hook block K (else the hook-up point H)", 'm'),
    ('block_vel', 3, 'its velocity', 'm/s', ('block_vx', 'block_vy', 'block_vz')),
    ('sling_tension', 4, 'T_1..T_4 (0 with a single rope)', 'N',
     tuple(f'sling_tension_{i}' for i in range(1, 5))),
    ('sling_stretch', 4, 'e_1..e_4 (0 with a single rope)', 'm',
     tuple(f'sling_stretch_{i}' for i in range(1, 5))),
)
"""This model's output columns (outputs.OUTPUTS)."""
CORNER_SIGNS = ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))
"""Sling i's corner (+-a/2, +-b/2, c/2) in body x, y: the order of T_1..T_4."""


@dataclass(frozen=True)
class SlingParams:
    """load.suspension and the hook block's and slings' constants (kg, N/m, N s/m, m)."""

    kind: Suspension = Suspension.SINGLE
    hook_mass_kg: float = 5.0
    stiffness_n_per_m: float = 1.0e5
    damping_n_s_per_m: float = 200.0
    length_m: float = 0.60

    def __post_init__(self) -> None:
        typed_fields(self)

    def corners(self, size_m: tuple[float, float, float]) -> Vec:
        """r_1..r_4 (4, 3), m, in the body frame."""
        a, b, c = size_m
        return np.array([[sx * a / 2, sy * b / 2, c / 2] for sx, sy in CORNER_SIGNS])

    def hang_depth(self, size_m: tuple[float, float, float], length_m: float) -> float:
        """Height (m) of K above x_C with the box level and slings of length_m (m)."""
        a, b, c = size_m
        return math.sqrt(length_m ** 2 - (a * a + b * b) / 4) + c / 2

    def static_length(self, size_m: tuple[float, float, float], weight_n: float) -> float:
        """Sling length (m) when the level box of weight_n (N) hangs at rest: each sling
        carries weight / (4 cos theta_s) and stretches by that over k_s (fixed point)."""
        a, b, _ = size_m
        half2 = (a * a + b * b) / 4
        length = self.length_m
        for _ in range(50):
            cos_s = math.sqrt(length * length - half2) / length
            length = self.length_m + weight_n / (4 * cos_s) / self.stiffness_n_per_m
        return length


def check(slings: SlingParams, model: Body, coupling: Coupling, rope: RopeModel,
          size_m: tuple[float, float, float]) -> None:
    """Refuse a four-sling set-up that the model cannot take, saying why.

    Raises:
        ParameterError: not rigid_body/full, a rigid rope, or slings that cannot reach the
            corners from a point above the face's centre.
    """
    if slings.kind is not Suspension.FOUR_SLINGS:
        return
    if model is not Body.RIGID_BODY or coupling is not Coupling.FULL:
        raise ParameterError(
            f'parameter load.suspension = four_slings with load.model = {model}, load.coupling '
            f'= {coupling}: the slings need a body with corners and the exact coupling; '
            'allowed: load.model = rigid_body with load.coupling = full')
    if rope is not RopeModel.ELASTIC:
        raise ParameterError(
            f'parameter rope.model = {rope} with load.suspension = four_slings: the hook block '
            'on slings is modelled with the elastic rope only; allowed: elastic')
    a, b, _ = size_m
    half_diagonal = math.hypot(a, b) / 2
    if not slings.length_m > half_diagonal:
        raise ParameterError(
            f'parameter slings.length_m = {slings.length_m!r} m: not longer than half the '
            f'diagonal of the top face of load.size_m = {list(size_m)!r} m ({half_diagonal:.4f}'
            f' m), so the slings cannot hang from one point above it; allowed: > '
            f'{half_diagonal:.4f} m')


def pack(slings: SlingParams, size_m: tuple[float, float, float], p: Vec) -> None:
    """Write the slings' block of the parameter vector p (vectors.PARAMS)."""
    p[P_HOOK_MASS] = slings.hook_mass_kg
    p[P_SLING_K] = slings.stiffness_n_per_m
    p[P_SLING_C] = slings.damping_n_s_per_m
    p[P_SLING_L] = slings.length_m
    p[P_CORNERS:P_CORNERS + 12] = slings.corners(size_m).ravel()


def state_layout(orientation: Orientation) -> Layout:
    """The state's layout: the box as the full model's, then the hook block."""
    return CENTRE + orientation_layout(orientation) + BLOCK


def initial_state(params: object, hook: np.ndarray, hook_vel: np.ndarray, rot: np.ndarray,
                  w: np.ndarray) -> np.ndarray:
    """State at t = 0 without the orientation: K where the single rope's end would start; the
    box centred below it, as rotated by rot, moving with K, with the slings unstretched (or,
    with initial_load.hook_depth = static, stretched by the box's weight at rest)."""
    load = params.load  # type: ignore[attr-defined]
    slings = params.suspension  # type: ignore[attr-defined]
    length = slings.length_m
    if params.initial.hook_depth is HookDepth.STATIC:  # type: ignore[attr-defined]
        weight = load.mass_kg * params.gravity_m_per_s2  # type: ignore[attr-defined]
        length = slings.static_length(load.size_m, weight)
    com = hook - rot @ np.array([0.0, 0.0, slings.hang_depth(load.size_m, length)])
    head = np.concatenate([com, hook_vel])
    width = params.load.orientation.width()  # type: ignore[attr-defined]
    return np.concatenate([head, np.zeros(width), hook, hook_vel])


@njit
def block_at(p):
    """First state entry of the hook block."""
    return ORIENT_AT + (7 if int(p[P_ORIENT]) == Orientation.QUATERNION else 6)


@njit
def rope_end(p, y, rot, w, end, end_vel):
    """The rope's end: the hook block K."""
    at = block_at(p)
    for i in range(3):
        end[i] = y[at + i]
        end_vel[i] = y[at + 3 + i]


@njit
def rhs(t, y, kin, q, qd, qdd, p, dy, aux):
    """dy of the box on four slings from the hook block on the rope."""
    m = p[P_MASS]
    m_k = p[P_HOOK_MASS]
    g = p[P_G]
    at = block_at(p)
    rot = local_matrix(3, 3)
    w = local(3)
    orientation(p, y, rot, w)
    u = local(3)
    rel_vel = local(3)
    _, _, stretch, stretch_rate = rope_state(
        kin[0:3], kin[3:6], y[at:at + 3], y[at + 3:at + 6], q[3], qd[3], u, rel_vel)
    # The elastic rope only (check() refuses the rigid one with four slings).
    tension = elastic_tension(p[P_K], p[P_C], stretch, stretch_rate)
    aux[AUX_TENSION] = tension
    aux[AUX_STRETCH] = stretch
    aux[AUX_STRETCH_RATE] = stretch_rate
    on_block = local(3)
    on_box = local(3)
    torque = local(3)
    slung_wrench(p, t, y, at, tension, u, rot, w, on_block, on_box, torque, aux)
    point_mass_rates(y, 0, on_box, m, g, dy)
    wd = local(3)
    euler_rates(p, P_JC, P_JC_INV, w, torque, wd)
    orientation_rates(p, y, w, wd, dy)
    point_mass_rates(y, at, on_block, m_k, g, dy)


@njit
def outputs(p, y, rot, w, com, com_vel, hook, hook_vel):
    """Centre of mass from the state; the 'hook' (the rope's end) is the hook block."""
    at = block_at(p)
    for i in range(3):
        com[i] = y[i]
        com_vel[i] = y[3 + i]
        hook[i] = y[at + i]
        hook_vel[i] = y[at + 3 + i]


@njit
def energy(p, y, aux):
    """The block's and slings' energy (J): m_K |v_K|^2 / 2 + m_K g z_K + sum k_s e_i^2 / 2."""
    at = block_at(p)
    m_k = p[P_HOOK_MASS]
    v2 = y[at + 3] ** 2 + y[at + 4] ** 2 + y[at + 5] ** 2
    e = 0.5 * m_k * v2 + m_k * p[P_G] * y[at + 2]
    for s in range(4):
        stretch = aux[AUX_SLING_E + s]
        if stretch > 0.0:
            e += 0.5 * p[P_SLING_K] * stretch * stretch
    return e
