"""The offline host: a controller in the loop with the crane's stepper (CraneSimulator), as the
antisway_controller node runs it against crane_dynamics in lockstep.

At every control period t_k: the model's outputs at t_k become the exact Measurement, the
sensors add their noise and delay, the controller returns the rates, checked, and the stepper
ramps the actuators to them across [t_k, t_k+1], within the drives' max_accel.* as the
dynamics node does: the command stamped t_k+1 comes from the measurements stamped t_k, as
through ROS.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.control.interface import (
    ControllerError,
    ControlSetup,
    build_controller,
    checked_command,
)
from crane_sim.control.measurement import CONTROLLER_NODE, Sensors, SensorSettings, measure
from crane_sim.errors import ModelError, TippingError
from crane_sim.model import kernels as kn
from crane_sim.model import schema
from crane_sim.model.drives import LimiterLog
from crane_sim.model.profiles import NS, to_ns
from crane_sim.model.scenario import Scenario
from crane_sim.model.system import CraneSimulator, Trajectory
from crane_sim.params_file import node_parameters, read_params_files

Vec = npt.NDArray[np.float64]


class ControllerRunError(ControllerError):
    """A controller stopped an offline run; trajectory holds the run up to its last good
    step."""

    def __init__(self, message: str, trajectory: Trajectory) -> None:
        super().__init__(message)
        self.trajectory = trajectory


def controller_settings(paths: list[str | Path] | tuple[str | Path, ...],
                        overrides: dict[str, Any] | None = None) -> schema.Values:
    """The checked antisway_controller parameters of params files (defaults where they have no
    such section), overrides last.

    Raises:
        ParameterError: naming the parameter, its value and what is allowed.
    """
    given = node_parameters(read_params_files(paths), CONTROLLER_NODE) | (overrides or {})
    schema.check_ros_types(schema.ANTISWAY_CONTROLLER, given, CONTROLLER_NODE)
    return schema.resolve(schema.ANTISWAY_CONTROLLER, given, CONTROLLER_NODE)


def control_setup(scenario: Scenario, settings: schema.Values) -> ControlSetup:
    """The ControlSetup of a scenario: its crane, its duty cycle as the reference, its step as
    the control period, its max_rate.* and max_accel.* limits."""
    rates = tuple(value for _, value in schema.max_rates(scenario.parameters))
    accels = tuple(value for _, value in schema.max_accels(scenario.parameters))
    return ControlSetup(scenario.dynamics, scenario.cycle, scenario.dynamics.step_ns, rates,
                        settings, accels)


class LoopCommander:
    """A controller by name with its sensors, as every offline host runs it (closed_loop, the
    FMU's controller commander): one command per control period from the model's output row.

    Args:
        name: the controller (controller_factory).
        setup: what it is built from.
        settings: antisway_controller parameters (the sensors' noise and delay).
    Raises:
        ParameterError: as build_controller; ControllerError: it raised while being built.
    """

    def __init__(self, name: str, setup: ControlSetup, settings: schema.Values) -> None:
        self.name, self.setup = name, setup
        self.controller = build_controller(name, setup)
        self.sensors = Sensors(SensorSettings.from_values(settings))

    def rates(self, row: Vec, t_ns: int) -> Vec:
        """The checked rates (4,) of the command stamped t_ns + period, from the output row
        (N_OUT,) at t_ns (ns since the run's start).

        Raises:
            ControllerError: as checked_command.
        """
        step = self.setup.period_ns
        exact = measure(row, t_ns, step, self.setup.reference(t_ns),
                        self.setup.reference(t_ns + step))
        return checked_command(self.name, self.controller, self.sensors(exact),
                               self.setup.max_rates)


def closed_loop(scenario: Scenario, settings: schema.Values, *, name: str | None = None,
                duration_s: float | None = None,
                progress: Callable[[float, float], None] | None = None) -> Trajectory:
    """Run a controller in the loop offline (the fixed-step integrator, as the node).

    Args:
        scenario: the crane, load and reference motion.
        settings: antisway_controller parameters (controller_settings).
        name: the controller (default: the parameter controller).
        duration_s: how long to run; default the duty cycle's duration.
        progress: called with (simulated s, total s) every 5 s of simulated time.
    Returns:
        The trajectory at every control period, its last row the state at the end; on a
        model failure (the stepper's ModelError: NaN, a rigid rope that would push, a position
        limit) its status is FAIL_NAN, its message says which, and it ends at the step that
        failed (a row of NaN, which bags leave out). With stability.limiter on the stepper's
        load moment limiter filters the controller's commands; the trajectory's limiter says
        what it cut.
    Raises:
        TippingError: the crane tips; its trajectory the rows up to and including the
            tipping step.
        ControllerRunError: the controller raised, or returned NaN, a wrong length or a rate
            beyond its limit: the message names it and what it returned; the trajectory up to
            the last good step is attached. ParameterError: as build_controller.
    """
    name = name or settings.text('controller')
    setup = control_setup(scenario, settings)
    commander = LoopCommander(name, setup, settings)
    sim = CraneSimulator(scenario.dynamics, np.array(setup.max_accels))
    step = setup.period_ns
    end_ns = to_ns(scenario.cycle.duration_s if duration_s is None else duration_s)
    steps = -(-end_ns // step)
    table = np.zeros((steps + 1, kn.N_OUT))
    t_ns = np.arange(steps + 1, dtype=np.int64) * step
    table[0] = sim.outputs()
    start, reported = time.perf_counter(), 0.0
    status, message = kn.OK, ''
    for k in range(steps):
        now = int(t_ns[k])
        try:
            rates = commander.rates(table[k], now)
        except ControllerError as err:
            run = Trajectory(t_ns[:k + 1], table[:k + 1], stats=_stats(k, start))
            raise ControllerRunError(f'{err}; the crane was not moved by it (run stopped at '
                                     f't = {now / NS:.3f} s)', run) from err
        try:
            sim.step(rates)
        except TippingError as err:
            # The tipping step's row is kept: the state has advanced to it.
            table[k] = sim.previous_outputs
            table[k + 1] = sim.outputs()
            err.trajectory = Trajectory(t_ns[:k + 2], table[:k + 2], stats=_stats(k + 1, start),
                                        limiter=_limiter_log(sim))
            raise
        except ModelError as err:
            status, message = kn.FAIL_NAN, str(err)
            table[k + 1] = np.nan
            steps = k + 1
            break
        table[k] = sim.previous_outputs   # its limiter_active as decided for this step
        table[k + 1] = sim.outputs()
        done = (k + 1) * step / NS
        if progress is not None and (done >= reported + 5.0 or k + 1 == steps):
            reported = done
            progress(done, end_ns / NS)
    return Trajectory(t_ns[:steps + 1], table[:steps + 1], status, message,
                      _stats(steps, start), _limiter_log(sim))


def _limiter_log(sim: CraneSimulator) -> LimiterLog | None:
    """What the stepper's load moment limiter did (None with it off)."""
    return None if sim.load_moment_limiter is None else sim.load_moment_limiter.log


def _stats(steps: int, start: float) -> dict[str, float]:
    return {'steps': float(steps), 'rejected': 0.0, 'wall_s': time.perf_counter() - start}
