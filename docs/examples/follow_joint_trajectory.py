"""A FollowJointTrajectory client of one's own: plain rclpy and control_msgs, nothing of
crane_sim. It reads where the crane's four joints are (joint_states), sends a goal that moves
each by the amounts given in duration_s seconds (one point, at rest at its end), prints the
feedback once a second (the crane's clock, the time into the trajectory, the largest error) and
the result; its exit code is 0 for SUCCESSFUL, 1 for anything else (a rejected goal too).

Run (docs/ros.md, "crane_trajectory_controller"), the crane and the controller first:
  python -m crane_sim.nodes.dynamics --ros-args --params-file config/antisway_demo.yaml
  python -m crane_sim.nodes.trajectory_controller --ros-args \
      --params-file config/antisway_demo.yaml --params-file config/trajectory_controller.yaml
  python docs/examples/follow_joint_trajectory.py --ros-args -p move:='[0.3, 0.05, 0.1, 0.2]'
"""
import sys

import rclpy
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionClient
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

JOINTS = ['slew', 'luff_cylinder', 'telescope', 'winch']   # rad, m, m, m
ACTION = 'crane_trajectory_controller/follow_joint_trajectory'
NS = 1_000_000_000


def seconds(t):
    return t.sec + t.nanosec / NS


class Client(Node):
    def __init__(self):
        super().__init__('follow_joint_trajectory_client')
        self.move = list(self.declare_parameter('move', [0.3, 0.0, 0.0, 0.0]).value)
        self.duration_s = self.declare_parameter('duration_s', 4.0).value
        self.timeout_s = self.declare_parameter('timeout_s', 60.0).value   # wall s
        self.state = None
        self.create_subscription(JointState, 'joint_states', self.on_state, 10)
        self.client = ActionClient(self, FollowJointTrajectory, ACTION)
        self.said = -1.0

    def on_state(self, msg):
        self.state = dict(zip(msg.name, msg.position))

    def on_feedback(self, msg):
        fb = msg.feedback
        now = seconds(fb.header.stamp)
        if now - self.said >= 1.0:
            self.said = now
            worst = max(abs(e) for e in fb.error.positions)
            print(f'crane clock {now:.3f} s, {seconds(fb.desired.time_from_start):.3f} s into '
                  f'the trajectory, largest error {worst:.3g}', flush=True)

    def wait(self, done, what):
        end = self.get_clock().now().nanoseconds + int(self.timeout_s * NS)
        while not done():
            if self.get_clock().now().nanoseconds > end:
                raise TimeoutError(f'no {what} within {self.timeout_s:g} s')
            rclpy.spin_once(self, timeout_sec=0.1)

    def run(self):
        self.wait(self.client.server_is_ready, f'action server {ACTION}')
        self.wait(lambda: self.state is not None, 'joint_states')
        goal = FollowJointTrajectory.Goal()
        goal.trajectory.joint_names = JOINTS
        end = JointTrajectoryPoint()
        end.positions = [self.state[j] + d for j, d in zip(JOINTS, self.move)]
        end.velocities = [0.0] * 4
        end.time_from_start.sec, end.time_from_start.nanosec = divmod(
            int(self.duration_s * NS), NS)
        goal.trajectory.points = [end]
        sent = self.client.send_goal_async(goal, feedback_callback=self.on_feedback)
        self.wait(sent.done, 'goal response')
        handle = sent.result()
        if not handle.accepted:
            print('goal rejected (the controller logs why)', flush=True)
            return 1
        result = handle.get_result_async()
        self.wait(result.done, 'result')
        res = result.result().result
        print(f'result: error_code {res.error_code}: {res.error_string}', flush=True)
        return 0 if res.error_code == FollowJointTrajectory.Result.SUCCESSFUL else 1


def main():
    rclpy.init()
    node = Client()
    try:
        return node.run()
    except TimeoutError as err:
        print(f'error: {err}', file=sys.stderr, flush=True)
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
