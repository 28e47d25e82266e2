"""`crane-sim trajectory send FILE.yaml`: a FollowJointTrajectory client for users without
ros2cli. It reads a JointTrajectory (or a whole goal with tolerances) written in YAML, sends it
to the trajectory controller's action, shows progress once a second (the crane's clock and the
time into the trajectory), and prints the result code, its error_string and the joints' final
errors. --timeout bounds the whole wait: for the action server, the goal response and the
result.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from crane_sim.errors import CraneSimError
from crane_sim.runtime.trajectory import JOINTS, NS, Goal, ResultCode, load_trajectory_file


class ClientError(CraneSimError):
    """The action server was not found, or did not answer in time."""


def goal_message(goal: Goal) -> Any:
    """The FollowJointTrajectory.Goal message of a plain Goal."""
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointTolerance
    from trajectory_msgs.msg import JointTrajectoryPoint

    msg = FollowJointTrajectory.Goal()
    msg.trajectory.joint_names = list(goal.joint_names)
    msg.trajectory.header.stamp.sec, msg.trajectory.header.stamp.nanosec = divmod(
        goal.stamp_ns, NS)
    for p in goal.points:
        point = JointTrajectoryPoint()
        point.positions, point.velocities = list(p.positions), list(p.velocities)
        point.accelerations, point.effort = list(p.accelerations), list(p.effort)
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(
            p.time_from_start_ns, NS)
        msg.trajectory.points.append(point)
    for target, source in ((msg.path_tolerance, goal.path_tolerance),
                           (msg.goal_tolerance, goal.goal_tolerance)):
        target.extend(JointTolerance(name=t.name, position=t.position, velocity=t.velocity,
                                     acceleration=t.acceleration) for t in source)
    msg.goal_time_tolerance.sec, msg.goal_time_tolerance.nanosec = divmod(
        goal.goal_time_tolerance_ns, NS)
    return msg


def send(path: Path, *, action: str = '/crane_trajectory_controller/follow_joint_trajectory',
         server_timeout_s: float = 30.0, timeout_s: float | None = None,
         say: Any = print) -> int:
    """Send the goal of a trajectory file and wait for its result.

    Args:
        path: the trajectory (crane_sim.runtime.trajectory.goal_from_mapping's YAML).
        action: the action's name.
        server_timeout_s: how long to wait for the action server, wall s (without timeout_s).
        timeout_s: how long to wait in all (for the server, the goal response and the result),
            wall s (default: server_timeout_s for the server, then 60 s plus ten times the
            trajectory's length for the result).
        say: where progress and the result go.
    Returns:
        0 for SUCCESSFUL, 1 for any other result code or a rejected goal.
    Raises:
        ParameterError: the file is not a trajectory.
        ClientError: no action server, or no result in time.
    """
    import rclpy
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionClient
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    goal = load_trajectory_file(path)
    length_s = goal.points[-1].time_from_start_ns / NS if goal.points else 0.0
    started = time.monotonic()
    if timeout_s is not None:
        server_timeout_s = timeout_s
    context = Context()
    rclpy.init(context=context, args=[])
    node = rclpy.create_node('crane_sim_trajectory_client', context=context,
                             start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    last: dict[str, Any] = {}

    def spin_until(future: Any, what: str, seconds: float) -> Any:
        end = time.monotonic() + seconds if timeout_s is None else started + timeout_s
        while not future.done():
            if time.monotonic() > end:
                within = seconds if timeout_s is None else timeout_s
                raise ClientError(f'no {what} within {within:g} s from {action}'
                                  + (' (--timeout)' if timeout_s is not None else ''))
            executor.spin_once(timeout_sec=0.1)
        return future.result()

    def on_feedback(msg: Any) -> None:
        fb = msg.feedback
        last['error'] = list(fb.error.positions)
        now = time.monotonic()
        if now - last.get('said', 0.0) >= 1.0:
            last['said'] = now
            t = fb.header.stamp.sec + fb.header.stamp.nanosec / NS
            into = fb.desired.time_from_start.sec + fb.desired.time_from_start.nanosec / NS
            worst = max((abs(e) for e in fb.error.positions), default=0.0)
            say(f'  crane clock {t:9.3f} s, {into:7.3f} s into the trajectory, largest joint '
                f'error {worst:.3g}')

    try:
        client = ActionClient(node, FollowJointTrajectory, action)
        end = started + server_timeout_s
        while not client.server_is_ready():
            if time.monotonic() > end:
                raise ClientError(f'no action server {action} within {server_timeout_s:g} s '
                                  + ('(--timeout) ' if timeout_s is not None else '')
                                  + '(is the trajectory controller running, in this ROS '
                                  'domain?)')
            executor.spin_once(timeout_sec=0.1)
        say(f'sending {len(goal.points)} points over {length_s:g} s to {action}')
        handle = spin_until(client.send_goal_async(goal_message(goal),
                                                   feedback_callback=on_feedback),
                            'goal response', 30.0)
        if not handle.accepted:
            say('goal rejected by the controller: the crane is not running (no joint_states) '
                "or the goal fails its checks; the controller's log says which")
            return 1
        response = spin_until(handle.get_result_async(), 'result', 60.0 + 10.0 * length_s)
        result = response.result
        code = ResultCode(result.error_code) if result.error_code in set(
            ResultCode) else result.error_code
        name = code.name if isinstance(code, ResultCode) else str(code)
        say(f'result: {name} ({result.error_code}): {result.error_string}')
        if 'error' in last:
            say('final joint errors: ' + ', '.join(
                f'{n} {e:+.3g}' for n, e in zip(JOINTS, last['error'])))
        return 0 if result.error_code == ResultCode.SUCCESSFUL else 1
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def main(path: Path, namespace: str = '', timeout_s: float | None = None) -> int:
    """The command's body (crane_sim.cli): the controller under namespace ('' the root)."""
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    try:
        return send(path, action=f'{ns}/crane_trajectory_controller/follow_joint_trajectory',
                    timeout_s=timeout_s)
    except ClientError as err:
        print(f'crane-sim: error: {err}', file=sys.stderr)
        return 1
