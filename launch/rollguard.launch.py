"""ROS 2 launch file for rollguard beside your ROS nodes.

rollguard is a plain executable (no ament package, no rclcpp), so it is
started with ExecuteProcess, and ROS's own `--ros-args` remapping does not
reach it: the namespace, name and sim time go in as rollguard's own
arguments, and topic names come from the config file (relative names
resolve in the namespace). Usage on a Clearpath Husky (Jazzy):

    ros2 launch ./launch/rollguard.launch.py \
        namespace:=/a200_0000 config:=config/husky-a200-jazzy.toml

and on Humble `config:=config/husky-a200-humble.toml`. The node honours
ROS_DOMAIN_ID from the environment the launch runs in.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration


def generate_launch_description():
    common = [
        LaunchConfiguration("rollguard"), "node",
        "--platform", LaunchConfiguration("platform"),
        "--config", LaunchConfiguration("config"),
        "--namespace", LaunchConfiguration("namespace"),
        "--name", LaunchConfiguration("name"),
    ]
    return LaunchDescription([
        DeclareLaunchArgument("rollguard", default_value="rollguard",
                              description="path of the rollguard binary"),
        DeclareLaunchArgument("platform", default_value="husky-a200-ros2",
                              description="built-in platform name or platform file"),
        DeclareLaunchArgument("config", default_value="config/husky-a200-jazzy.toml",
                              description="monitor and node settings (TOML)"),
        DeclareLaunchArgument("namespace", default_value="/a200_0000",
                              description="the robot's namespace (robot.yaml serial, '-' as '_')"),
        DeclareLaunchArgument("name", default_value="rollguard",
                              description="node name"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="take ROS time from /clock (a simulator)"),
        # SIGINT stops the node cleanly; it exits 2 on a bad config before
        # publishing anything.
        ExecuteProcess(cmd=common, output="screen", sigterm_timeout="5",
                       condition=UnlessCondition(LaunchConfiguration("use_sim_time"))),
        ExecuteProcess(cmd=common + ["--use-sim-time"], output="screen", sigterm_timeout="5",
                       condition=IfCondition(LaunchConfiguration("use_sim_time"))),
    ])
