"""Launch the whole team on a stock ROS 2 Jazzy install: sim_node, lead_node and one barrel_node per barrel.

    ros2 launch rsb_experiments team.launch.py scenario:=/abs/path/scenarios/default.yaml key_file:=/abs/radio.key [barrels:=N]

Set FASTRTPS_DEFAULT_PROFILES_FILE to config/dds/fastdds_loopback.xml of the repository (or a
deployment profile) in the shell first; see docs/colcon.md.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    from rsb_common.scenario import load_scenario

    scenario = LaunchConfiguration("scenario").perform(context)
    n = int(LaunchConfiguration("barrels").perform(context))
    sc = load_scenario(scenario)
    if n > 0:
        sc = sc.with_barrel_count(n)
    cfg = {p: os.path.join(get_package_share_directory(p), "config") for p in ("rsb_sim", "rsb_lead", "rsb_barrel")}
    common = {"scenario": scenario, "barrel_count": len(sc.barrels)}
    key = {"key_file": LaunchConfiguration("key_file").perform(context)}
    nodes = [
        Node(package="rsb_sim", executable="sim_node", name="sim_node", output="screen",
             parameters=[os.path.join(cfg["rsb_sim"], "sim.yaml"), common, {"radio_relay": True}]),
        Node(package="rsb_lead", executable="lead_node", name="lead_node", output="screen",
             parameters=[os.path.join(cfg["rsb_lead"], "lead.yaml"), common,
                         {"use_sim_time": True, "command_topic_prefix": "/radio"}, key]),
    ]
    for i in sc.barrel_ids():
        nodes.append(Node(package="rsb_barrel", executable="barrel_node", name=f"barrel_{i}", output="screen",
                          parameters=[os.path.join(cfg["rsb_barrel"], "barrel.yaml"),
                                      {"barrel_id": i, "use_sim_time": True}, key]))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", description="absolute path of a scenario YAML file"),
        DeclareLaunchArgument("barrels", default_value="0", description="first N barrels; 0 = all"),
        DeclareLaunchArgument("key_file", description="the work zone's radio key, mode 0600 (docs/security.md)"),
        OpaqueFunction(function=_nodes),
    ])
