"""qvs_nav on a robot: memory_server, path_planner, tracker and servo_controller.

    ros2 launch qvs_nav navigate.launch.py memory:=/path/to/memory \
        image:=/camera/color/image_raw camera_info:=/camera/color/camera_info \
        cmd_vel:=/cmd_vel command_frame:=base use_stamped:=true \
        camera_mount:='[0.2, 0.0, 0.3, 0.0, 0.1745, 0.0]'

The parameters come from params_file (config/nodes.yaml by default: every node's defaults),
then from the arguments below. The goal is an image on `goal_image`; a plan is asked with the
plan_path service (docs/real_robot.md).
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

ARGUMENTS = {
    "memory": ("", "the visual memory directory (qvs-nav teach, memory build)"),
    "image": ("camera/image_raw", "the camera's image topic"),
    "camera_info": ("camera/camera_info", "the camera's camera_info topic"),
    "cmd_vel": ("cmd_vel", "the robot's velocity command topic"),
    "kinematics": ("arm6", "arm6, camera5 or planar: the degrees of freedom the law commands"),
    "method": ("qualitative", "qualitative, ibvs-each or ibvs-skip"),
    "command_frame": ("camera", "camera (optical frame) or base (base_frame, via camera_mount)"),
    "camera_mount": ("[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]", "x y z roll pitch yaw of the camera link"),
    "base_frame": ("base_link", "the robot's base frame"),
    "use_stamped": ("false", "cmd_vel as TwistStamped"),
    "max_linear_speed": ("0.2", "m/s per axis"),
    "max_angular_speed": ("0.6", "rad/s per axis"),
    "max_linear_acceleration": ("0.0", "m/s^2 per axis (0: none)"),
    "max_angular_acceleration": ("0.0", "rad/s^2 per axis (0: none)"),
    "use_sim_time": ("false", "every node on /clock"),
    "params_file": (
        PathJoinSubstitution([FindPackageShare("qvs_nav"), "config", "nodes.yaml"]),
        "the nodes' parameters file",
    ),
}


def text(name: str) -> ParameterValue:
    """A string parameter from an argument, taken as it is (not read as YAML: "" stays "")."""
    return ParameterValue(LaunchConfiguration(name), value_type=str)


def generate_launch_description() -> LaunchDescription:
    arg = LaunchConfiguration
    camera_topics = [
        ("camera/image_raw", arg("image")),
        ("camera/camera_info", arg("camera_info")),
    ]
    common = {"use_sim_time": arg("use_sim_time")}
    nodes = [
        Node(
            package="qvs_nav",
            executable="memory_server",
            parameters=[arg("params_file"), {**common, "memory": text("memory")}],
            output="screen",
        ),
        Node(
            package="qvs_nav",
            executable="path_planner",
            parameters=[arg("params_file"), common],
            remappings=camera_topics,
            output="screen",
        ),
        Node(
            package="qvs_nav",
            executable="tracker",
            parameters=[arg("params_file"), common],
            remappings=camera_topics,
            output="screen",
        ),
        Node(
            package="qvs_nav",
            executable="servo_controller",
            parameters=[
                arg("params_file"),
                {
                    **common,
                    "kinematics": text("kinematics"),
                    "method": text("method"),
                    "command_frame": text("command_frame"),
                    "camera_mount": arg("camera_mount"),
                    "base_frame": text("base_frame"),
                    "use_stamped": arg("use_stamped"),
                    "max_linear_speed": arg("max_linear_speed"),
                    "max_angular_speed": arg("max_angular_speed"),
                    "max_linear_acceleration": arg("max_linear_acceleration"),
                    "max_angular_acceleration": arg("max_angular_acceleration"),
                },
            ],
            remappings=[("camera/camera_info", arg("camera_info")), ("cmd_vel", arg("cmd_vel"))],
            output="screen",
        ),
    ]
    declared = [
        DeclareLaunchArgument(name, default_value=default, description=text)
        for name, (default, text) in ARGUMENTS.items()
    ]
    return LaunchDescription(declared + nodes)
