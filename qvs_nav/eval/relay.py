"""The live loop's floor (`qvs-nav bench --live`): two plain rclpy processes that pass each camera
image on as the tracker and the controller do, doing nothing else.

`python -m qvs_nav.eval.relay image` takes camera/image_raw as the tracker does (LATEST_QOS) and
publishes the same Image on floor/image (SENSOR_QOS, as tracked_points); `... status` takes
floor/image and publishes a DiagnosticArray stamped as the image on floor/status (COMMAND_QOS, as
the controller's status). From an image to its floor/status is what the transport, the
serialization and the executors of two processes cost, with the nodes' QoS and executor.
"""

import signal
import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Image

from qvs_nav.ros.common import COMMAND_QOS, EXECUTORS, LATEST_QOS, SENSOR_QOS

STAGES = {
    # stage: (input topic, its QoS, output topic, its type, its QoS)
    "image": ("camera/image_raw", LATEST_QOS, "floor/image", Image, SENSOR_QOS),
    "status": ("floor/image", SENSOR_QOS, "floor/status", DiagnosticArray, COMMAND_QOS),
}


def _status(image: Image) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = image.header.stamp
    msg.status = [DiagnosticStatus(name="qvs_nav/floor")]
    return msg


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0] not in STAGES:
        print(f"usage: python -m qvs_nav.eval.relay {{{','.join(STAGES)}}}", file=sys.stderr)
        return 2
    source, source_qos, target, kind, target_qos = STAGES[argv[0]]
    stop = []
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGINT, signal.SIGTERM):  # as the nodes do (ros/common.run_node)
        signal.signal(signum, lambda number, _frame: stop.append(number))
    node = rclpy.create_node(f"qvs_nav_floor_{argv[0]}")
    publisher = node.create_publisher(kind, target, target_qos)
    convert = (lambda m: m) if kind is Image else _status
    node.create_subscription(Image, source, lambda m: publisher.publish(convert(m)), source_qos)
    executor = EXECUTORS["events"]()
    executor.add_node(node)
    try:
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
