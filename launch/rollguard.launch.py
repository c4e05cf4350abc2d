"""ROS 2 launch file for rollguard beside your ROS nodes.

rollguard is a plain executable (no ament package), so it is started with
ExecuteProcess. Usage:

    ros2 launch ./launch/rollguard.launch.py \
        platform:=husky config:=config/husky-node.toml

The node honours ROS_DOMAIN_ID from the environment the launch runs in.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("rollguard", default_value="rollguard",
                              description="path of the rollguard binary"),
        DeclareLaunchArgument("platform", default_value="husky",
                              description="built-in platform name or platform file"),
        DeclareLaunchArgument("config", default_value="config/husky-node.toml",
                              description="monitor and node settings (TOML)"),
        ExecuteProcess(
            cmd=[LaunchConfiguration("rollguard"), "node",
                 "--platform", LaunchConfiguration("platform"),
                 "--config", LaunchConfiguration("config")],
            output="screen",
            # SIGINT stops the node cleanly; it exits 2 on a bad config
            # before publishing anything.
            sigterm_timeout="5",
        ),
    ])
