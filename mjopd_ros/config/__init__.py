"""Parameter validation without rclpy."""
