"""The live bench's floor (eval/relay.py): two relay processes pass an image on to a status
stamped as the image, and go down on SIGINT."""

import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from ros_harness import Harness
from sensor_msgs.msg import Image

from qvs_nav.ros.common import COMMAND_QOS, SENSOR_QOS
from qvs_nav.ros.convert import from_time, image_message
from qvs_nav.ros.processes import spawn, stop_nodes


def test_two_relays_turn_each_image_into_a_status_stamped_as_it(context, tmp_path):
    relays = {
        stage: spawn([sys.executable, "-m", "qvs_nav.eval.relay", stage], tmp_path / stage)
        for stage in ("image", "status")
    }
    h = Harness(context, [])
    try:
        camera = h.client.create_publisher(Image, "camera/image_raw", SENSOR_QOS)
        stamps = []
        h.client.create_subscription(
            DiagnosticArray,
            "floor/status",
            lambda m: stamps.append(from_time(m.header.stamp)),
            COMMAND_QOS,
        )
        image = np.zeros((48, 64), np.uint8)
        sent = [12.5 + 0.1 * k for k in range(200)]

        def send():
            camera.publish(image_message(image, sent[len(stamps) % len(sent)], "camera"))
            h.spin_until(lambda: False, 0.05)

        assert h.spin_until(lambda: send() or len(stamps) >= 3, 30.0)
        # each status carries the stamp of an image sent (to the nanosecond of the message)
        assert all(np.min(np.abs(np.array(sent) - s)) < 1e-9 for s in stamps)
    finally:
        codes = stop_nodes(relays)
        h.close()
    assert codes == {"image": 0, "status": 0}
