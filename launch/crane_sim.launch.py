"""ros2 launch crane_sim crane_sim.launch.py [params_file:=F] [namespace:=NS] [record:=true]
    [rviz:=true]

The graph of `crane-sim run` (crane_sim/launcher.py) for installs that have `launch`:
crane_dynamics (lockstep, paused at the end of the cycle), control_profiles and, with
record:=true, the recorder into bag_output; with rviz:=true, rviz2 with
config/rviz/crane_sim.rviz (the crane from robot_description, /tf, the markers). Every node but
the crane runs on simulation time (the recorder's log times are then simulation times).
Unlike `crane-sim run`, launch keeps the graph up after the cycle (the crane pauses at
stop_at_s); Ctrl-C ends it and the recorder finishes its bag.
"""
from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory('crane_sim'), 'config')
    params_file = LaunchConfiguration('params_file')
    namespace = LaunchConfiguration('namespace')
    # Under a namespace, rclpy's time source (absolute /clock) follows the crane's own clock.
    clock_remap = [('/clock', 'clock')]
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=os.path.join(
            config, 'paper_cycle.yaml'), description='crane_dynamics and control_profiles'),
        DeclareLaunchArgument('namespace', default_value='', description='the crane namespace'),
        DeclareLaunchArgument('real_time_factor', default_value='0.0',
                              description='1.0: real time; 0.0: as fast as it goes'),
        DeclareLaunchArgument('stop_at_s', default_value='50.0',
                              description='pause the crane at this simulation time, s'),
        DeclareLaunchArgument('record', default_value='false', description='run the recorder'),
        DeclareLaunchArgument('bag_output', default_value='crane_sim_bag',
                              description='bag folder the recorder creates'),
        DeclareLaunchArgument('rviz', default_value='false',
                              description='start rviz2 with config/rviz/crane_sim.rviz'),
        Node(package='rviz2', executable='rviz2', name='rviz2', namespace=namespace,
             output='screen', remappings=clock_remap,
             arguments=['-d', os.path.join(config, 'rviz', 'crane_sim.rviz')],
             condition=IfCondition(LaunchConfiguration('rviz')),
             parameters=[{'use_sim_time': True}]),
        Node(package='crane_sim', executable='recorder', name='recorder',
             namespace=namespace, output='screen', remappings=clock_remap,
             condition=IfCondition(LaunchConfiguration('record')),
             parameters=[os.path.join(config, 'recorder.yaml'),
                         {'output': LaunchConfiguration('bag_output')}]),
        Node(package='crane_sim', executable='dynamics', name='crane_dynamics',
             namespace=namespace, output='screen',
             parameters=[params_file, {
                 'lockstep': True,
                 'real_time_factor': LaunchConfiguration('real_time_factor'),
                 'stop_at_s': LaunchConfiguration('stop_at_s')}]),
        Node(package='crane_sim', executable='control_profiles', name='control_profiles',
             namespace=namespace, output='screen', remappings=clock_remap,
             parameters=[params_file, {'use_sim_time': True}]),
    ])
