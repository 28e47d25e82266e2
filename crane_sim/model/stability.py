"""What a parameter set must pass before a run or a node is built from it: the fixed-step RK4's
stability (check_integrable, and for the four slings check_substeps) and the cost of a run.

The builders call these (crane_sim.model.scenario.load_scenario, model.system.simulate, the
crane_dynamics node), not the parameter dataclasses: a DynamicsParams is a checked value, the
stability of its integration a property of the run.

check_integrable bounds the step on the fast linear modes written out in closed form
(fast_modes). For four slings, check_substeps: the stiff modes of the model are the axial ones
of the elastic rope and slings (the hook block, light between rope and slings, is the
stiffest: about 270 rad/s with the defaults). The bound
linearises the model's own right-hand side (central differences) at the load hanging at rest
below the tip with every rope and sling stretched by its static load, takes the eigenvalues
lambda of that Jacobian, and finds the largest step h with |R(h lambda)| <= 1 for all of them,
R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 (classic RK4). ``required_substeps`` then divides the
output period 1/rate_hz by SAFETY times that step. Axial stiffness does not change with the
crane's motion (the rope's geometric stiffness T/l adds little), so the bound at rest holds
over a duty cycle. ``check_substeps`` refuses a parameter set the node could not integrate.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError
from crane_sim.model import schema
from crane_sim.model.enums import Body, Coupling, HookDepth, RopeModel, Suspension
from crane_sim.model.params import DynamicsParams
from crane_sim.model.registry import initial_state, parameter_vector
from crane_sim.model.vectors import N_AUX

Vec = npt.NDArray[np.float64]

SAFETY = 0.8
"""Substeps are chosen for at most this fraction of the largest stable RK4 step."""


def rk4_gain(z: complex) -> float:
    """|R(z)| of classic RK4, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24: the factor by which one
    step of size h multiplies the linear mode y' = lambda y, z = h lambda (stable: <= 1)."""
    try:
        return abs(1 + z * (1 + z / 2 * (1 + z / 3 * (1 + z / 4))))
    except OverflowError:
        return math.inf


def rk4_stable_step(lams: Iterable[complex]) -> float:
    """Largest step h (s) with |R(h lambda)| <= 1 (to 1e-12) for every lambda: along each ray
    h lambda, bisection to the edge of RK4's region (which lies inside |z| < 2.97); 0 when a
    lambda is infinite, inf when every lambda is zero."""
    best = math.inf
    for lam in lams:
        if not (math.isfinite(lam.real) and math.isfinite(lam.imag)):
            return 0.0
        if abs(lam) < 1e-9:
            continue
        low, high = 0.0, 4.0 / abs(lam)
        for _ in range(60):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if rk4_gain(mid * lam) <= 1.0 + 1e-12 else (low, mid)
        best = min(best, low)
    return best


def _oscillator(mass: float, damping: float, stiffness: float) -> list[complex]:
    """Eigenvalues of m x'' + c x' + k x = 0 (1/s); infinite for a zero mass."""
    if not (mass > 0.0 and math.isfinite(stiffness / mass) and math.isfinite(damping / mass)):
        return [complex(math.inf, 0.0)]
    a, b = damping / (2.0 * mass), stiffness / mass
    try:
        disc = complex(a * a - b) ** 0.5
    except OverflowError:   # a * a infinite: a mode as fast as no step resolves
        return [complex(math.inf, 0.0)]
    return [-a + disc, -a - disc]


Mode = tuple[str, str, Callable[[float], list[complex]], float]
"""(parameter to blame, what the mode is, eigenvalues (1/s) as a function of that parameter's
value, its value)."""


def fast_modes(params: DynamicsParams) -> list[Mode]:
    """The fastest linear modes of the model, slowest parameter first.

    The body swinging about its hook, sqrt(m g |r_h| / min eig J_H); the elastic rope's axial
    spring-damper on the hook's effective mass (the load's mass, less for the full rigid body:
    1/m_eff <= 1/m + |r_h|^2 / min eig J_C); the rigid rope's Baumgarte error dynamics, a
    double root at -w; the rope's torsion on the smallest moment of inertia, sqrt(k_t / min eig
    J_C); the pendulum on the shortest rope, sqrt(g / l_min).
    """
    load, g = params.load, params.gravity_m_per_s2
    modes: list[Mode] = []
    r = load.size_m[2] / 2.0
    inv = 1.0 / load.mass_kg
    if load.model is Body.RIGID_BODY:
        j_c = float(np.linalg.eigvalsh(load.inertia_centre()).min())
        j_h = float(np.linalg.eigvalsh(load.inertia_hook()).min())
        if load.coupling is Coupling.FULL:
            inv += r * r / j_c if j_c > 0.0 else math.inf
        modes.append(('load.size_m', 'the body swinging about its hook', lambda _: [complex(
            0.0, math.sqrt(load.mass_kg * g * r / j_h) if j_h > 0.0 else math.inf)], 0.0))
    k, c = params.rope.stiffness_n_per_m, params.rope.damping_n_s_per_m
    m_eff = 1.0 / inv if math.isfinite(inv) else 0.0
    if params.rope.model is RopeModel.ELASTIC:
        mode = "the elastic rope's axial mode"
        half = c * inv / 2.0
        if k * inv >= half * half:
            modes.append(('rope.stiffness_n_per_m', mode,
                          lambda x: _oscillator(m_eff, c, x), k))
        else:
            modes.append(('rope.damping_n_s_per_m', mode,
                          lambda x: _oscillator(m_eff, x, k), c))
    else:
        modes.append(('rope.constraint_stabilisation_rad_per_s',
                      "the rigid rope's constraint stabilisation", lambda x: [complex(-x, 0.0)],
                      params.rope.constraint_stabilisation_rad_per_s))
    if params.torsion.on:
        j_min = float(np.linalg.eigvalsh(load.inertia_centre()).min())
        c_t = params.torsion.damping_n_m_s_per_rad
        modes.append(('rope.torsion_stiffness_n_m_per_rad', "the rope's torsion",
                      lambda x: _oscillator(j_min, c_t, x), params.torsion.stiffness_n_m_per_rad))
    l_min = min(params.q_low[3], params.q0[3])
    modes.append(('crane.winch_limits_m', 'the pendulum on the shortest rope', lambda x: [
        complex(0.0, math.sqrt(g / x) if x > 0.0 else math.inf)], l_min))
    return modes


def _stable(lams: list[complex], h: float) -> float:
    """The largest |R(h lambda)| over lams (inf for an infinite lambda)."""
    if not all(math.isfinite(lam.real) and math.isfinite(lam.imag) for lam in lams):
        return math.inf
    return max(rk4_gain(h * lam) for lam in lams)


def check_integrable(params: DynamicsParams) -> None:
    """Refuse a parameter set the node's fixed step cannot integrate (docs/model.md).

    The node steps RK4 with h = 1 / (rate_hz substeps); a linear mode of eigenvalue lambda is
    stable only while |R(h lambda)| <= 1 (for an undamped oscillation: h omega <= 2 sqrt 2, for
    a decaying one h |lambda| <= 2.785).

    Raises:
        ParameterError: naming the parameter behind the unstable mode, its value and unit, the
            mode's rate, the largest (or smallest) value that is stable at this step, and the
            substeps that would integrate the given value.
    """
    h = 1.0 / (params.rate_hz * params.substeps)
    units = {'rope.stiffness_n_per_m': 'N/m', 'rope.damping_n_s_per_m': 'N s/m',
             'rope.constraint_stabilisation_rad_per_s': 'rad/s', 'crane.winch_limits_m': 'm',
             'load.size_m': 'm', 'rope.torsion_stiffness_n_m_per_rad': 'N m/rad'}
    shown = {'crane.winch_limits_m': [params.q_low[3], params.q_high[3]],
             'load.size_m': list(params.load.size_m)}
    for name, mode, eigen, value in fast_modes(params):
        lams = eigen(value)
        gain = _stable(lams, h)
        if gain <= 1.0:
            continue
        unit = units[name]
        allowed = []
        h_max = rk4_stable_step(lams)
        if h_max > 0.0 and 1.0 / (params.rate_hz * h_max) <= 1e4:
            allowed.append(f'substeps >= {math.ceil(1.0 / (params.rate_hz * h_max))}')
        if name == 'crane.winch_limits_m':
            allowed.append(f'a shortest rope (lower winch limit and initial rope length) '
                           f'>= {params.gravity_m_per_s2 * h * h / 8.0:.3g} m')
        elif name == 'load.size_m':
            allowed.append('a larger box')
        else:
            low, high = 0.0, value
            for _ in range(200):
                mid = 0.5 * (low + high)
                low, high = (mid, high) if _stable(eigen(mid), h) <= 1.0 else (low, mid)
            if low > 0.0:
                allowed.append(f'{name} <= {low:.3g} {unit}')
        heavier = _lightest_stable_mass(params, name, h)
        if heavier is not None:
            allowed.append(f'load.mass_kg >= {heavier:.3g} kg')
        rate = max(abs(lam) for lam in lams)
        raise ParameterError(
            f'parameter {name} = {shown.get(name, value)!r} {unit}: {mode} (|lambda| = '
            f'{rate:.3g} 1/s, load.mass_kg = {params.load.mass_kg:g} kg) is unstable for the '
            f'fixed RK4 step h = 1 / (rate_hz substeps) = {h:.3g} s (rate_hz = '
            f'{params.rate_hz:g} Hz, substeps = {params.substeps}); allowed: '
            + ' or '.join(allowed) + ' (|R(h lambda)| <= 1, docs/model.md)')
    if params.suspension.kind is Suspension.FOUR_SLINGS:
        # The block between rope and slings couples their axial modes: linearise the model.
        check_substeps(params)


def _lightest_stable_mass(params: DynamicsParams, name: str, h: float) -> float | None:
    """The lightest load.mass_kg (kg, up to the schema's largest) at which the mode blamed on
    name is stable at step h, or None when no mass in range makes it so (bisection on log m)."""
    high = next(spec.high for spec in schema.DYNAMICS if spec.name == 'load.mass_kg')

    def stable(mass: float) -> bool:
        load = dataclasses.replace(params.load, mass_kg=mass)
        modes = fast_modes(dataclasses.replace(params, load=load))
        return all(_stable(eigen(value), h) <= 1.0 for n, _, eigen, value in modes if n == name)

    if params.load.mass_kg >= high or not stable(high):
        return None
    low_log, high_log = math.log(params.load.mass_kg), math.log(high)
    for _ in range(80):
        mid = 0.5 * (low_log + high_log)
        low_log, high_log = (low_log, mid) if stable(math.exp(mid)) else (mid, high_log)
    return math.exp(high_log)


def hanging_at_rest(params: DynamicsParams) -> DynamicsParams:
    """The parameter set with its load hanging at rest below the tip, ropes statically
    stretched (the linearisation point)."""
    initial = dataclasses.replace(
        params.initial, eta_m=0.0, xi_m=0.0, hook_depth=HookDepth.STATIC,
        hook_velocity_m_per_s=(0.0, 0.0, 0.0), bryant_angles_rad=(0.0, 0.0, 0.0),
        angular_velocity_rad_per_s=(0.0, 0.0, 0.0))
    return dataclasses.replace(params, initial=initial)


def jacobian(params: DynamicsParams) -> Vec:
    """df/dy (n, n) of the right-hand side at hanging_at_rest(params), crane at rest."""
    from crane_sim.model.equations import rhs
    rest = hanging_at_rest(params)
    p = parameter_vector(rest)
    y0 = initial_state(rest)
    q0, zero = np.array(rest.q0), np.zeros(4)
    n = len(y0)
    jac = np.zeros((n, n))
    aux = np.zeros(N_AUX)
    f_plus, f_minus = np.zeros(n), np.zeros(n)
    for j in range(n):
        h = 1e-7 * max(1.0, abs(y0[j]))
        y = y0.copy()
        y[j] += h
        rhs(0.0, y, 0.0, q0, zero, zero, p, f_plus, aux)
        y[j] -= 2 * h
        rhs(0.0, y, 0.0, q0, zero, zero, p, f_minus, aux)
        jac[:, j] = (f_plus - f_minus) / (2 * h)
    return jac


def rk4_max_step(params: DynamicsParams) -> float:
    """The largest step (s) for which classic RK4 is stable on the model's linearisation at
    rest (params.rk4_stable_step of its eigenvalues); inf when nothing is stiff."""
    return rk4_stable_step(complex(lam) for lam in np.linalg.eigvals(jacobian(params)))


def required_substeps(params: DynamicsParams) -> int:
    """Fewest RK4 substeps per output period 1/rate_hz within SAFETY of the stable step."""
    h_max = rk4_max_step(params)
    if math.isinf(h_max):
        return 1
    return max(1, math.ceil(params.step_ns / 1e9 / (SAFETY * h_max)))


def check_substeps(params: DynamicsParams) -> None:
    """Refuse a parameter set whose RK4 substeps the node could not integrate stably.

    Raises:
        ParameterError: substeps below required_substeps(params), naming both parameters,
            the stable step and the count needed.
    """
    need = required_substeps(params)
    if params.substeps < need:
        h_max = rk4_max_step(params)
        raise ParameterError(
            f'parameter substeps = {params.substeps} at rate_hz = {params.rate_hz:g} Hz: RK4 '
            f'steps of {params.step_ns / 1e6 / params.substeps:.3g} ms, beyond its stable step '
            f'of {h_max * 1e3:.3g} ms for this model (its stiffest mode); allowed: substeps >= '
            f'{need}')


MAX_OUTPUT_STEPS = 2_000_000
"""Most output steps of one offline run (about 1.5 GB of tables; 11 h at 50 Hz)."""


def check_output_steps(end_ns: int, step_ns: int, duration_s: float | None) -> None:
    """Refuse an offline run longer than MAX_OUTPUT_STEPS output steps.

    Raises:
        ParameterError: naming the duration (--duration, or cycle_duration_s), rate_hz and the
            longest run allowed.
    """
    steps = end_ns // step_ns + 1
    if steps > MAX_OUTPUT_STEPS:
        name = '--duration' if duration_s is not None else 'cycle_duration_s'
        longest = (MAX_OUTPUT_STEPS - 1) * step_ns / 1e9
        raise ParameterError(
            f'{name} = {end_ns / 1e9:g} s: {steps} output steps at rate_hz = '
            f'{1e9 / step_ns:g} Hz, more than an offline run holds ({MAX_OUTPUT_STEPS}); '
            f'allowed: at most {longest:g} s at this rate')


MAX_RK4_STEPS = 200_000_000
"""Most RK4 steps of one offline fixed-step run: 10-15 minutes of integration at the 3-4 us a
step costs (docs/model.md); 11 h at 50 Hz with 20 substeps take 4e7."""

MAX_RK4_STEPS_PER_S = 1_000_000
"""Most RK4 steps per simulated second of a node (rate_hz x substeps; 1000 with the defaults):
a simulated second then costs at most 2-4 s of wall time, so a node paced at real time falls
behind but stays responsive (docs/model.md)."""


def check_run_cost(params: DynamicsParams, end_ns: int, duration_s: float | None) -> None:
    """Refuse an offline fixed-step run of more than MAX_RK4_STEPS RK4 steps.

    Raises:
        ParameterError: naming the duration (--duration, or cycle_duration_s), rate_hz,
            substeps, the steps asked for and the limit.
    """
    step_ns = params.step_ns
    steps = -(-end_ns // step_ns) * params.substeps
    if steps > MAX_RK4_STEPS:
        name = '--duration' if duration_s is not None else 'cycle_duration_s'
        longest = MAX_RK4_STEPS // params.substeps * step_ns / 1e9
        raise ParameterError(
            f'{name} = {end_ns / 1e9:g} s at rate_hz = {params.rate_hz:g} Hz with substeps = '
            f'{params.substeps}: {steps:.3g} RK4 steps, more than an offline run may take '
            f'({MAX_RK4_STEPS:.0e}, docs/model.md); allowed: at most {longest:g} s at this rate '
            'and substeps, or fewer substeps or a lower rate_hz')


def check_node_cost(params: DynamicsParams) -> None:
    """Refuse a node of more than MAX_RK4_STEPS_PER_S RK4 steps per simulated second.

    Raises:
        ParameterError: naming rate_hz, substeps, their product and the limit.
    """
    per_s = params.rate_hz * params.substeps
    if per_s > MAX_RK4_STEPS_PER_S:
        most = math.floor(MAX_RK4_STEPS_PER_S / params.rate_hz)
        fix = (f'substeps <= {most} at this rate' if most >= 1 else
               f'rate_hz <= {MAX_RK4_STEPS_PER_S / params.substeps:g} Hz at these substeps')
        raise ParameterError(
            f'parameters rate_hz = {params.rate_hz:g} Hz and substeps = {params.substeps}: '
            f'{per_s:.3g} RK4 steps per simulated second, more than a node may take '
            f'({MAX_RK4_STEPS_PER_S:.0e}, docs/model.md); allowed: rate_hz x substeps <= '
            f'{MAX_RK4_STEPS_PER_S:.0e} ({fix})')
