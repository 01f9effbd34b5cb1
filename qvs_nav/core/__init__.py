"""The science of qvs_nav: numpy and OpenCV only, never rclpy."""
