"""Launch the lead alone: ros2 launch rsb_lead lead.launch.py scenario:=/abs/path/scenario.yaml key_file:=/abs/radio.key"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("rsb_lead"), "config", "lead.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("scenario", description="absolute path of a scenario YAML file"),
        DeclareLaunchArgument("barrels", default_value="0", description="first N barrels; 0 = all"),
        DeclareLaunchArgument("key_file", description="the work zone's radio key, mode 0600 (docs/security.md)"),
        Node(package="rsb_lead", executable="lead_node", name="lead_node", output="screen",
             parameters=[config, {"scenario": LaunchConfiguration("scenario"),
                                  "barrel_count": LaunchConfiguration("barrels"), "use_sim_time": True,
                                  "key_file": LaunchConfiguration("key_file")}]),
    ])
