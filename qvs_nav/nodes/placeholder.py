"""Entry point shared by the node executables until their rclpy nodes land (the ROS nodes issue)."""
import argparse
import sys


def run_placeholder(name: str, role: str, argv=None) -> int:
    """Answer --help with the node's role; otherwise say clearly that the node is not implemented yet."""
    parser = argparse.ArgumentParser(prog=name, description=f"qvs_nav {name}: {role}")
    parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    print(f"qvs_nav {name}: not implemented yet; the rclpy node arrives with the ROS nodes issue.", file=sys.stderr)
    return 2
