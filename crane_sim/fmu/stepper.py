"""The FMU's communication steps on the core: what fmi2DoStep does, without pythonfmu.

Each step integrates from the last communication point to the next exactly. integrator.method
picks how: ``fixed_step`` is RK4 with n equal substeps, n the fewest that keep a substep no
longer than the node's (1 / (rate_hz substeps)), split at the duty cycle's breakpoints as the
offline run splits them, so that at the node's own step the FMU repeats ``crane-sim simulate
--method fixed_step``; ``adaptive`` is DOP853 from the point to the next, started afresh.

What commands the crane (the commander): the duty cycle itself; held rate inputs; or a
closed-loop controller by name (crane_sim.control), asked once per communication step, whose
period is then the crane's step. Rate inputs and controller commands go through the drives'
acceleration limit (drives.limit_rates, max_accel.*) as CraneSimulator.step's commands do.
"""
from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.control.interface import ControllerError
from crane_sim.control.loop import LoopCommander, control_setup
from crane_sim.errors import CraneSimError, ParameterError
from crane_sim.fmu.variables import COMMAND_INPUTS
from crane_sim.model import kernels as kn
from crane_sim.model import outriggers, schema
from crane_sim.model.drives import LoadMomentLimiter, limit_rates
from crane_sim.model.enums import Method
from crane_sim.model.params import DynamicsParams
from crane_sim.model.profiles import (
    NS,
    SegmentTable,
    command_segment,
    cycle_segments,
    limit_violation,
    to_ns,
)
from crane_sim.model.scenario import Scenario
from crane_sim.model.schema import ACTUATOR_UNITS, ACTUATORS, max_accels, max_rates
from crane_sim.model.system import (
    INITIAL_STATE_NAMES,
    initial_state,
    integrate,
    output_table,
    parameter_vector,
)

Vec = npt.NDArray[np.float64]

TIME_SLACK_NS = 1000
"""A step's start may differ from the last communication point by this much (ns): masters
add step sizes in floating point."""


class StepRefused(CraneSimError):
    """A communication step the FMU does not take: its state stays at the step's start."""


class FmiCallError(CraneSimError):
    """An FMI call the FMU refuses: one FMI 2.0 does not allow in the instance's state, of a
    value reference or type it does not have, or after an earlier refusal (fmi2Fatal)."""


def substeps_for(params: DynamicsParams, step_ns: int) -> int:
    """RK4 substeps of a communication step of step_ns: the fewest that keep each no longer
    than the node's substep 1 / (rate_hz substeps)."""
    node_ns = params.step_ns / params.substeps
    return max(1, math.ceil(step_ns / node_ns - 1e-9))


class CoSimCrane:
    """The crane of a scenario stepped from communication point to communication point.

    Args:
        scenario: the checked parameters and duty cycle.
        commander: 'duty_cycle' (the scenario's cycle), 'inputs' (rates given to step), or a
            controller's name (crane_sim.control.controller_factory) following the scenario's
            duty cycle as its reference motion.
        stop_s: the master's stop time (s), or None: the duty cycle's segments reach it.
        settings: the antisway_controller parameters of a controller commander
            (control.loop.controller_settings).
    Raises:
        ParameterError: a controller commander without settings, or one that refuses them.
    """

    def __init__(self, scenario: Scenario, commander: str, stop_s: float | None = None,
                 settings: schema.Values | None = None) -> None:
        self.scenario = scenario
        self.params = scenario.dynamics
        self.commander = commander
        self.limits = max_rates(scenario.parameters)
        self.max_accel = np.array([value for _, value in max_accels(scenario.parameters)])
        self._controller: LoopCommander | None = None
        if commander not in ('duty_cycle', 'inputs'):
            if settings is None:
                raise ParameterError(f'parameter commander = {commander!r}: a controller needs '
                                     'the antisway_controller parameters')
            self._controller = LoopCommander(commander, control_setup(scenario, settings),
                                             settings)
        self._by_substeps: dict[int, DynamicsParams] = {}
        self._p = parameter_vector(self.params)
        self._cycle_end_ns = max(to_ns(scenario.cycle.duration_s),
                                 to_ns(stop_s) if stop_s is not None else 0)
        self._cycle = cycle_segments(scenario.cycle, self.params.q0, self._cycle_end_ns)
        self.t_ns = 0
        self.y = initial_state(self.params)
        self.q = np.array(self.params.q0, dtype=float)
        self.rates = np.zeros(4)
        self.failed = ''
        self._segs = self._cycle if commander == 'duty_cycle' else command_segment(
            self.q, self.rates, self.rates, 0, self.params.step_ns)
        _, _, _, auxes, _ = integrate(self.params, self._p, self.y,
                                      np.array([0], dtype=np.int64), self._segs, Method.FIXED_STEP)
        self.aux = auxes[0]
        self.limiter = (LoadMomentLimiter(self._p, self.params.step_ns / NS)
                        if self.params.stability.limiter else None)
        """The load moment limiter (stability.limiter), None while it is off: its log says
        what it cut."""
        if self.params.stability.outputs:
            row = self.outputs()
            outriggers.refuse_tipped_start(
                float(row[kn.COLUMN['tipping_margin']]),
                (float(row[kn.COLUMN['cop_x']]), float(row[kn.COLUMN['cop_y']])),
                float(row[kn.COLUMN['critical_edge']]), INITIAL_STATE_NAMES)

    def set_wind(self, mean_speed_m_per_s: float, direction_deg: float) -> None:
        """The mean wind from now on (the wind inputs): speed m/s, direction deg."""
        wind = dataclasses.replace(self.params.wind, mean_speed_m_per_s=mean_speed_m_per_s,
                                   direction_rad=math.radians(direction_deg))
        if wind != self.params.wind:
            self.params = dataclasses.replace(self.params, wind=wind)
            self._by_substeps.clear()
            self._p = parameter_vector(self.params)
            if self.limiter is not None:
                self.limiter.rebind(self._p)

    def step(self, t_s: float, h_s: float, rates: Vec | None = None) -> None:
        """Integrate from the communication point t_s over h_s (s).

        Args:
            rates: the rate inputs (4,), rad/s or m/s, held over the step (commander inputs).
        Raises:
            StepRefused: an earlier step failed, a step size not > 0, a step that does not start
                at the last communication point, a rate input that is not finite or beyond its
                max_rate.*, an actuator driven past its limit, or a model failure (NaN, ...):
                the state stays at t_s; or the crane tips in the step (its tipping margin
                below zero with stability.outputs on): the state is the tipping step's, as
                the offline run keeps that row. Every later step is refused until restore()
                (or a new CoSimCrane: fmi2Reset).
        """
        if self.failed:
            raise StepRefused(f'an earlier step was refused ({self.failed}); fmi2Reset or '
                              'fmi2SetFMUstate brings the FMU back')
        try:
            self._step(t_s, h_s, rates)
        except StepRefused as err:
            self.failed = str(err)
            raise

    def _step(self, t_s: float, h_s: float, rates: Vec | None) -> None:
        step_ns = to_ns(h_s) if math.isfinite(h_s) else 0
        if step_ns <= 0:
            raise StepRefused(f'communication step size = {h_s!r} s: allowed: > 0 s (at '
                              'least 1 ns)')
        if not (math.isfinite(t_s) and abs(to_ns(t_s) - self.t_ns) <= TIME_SLACK_NS):
            raise StepRefused(f'communication point = {t_s!r} s: allowed: the last one, '
                              f'{self.t_ns / NS!r} s')
        if self.commander == 'inputs':
            segs = self._held(rates, step_ns)
        elif self._controller is not None:
            segs = self._controlled(self._controller, step_ns)
        elif self.limiter is not None:
            segs = self._cycle_commanded(step_ns)
        else:
            segs = self._cycle_until(self.t_ns + step_ns)
        params = self._substepped(step_ns)
        t_ns = np.array([self.t_ns, self.t_ns + step_ns], dtype=np.int64)
        status, _, states, auxes, _ = integrate(params, self._p, self.y, t_ns, segs,
                                                params.method)
        if status != kn.OK:
            raise StepRefused(f'{kn.STATUS_TEXT[status]} in the step from t = '
                              f'{self.t_ns / NS!r} s')
        self.y, self.aux, self._segs = states[-1], auxes[-1], segs
        self.t_ns += step_ns
        if segs is self._cycle:
            self.q, self.rates, _ = segs.state_at(self.t_ns / NS)
        else:
            h = step_ns / NS
            self.q = segs.q[0] + segs.v[0] * h + 0.5 * segs.a[0] * h * h
            self.rates = segs.v[0] + segs.a[0] * h
        if self.params.stability.outputs:
            row = self.outputs()
            if row[kn.COLUMN['tipping_margin']] < 0.0:
                tipped = outriggers.tipping_error(self.t_ns / NS,
                                                  float(row[kn.COLUMN['tipping_margin']]),
                                                  float(row[kn.COLUMN['critical_edge']]))
                raise StepRefused(f'{tipped}; the outputs are those of the tipping step, '
                                  'the last one kept') from tipped

    def _controlled(self, controller: LoopCommander, step_ns: int) -> SegmentTable:
        """The step's motion under the controller's command, as CraneSimulator.step: the rates
        ramp from the last ones to the command's, within max_accel."""
        period = controller.setup.period_ns
        if step_ns != period:
            raise StepRefused(f'communication step size = {step_ns / NS!r} s with commander '
                              f"{self.commander!r}: allowed: the control period, the crane's "
                              f'step 1 / rate_hz = {period / NS!r} s')
        try:
            command = controller.rates(self.outputs(), self.t_ns)
        except ControllerError as err:
            raise StepRefused(f'{err}; the crane was not moved by it') from err
        end = limit_rates(self.rates, self._limited(command), step_ns / NS, self.max_accel)
        return self._checked(command_segment(self.q, self.rates, end, self.t_ns, step_ns),
                             f'commander {self.commander!r}: rate {{rate!r}}')

    def _held(self, rates: Vec | None, step_ns: int) -> SegmentTable:
        """The step's motion under held rates, checked. A change of rate that the drive makes
        within the step at its max_accel is held from the communication point (as FMI holds an
        input); a larger one ramps at max_accel across the step, as CraneSimulator.step
        ramps."""
        if rates is None or len(rates) != 4:
            raise StepRefused('commander inputs: four rate inputs are needed')
        for i, (name, value) in enumerate(zip(COMMAND_INPUTS, map(float, rates))):
            unit = ACTUATOR_UNITS[ACTUATORS[i]]
            if not math.isfinite(value):
                raise StepRefused(f'input {name} = {value!r} {unit}: allowed: a finite rate')
            limit_name, largest = self.limits[i]
            if abs(value) > largest:
                raise StepRefused(f'input {name} = {value!r} {unit}: beyond the actuator'"'"'s '
                                  f'largest rate; allowed: |rate| <= {limit_name} = {largest:g}')
        rates = self._limited(np.array(rates, dtype=float))
        end = limit_rates(self.rates, rates, step_ns / NS, self.max_accel)
        start = np.where(end == rates, rates, self.rates)
        return self._checked(command_segment(self.q, start, end, self.t_ns, step_ns),
                             'input {name} = {rate!r}')

    def _cycle_commanded(self, step_ns: int) -> SegmentTable:
        """The step's motion under the duty cycle commanded through the load moment limiter,
        as the offline run with the limiter on (system.limited_run): the cycle's rate at the
        step's end, the limiter's cut, the drives' ramp."""
        end_ns = self.t_ns + step_ns
        asked = self._cycle_until(end_ns).state_at(end_ns / NS)[1]
        end = limit_rates(self.rates, self._limited(asked), step_ns / NS, self.max_accel)
        return self._checked(command_segment(self.q, self.rates, end, self.t_ns, step_ns),
                             'the duty cycle through the load moment limiter: rate {rate!r}')

    def _limited(self, rates: Vec) -> Vec:
        """rates (4,) through the load moment limiter at the state now (unchanged while it
        is off or inactive)."""
        if self.limiter is None:
            return rates
        return self.limiter.apply(self.t_ns / NS, self.q,
                                  float(self.outputs()[kn.COLUMN['utilisation']]), rates)

    def _checked(self, segs: SegmentTable, what: str) -> SegmentTable:
        """segs, refused (StepRefused) if they drive an actuator past its limit; what names the
        command ({name}: the input, {rate}: its value)."""
        hit = limit_violation(segs, self.params.q_low, self.params.q_high)
        if hit is not None:
            i, t, x, limit = hit
            said = what.format(name=COMMAND_INPUTS[i], rate=float(segs.v[0, i]))
            raise StepRefused(f'{said} drives {ACTUATORS[i]} past its limit {limit:g} m at '
                              f't = {t:.6f} s (to {x:.6g} m by the end of the step); allowed: '
                              f'within crane.{ACTUATORS[i]}_limits_m')
        return segs

    def _cycle_until(self, end_ns: int) -> SegmentTable:
        """The duty cycle's segments, reaching at least end_ns (longer when a master runs on
        past the stop time it gave)."""
        if end_ns > self._cycle_end_ns:
            self._cycle_end_ns = max(end_ns, 2 * self._cycle_end_ns)
            self._cycle = cycle_segments(self.scenario.cycle, self.params.q0,
                                         self._cycle_end_ns)
        return self._cycle

    def _substepped(self, step_ns: int) -> DynamicsParams:
        n = substeps_for(self.params, step_ns)
        if n not in self._by_substeps:
            self._by_substeps[n] = dataclasses.replace(self.params, substeps=n)
        return self._by_substeps[n]

    def outputs(self) -> Vec:
        """The output table's row (kernels.N_OUT,) at the last communication point."""
        table = output_table(np.array([self.t_ns], dtype=np.int64), self.y[None, :],
                             self.aux[None, :], self._segs, self._p, unwrap=False)
        return table[0]

    def snapshot(self) -> dict[str, Any]:
        """The whole stepping state, for fmi2GetFMUstate (copies)."""
        return {'t_ns': self.t_ns, 'y': self.y.copy(), 'aux': self.aux.copy(),
                'q': self.q.copy(), 'rates': self.rates.copy(), 'segs': self._segs,
                'failed': self.failed, 'params': self.params, 'p': self._p.copy(),
                'controller': copy.deepcopy(self._controller),
                'limiter': copy.deepcopy(self.limiter)}

    def restore(self, state: dict[str, Any]) -> None:
        """Back to a snapshot (fmi2SetFMUstate)."""
        self.t_ns = int(state['t_ns'])
        self.y, self.aux = state['y'].copy(), state['aux'].copy()
        self.q, self.rates = state['q'].copy(), state['rates'].copy()
        self._segs, self.failed = state['segs'], state['failed']
        if state['params'] != self.params:
            self.params = state['params']
            self._by_substeps.clear()
        self._p = state['p'].copy()
        self._controller = copy.deepcopy(state['controller'])
        self.limiter = copy.deepcopy(state.get('limiter'))
        if self.limiter is not None:
            self.limiter.rebind(self._p)

