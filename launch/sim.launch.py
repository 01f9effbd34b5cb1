"""qvs_nav in its simulator: sim_camera_robot and the four navigation nodes, on its /clock.

    ros2 launch qvs_nav sim.launch.py memory:=out/demo/memory scene:=planar kinematics:=arm6

Teach the memory first (`qvs-nav teach --scene planar --out out/demo/memory`), publish the goal
image on `goal_image` and call plan_path (`qvs-nav goal`, docs/cli.md).
"""

from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription

ARGUMENTS = {
    "memory": ("", "the visual memory directory"),
    "scene": ("planar", "a shipped scene's name or a scene file"),
    "kinematics": ("arm6", "arm6, camera5 or planar"),
    "start_pose": ("[-0.6, -0.4, -0.8, 0.0, 0.0, 0.0]", "tx ty tz rx ry rz of the camera"),
    "encoding": ("mono8", "mono8, rgb8 or bgr8"),
    "method": ("qualitative", "qualitative, ibvs-each or ibvs-skip"),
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
    simulator = Node(
        package="qvs_nav",
        executable="sim_camera_robot",
        parameters=[
            arg("params_file"),
            {
                "scene": text("scene"),
                "kinematics": text("kinematics"),
                "start_pose": arg("start_pose"),
                "encoding": text("encoding"),
            },
        ],
        output="screen",
    )
    navigation = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(
            PathJoinSubstitution([FindPackageShare("qvs_nav"), "launch", "navigate.launch.py"])
        ),
        launch_arguments={
            "memory": text("memory"),
            "kinematics": text("kinematics"),
            "method": text("method"),
            "params_file": arg("params_file"),
            "use_sim_time": "true",
        }.items(),
    )
    declared = [
        DeclareLaunchArgument(name, default_value=default, description=text)
        for name, (default, text) in ARGUMENTS.items()
    ]
    return LaunchDescription(declared + [simulator, navigation])
