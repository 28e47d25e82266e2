"""A minimal feedback controller of crane_dynamics in lockstep: it slews the crane to a target
angle from the measured slew angle (joint_states), within the drive's rate and acceleration.

The rule: the command stamped t_{k+1} is computed from the measurements stamped t_k. The crane
publishes `clock` (t_k), then the state of step k stamped t_k; this node answers joint_states
stamped t_k with the crane/command stamped t_k + 1/rate_hz, once wait_for_subscribers
subscriptions (the crane; a recorder too) have matched its publisher, so that each of them gets
every command. A `clock` repeated with the same time (the crane has waited 0.1 s without the
command it needs) means that command was lost, or not sent yet: it is sent now.

Run (docs/ros.md, "Feedback controllers"):
  python -m crane_sim.nodes.dynamics --ros-args --params-file config/antisway_demo.yaml \
      -p lockstep:=true -p wait_for_subscribers:=1
  python docs/examples/feedback_controller.py --ros-args -p target_slew_rad:=0.5
"""
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from crane_sim.model.drives import limit_rates

NS = 1_000_000_000
QOS = 100   # depth; reliable, volatile: the crane's QoS


def stamp_ns(stamp):
    return stamp.sec * NS + stamp.nanosec


class SlewController(Node):
    def __init__(self):
        super().__init__('slew_controller')
        self.target = self.declare_parameter('target_slew_rad', 0.5).value   # rad
        self.gain = self.declare_parameter('gain_per_s', 1.0).value          # 1/s
        self.max_rate = self.declare_parameter('max_rate_rad_per_s', 0.2).value
        self.max_accel = self.declare_parameter('max_accel_rad_per_s2', 0.4).value
        self.step_ns = int(round(NS / self.declare_parameter('rate_hz', 50.0).value))
        self.wait = self.declare_parameter('wait_for_subscribers', 1).value
        self.rate = 0.0        # the slew rate last commanded, rad/s
        self.state = None      # the latest joint_states
        self.last = None       # the last command sent
        self.pub = self.create_publisher(JointState, 'crane/command', QOS)
        self.create_subscription(JointState, 'joint_states', self.on_state, QOS)
        self.create_subscription(Clock, 'clock', self.on_clock, QOS)

    def on_state(self, msg):
        """The state of step k (stamped t_k): command the rates for t_k + step."""
        self.state = msg
        self.answer()

    def on_clock(self, msg):
        """A clock repeated at the time of the latest state: the crane still waits for the
        command it answers. Send it (again)."""
        if self.state is None or stamp_ns(msg.clock) != stamp_ns(self.state.header.stamp):
            return
        answered = self.last is not None and (stamp_ns(self.last.header.stamp)
                                              == stamp_ns(msg.clock) + self.step_ns)
        if answered:
            self.pub.publish(self.last)
        else:
            self.answer()

    def answer(self):
        """The command stamped t_k + step from the latest state (stamped t_k)."""
        if self.pub.get_subscription_count() < self.wait:
            return   # not every subscriber would get it: the crane's repeated clock asks again
        msg = self.state
        slew = msg.position[list(msg.name).index('slew')]
        wanted = np.clip(self.gain * (self.target - slew), -self.max_rate, self.max_rate)
        # What the drive can reach in one step: the crane's own limiter (max_accel.*).
        step_s = self.step_ns / NS
        limits = np.array([self.max_accel, np.inf, np.inf, np.inf])
        self.rate = float(limit_rates(np.array([self.rate, 0, 0, 0]),
                                      np.array([wanted, 0, 0, 0]), step_s, limits)[0])
        command = JointState(name=['slew'], velocity=[self.rate])
        stamp = stamp_ns(msg.header.stamp) + self.step_ns
        command.header.stamp.sec, command.header.stamp.nanosec = divmod(stamp, NS)
        self.last = command
        self.pub.publish(command)


def main(args=None):
    rclpy.init(args=args)
    node = SlewController()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
