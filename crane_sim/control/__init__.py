"""Controllers in the loop: the interface (what a controller measures and returns), the
controllers known by name, and the offline host. Pure core: no rclpy."""
