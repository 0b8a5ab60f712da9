"""Launch one barrel controller: ros2 launch rsb_barrel barrel.launch.py barrel_id:=1 key_file:=/abs/radio.key"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("rsb_barrel"), "config", "barrel.yaml")
    barrel_id = LaunchConfiguration("barrel_id")
    return LaunchDescription([
        DeclareLaunchArgument("barrel_id", description="barrel id, 1..65535"),
        DeclareLaunchArgument("use_sim_time", default_value="true"),
        DeclareLaunchArgument("key_file", description="the work zone's radio key, mode 0600 (docs/security.md)"),
        Node(package="rsb_barrel", executable="barrel_node", output="screen",
             name=PythonExpression(["'barrel_' + str(", barrel_id, ")"]),
             parameters=[config, {"barrel_id": barrel_id, "use_sim_time": LaunchConfiguration("use_sim_time"),
                                 "key_file": LaunchConfiguration("key_file")}]),
    ])
