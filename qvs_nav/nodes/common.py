"""What every qvs_nav node shares: typed parameter declaration with descriptors, and main()."""
import argparse
import sys

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

SENSOR_QOS = qos_profile_sensor_data
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def declare(node, parameters: dict) -> dict:
    """Declare {name: (default, description)} with descriptors; returns {name: value}."""
    values = {}
    for name, (default, description) in parameters.items():
        node.declare_parameter(name, default, ParameterDescriptor(description=description))
        values[name] = node.get_parameter(name).value
    return values


def run_node(name: str, role: str, factory, argv=None) -> int:
    """`--help` prints the node's role; otherwise init rclpy, spin the node until shutdown."""
    args = sys.argv[1:] if argv is None else argv
    own = args[: args.index("--ros-args")] if "--ros-args" in args else args
    if "--help" in own or "-h" in own:
        argparse.ArgumentParser(prog=name, description=f"qvs_nav {name}: {role}. ROS arguments after "
                                "--ros-args (parameters: -p name:=value).").print_help()
        return 0
    rclpy.init(args=[name] + args)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
