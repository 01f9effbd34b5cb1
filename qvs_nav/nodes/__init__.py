"""The five rclpy nodes of qvs_nav, one per module, each a thin adapter over qvs_nav.core."""
