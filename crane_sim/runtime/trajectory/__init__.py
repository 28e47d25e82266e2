"""Joint trajectories as ros2_controllers' joint_trajectory_controller follows them (Jazzy,
velocity command interface), without ROS: checking, interpolation, input shaping, sampling,
tolerances, stops, forward commands.

The trajectory controller node (crane_sim.nodes.trajectory_controller) turns messages into the
plain data here (Goal, Point) and the follower's commands into crane/command messages; offline
runs (crane-sim simulate --commander trajectory) sample the same plan.

Interpolation, segment by segment, by what both of its points hold (as the controller's
Trajectory::interpolate_between_points): positions only, linear; positions and velocities,
cubic; positions, velocities and accelerations, quintic. Before the first point the trajectory
starts from the crane's state when it arrives (positions, the commanded rates, zero
acceleration). A header stamp of zero starts it at that time, a later one then; the points of a
trajectory whose start lies in the past that are already past are skipped (the crane goes from
where it is to the first point still ahead), and one that ends in the past is refused
(OLD_HEADER_TIMESTAMP).

Times are integer nanoseconds where they are stored; the polynomials are evaluated in seconds
from the trajectory's start.

The package: goals (what a goal holds and its checks), tolerances (path and goal checks),
interpolation (the plan, its limits, the rate limiter), follower (the state machine), controller
(the node's setup); every name is importable from crane_sim.runtime.trajectory as before.
"""
from __future__ import annotations

from crane_sim.runtime.trajectory.controller import (  # noqa: F401
    ControllerSetup,
    controller_setup,
    file_plan,
)
from crane_sim.runtime.trajectory.follower import (  # noqa: F401
    Follower,
    Mode,
    Tick,
    command_table,
)
from crane_sim.runtime.trajectory.goals import (  # noqa: F401
    JOINTS,
    MAX_POINTS,
    MAX_SAMPLES,
    MAX_START_DELAY_S,
    NS,
    POSITION_UNITS,
    Goal,
    Limits,
    Outcome,
    Point,
    ResultCode,
    Settings,
    Tolerance,
    TrajectoryRefused,
    Vec,
    check_forward_command,
    check_goal_shape,
    check_joints_parameter,
    cycle_goal,
    goal_from_mapping,
    goal_mapping,
    load_trajectory_file,
    settings_from_parameters,
)
from crane_sim.runtime.trajectory.interpolation import (  # noqa: F401
    MAX_LIMITED_SAMPLES,
    NO_SHAPING,
    Plan,
    ShaperTable,
    brake_for_limits,
    check_limits,
    commanded_rates,
    design_shapers,
    limit_rates,
    plan,
)
from crane_sim.runtime.trajectory.tolerances import (  # noqa: F401
    goal_outcome,
    path_violation,
)
