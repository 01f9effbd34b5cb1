"""The ROS 2 layer: the five rclpy nodes, message conversion, bags and replay."""
