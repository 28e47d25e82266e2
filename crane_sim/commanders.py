"""The commanders that `crane-sim run` and `crane-sim simulate` can drive the crane with
(--commander NAME): one line each in COMMANDERS.

A commander is a node that publishes crane/command (one at a time per crane) and, for offline
runs, the actuator motion it makes the crane follow. Nothing here imports rclpy.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.errors import ParameterError
from crane_sim.model.profiles import to_ns
from crane_sim.model.schema import TRAJECTORY_NODE
from crane_sim.params_file import node_parameters, read_params_files


@dataclass(frozen=True)
class Request:
    """What a run asks of its commander: the params files, --shaper, --trajectory,
    --duration (s; None: the commander's own), -c overrides."""

    params_files: tuple[Path, ...]
    shaper: str | None = None
    trajectory: Path | None = None
    duration_s: float | None = None
    controller_overrides: tuple[tuple[str, Any], ...] = ()
    """antisway_controller parameters over the params files (-c name:=value)."""


@dataclass(frozen=True)
class Commanded:
    """What a commander makes of a request, checked before anything runs.

    node: the module under crane_sim.nodes; node_args: its ROS arguments (-p name:=value);
    duration_s: how long the run lasts; segments: for offline runs, the actuator motion from 0
    to duration_s (a model.profiles.SegmentTable; None: the scenario's duty cycle);
    node_section: (node name, parameters) of a params file written for the node after the
    run's (so that a node with no section of its own in them still has one); controller: the
    closed-loop controller an offline run puts in the loop (crane_sim.control.loop), None for
    a feed-forward commander; recorded: the commander's own topics (relative names) that a
    recorded run records beside the recorder's; built, settings: that controller as built here
    (once, to check it before anything runs) and its checked antisway_controller parameters,
    which an offline run uses as they are (a ROS run's node builds its own in its process).
    """

    node: str
    node_args: tuple[str, ...]
    duration_s: float
    segments: Any = None
    node_section: tuple[str, dict[str, Any]] | None = None
    controller: str | None = None
    recorded: tuple[str, ...] = ()
    built: Any = None
    settings: Any = None


RUN_COMMANDS_AHEAD = 1
"""control_profiles' commands_ahead in crane-sim run (its crane is in lockstep)."""


def _profiles(request: Request, scenario: Any) -> Commanded:
    if request.trajectory is not None:
        raise ParameterError('--trajectory: the profiles commander follows the duty cycle of '
                             'the params files; allowed: --commander trajectory with it')
    # The graph's crane runs in lockstep: each command may arrive a period before it is asked
    # for, so the crane never waits on the round trip (docs/ros.md, "Command semantics").
    args: tuple[str, ...] = ('-p', f'commands_ahead:={RUN_COMMANDS_AHEAD}')
    if request.shaper is not None:
        args += ('-p', f'shaper:={request.shaper}')
    duration = scenario.cycle.duration_s if request.duration_s is None else request.duration_s
    return Commanded('control_profiles', args, duration)


def _trajectory(request: Request, scenario: Any) -> Commanded:
    import numpy as np

    from crane_sim.model.commanded import command_segments
    from crane_sim.runtime.trajectory import command_table, controller_setup, file_plan
    if request.trajectory is None:
        raise ParameterError('--commander trajectory: no --trajectory FILE.yaml given; '
                             'allowed: a JointTrajectory in YAML (config/trajectories/)')
    path = Path(request.trajectory).resolve()
    own = node_parameters(read_params_files(list(request.params_files)), TRAJECTORY_NODE)
    if request.shaper is not None:
        own['shaper'] = request.shaper
    own['trajectory_file'] = str(path)
    setup = controller_setup(scenario.parameters, own)
    plan = file_plan(setup, path)
    duration = plan.end_ns / 1e9 if request.duration_s is None else request.duration_s
    q0 = np.array(setup.dynamics.q0, dtype=float)
    t_ns, rates = command_table(plan, q0, setup.limits, setup.settings, to_ns(duration))
    segments = command_segments(q0, t_ns, rates, to_ns(duration), hold=False)
    section = {'trajectory_file': str(path)}
    if request.shaper is not None:
        section['shaper'] = request.shaper
    return Commanded('trajectory_controller', (), duration, segments,
                     (TRAJECTORY_NODE, section),
                     recorded=(f'{TRAJECTORY_NODE}/controller_state',))


def _controller(name: str, request: Request, scenario: Any) -> Commanded:
    """A closed-loop controller of crane_sim.control (by name or module:attribute), run by the
    antisway_controller node; its reference is control_profiles' duty cycle (shaped by
    --shaper through a control_profiles section for the node)."""
    from crane_sim.control.interface import build_controller
    from crane_sim.control.loop import control_setup, controller_settings
    if request.trajectory is not None:
        raise ParameterError(f'--trajectory: the controller {name} follows the duty cycle of '
                             'the params files; allowed: --commander trajectory with it')
    over = {'controller': name} | dict(request.controller_overrides)
    settings = controller_settings(list(request.params_files), over)
    built = build_controller(name, control_setup(scenario, settings))
    duration = scenario.cycle.duration_s if request.duration_s is None else request.duration_s
    section = None if request.shaper is None else ('control_profiles',
                                                   {'shaper': request.shaper})
    args = tuple(arg for k, v in over.items() for arg in ('-p', f'{k}:={v}'))
    return Commanded('antisway_controller', args, duration, node_section=section,
                     controller=name, built=built, settings=settings)


COMMANDERS: dict[str, tuple[str, Callable[[Request, Any], Commanded]]] = {
    'profiles': ('control_profiles: the duty cycle of the params files', _profiles),
    'trajectory': ('the trajectory controller following --trajectory FILE.yaml', _trajectory),
}
"""--commander NAME: (what it is, how it answers a request for a scenario). Any other name is
a closed-loop controller of crane_sim.control (feedback, or module:attribute of a user's)."""

COMMANDER_HELP = ('what commands the crane: ' + '; '.join(
    f'{name}: {what}' for name, (what, _) in COMMANDERS.items())
    + '; feedback: the anti-sway controller in the loop; module:attribute: your controller '
    'class (docs/control.md)')
"""The --commander help of crane-sim simulate and run."""


def commanded(name: str, request: Request, scenario: Any) -> Commanded:
    """What commander name makes of a request for a scenario (model.scenario.Scenario).

    Raises:
        ParameterError: what the commander refuses (a missing or bad trajectory; an unknown
            controller, or one that cannot be built from its parameters).
    """
    if name not in COMMANDERS:
        return _controller(name, request, scenario)
    return COMMANDERS[name][1](request, scenario)
