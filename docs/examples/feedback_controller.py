"""A minimal feedback controller of crane_dynamics in lockstep: it slews the crane to a target
angle from the measured slew angle (joint_states), within the drive's rate and acceleration.

The rule: the command stamped t_{k+1} is computed from the measurements stamped t_k. The crane
publishes `clock` (t_k), then the state of step k stamped t_k; this node answers joint_states
stamped t_k with the crane/command stamped t_k + 1/rate_hz. A `clock` repeated with the same
time (the crane has waited 0.1 s without the command it needs) means that command was lost: it
is sent again.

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
        self.rate = 0.0        # the slew rate last commanded, rad/s
        self.last = None       # the last command sent
        self.pub = self.create_publisher(JointState, 'crane/command', QOS)
        self.create_subscription(JointState, 'joint_states', self.on_state, QOS)
        self.create_subscription(Clock, 'clock', self.on_clock, QOS)

    def on_state(self, msg):
        """The state of step k (stamped t_k): command the rates for t_k + step."""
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

    def on_clock(self, msg):
        """A repeated clock at the time the last command answered: send it again."""
        if self.last is not None and (stamp_ns(msg.clock) + self.step_ns
                                      == stamp_ns(self.last.header.stamp)):
            self.pub.publish(self.last)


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
