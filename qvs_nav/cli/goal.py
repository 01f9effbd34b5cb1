"""`qvs-nav goal` and `qvs-nav status`: a navigation asked for and watched over ROS 2, the same
as `ros2 service call /plan_path ...` and `ros2 topic echo /status` on a full ROS install."""

import time
from pathlib import Path


def add_parser(sub) -> None:
    goal = sub.add_parser(
        "goal",
        help="ask path_planner for a path to a goal (a memory image or "
        "an image file) from the current camera view; print the path",
    )
    which = goal.add_mutually_exclusive_group(required=True)
    which.add_argument("--memory-id", type=int, help="the goal is this memory image")
    which.add_argument(
        "--image", type=Path, help="the goal view: an image file, published latched on goal_image"
    )
    goal.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for plan_path")
    goal.set_defaults(run=run_goal)
    status = sub.add_parser(
        "status", help="print the controller's state and interest set as they change"
    )
    status.add_argument(
        "--until",
        nargs="*",
        default=["done", "stalled", "lost"],
        help="states that end the watch (none: watch until interrupted)",
    )
    status.add_argument("--timeout", type=float, default=0.0, help="seconds (0: no limit)")
    status.set_defaults(run=run_status)


def _node(name: str):
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    return rclpy.create_node(name, context=context), context


def run_goal(args) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.srv import GetPlan
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Image
    from std_msgs.msg import Header

    from qvs_nav.cli.memory import read_image
    from qvs_nav.core.errors import QvsNavError
    from qvs_nav.ros.common import LATCHED_QOS
    from qvs_nav.ros.convert import image_message

    node, context = _node("qvs_nav_goal")
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        frame = ""
        if args.image is not None:
            publisher = node.create_publisher(Image, "goal_image", LATCHED_QOS)
            publisher.publish(image_message(read_image(args.image), 0.0, "camera"))
        else:
            frame = f"memory/{args.memory_id}"
        client = node.create_client(GetPlan, "plan_path")
        if not client.wait_for_service(timeout_sec=args.timeout):
            raise QvsNavError("no plan_path service (is path_planner running?)")
        request = GetPlan.Request(goal=PoseStamped(header=Header(frame_id=frame)))
        end = time.monotonic() + args.timeout
        while True:  # the planner needs a camera frame and the goal: ask until it has them
            future = client.call_async(request)
            executor.spin_until_future_complete(
                future, timeout_sec=max(0.1, end - time.monotonic())
            )
            frames = (
                [p.header.frame_id for p in future.result().plan.poses] if future.done() else []
            )
            if frames or time.monotonic() > end:
                break
            time.sleep(0.5)
        if not frames:
            raise QvsNavError("plan_path returned no path (see path_planner's log)")
        print("path " + " -> ".join(frames))
        return 0
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def run_status(args) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    from qvs_nav.ros.common import COMMAND_QOS

    node, context = _node("qvs_nav_status")
    last = {"state": None}

    def on_status(msg):
        s = msg.status[0]
        values = {kv.key: kv.value for kv in s.values}
        state = values.get("state", "")
        if state != last["state"] or "interest" in values and values["interest"] != last.get("i"):
            print(f"{state:<12} {s.message}", flush=True)
        last.update(state=state, i=values.get("interest"))

    node.create_subscription(DiagnosticArray, "status", on_status, COMMAND_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    end = time.monotonic() + args.timeout if args.timeout > 0 else float("inf")
    try:
        while time.monotonic() < end and last["state"] not in args.until:
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    return 0 if last["state"] == "done" or not args.until else 1
