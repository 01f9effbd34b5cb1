"""Nodes under test on one executor with a client node of the test's, on a test-driven /clock.

Every node is created with use_sim_time=True (SIM_TIME); `advance` publishes /clock in steps
and spins, so simulated time passes only when the test says so. `spin_until` waits for DDS to
deliver (a bound in wall seconds on message transport, not a wait for a simulated event).
"""

import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from qvs_nav.ros.common import COMMAND_QOS
from qvs_nav.ros.convert import from_time, to_time

SIM_TIME = Parameter("use_sim_time", value=True)


PINHOLE = [500.0, 500.0, 319.5, 239.5, 640.0, 480.0]  # the shipped scenes' camera


def parameters(**values) -> list:
    """Parameter overrides for a node under test: the given values, on simulated time."""
    return [SIM_TIME] + [Parameter(name, value=value) for name, value in values.items()]


class Harness:
    """Nodes under test, a client node and an executor; closed by the test, or by the context
    fixture after a test that failed before it could (OPEN), so that no node of a failed test
    stays in the ROS graph for the next one (a latched goal image would be its goal)."""

    OPEN = []

    def __init__(self, context, nodes, start: float = 100.0):
        Harness.OPEN.append(self)
        self.nodes = list(nodes)
        self.client = rclpy.create_node("test_client", context=context)
        self.now = start
        self.clock_pub = self.client.create_publisher(Clock, "/clock", COMMAND_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        for node in self.nodes + [self.client]:
            self.executor.add_node(node)

    def spin_until(self, condition, timeout: float = 20.0) -> bool:
        end = time.monotonic() + timeout
        while not condition() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return bool(condition())

    def advance(self, seconds: float, step: float = 0.01, spins: int = 3) -> None:
        """Simulated time moves on by `seconds` in clock ticks of `step`, spinning after each."""
        for _ in range(int(round(seconds / step))):
            self.now = round(self.now + step, 9)
            self.clock_pub.publish(Clock(clock=to_time(self.now)))
            for _ in range(spins):
                self.executor.spin_once(timeout_sec=0.005)

    def on_clock(self, node) -> bool:
        """The node's clock reads the test's /clock, not the wall clock."""
        self.advance(0.05)
        self.spin_until(
            lambda: abs(from_time(node.get_clock().now().to_msg()) - self.now) < 1e-9, 5.0
        )
        return abs(from_time(node.get_clock().now().to_msg()) - self.now) < 1e-9

    def close(self) -> None:
        if self not in Harness.OPEN:
            return
        Harness.OPEN.remove(self)
        self.executor.shutdown()
        for node in self.nodes + [self.client]:
            node.destroy_node()
