"""Bags in the rosbag2 layout with MCAP storage: write, read, inspect, recover. No rclpy here."""
