"""Scenario file: the model, YAML I/O and validation of the contract shared by sim, lead and analysis."""
from ..geometry import polygon_is_simple
from .model import (
    LANE_SIDES,
    LASER_RESOLUTIONS_DEG,
    MAX_BARREL_ID,
    MAX_LASER_RANGE,
    MAX_ROBOT_SPEED,
    BarrelSpec,
    ClosureLayout,
    LaneClosure,
    LaserSpec,
    RobotParams,
    Scenario,
    ScenarioError,
    TargetSpec,
    World,
    WorldFeature,
)
from .yaml_io import load_scenario, load_scenario_dict

__all__ = [
    "BarrelSpec",
    "ClosureLayout",
    "LaneClosure",
    "LaserSpec",
    "RobotParams",
    "Scenario",
    "ScenarioError",
    "TargetSpec",
    "World",
    "WorldFeature",
    "load_scenario",
    "load_scenario_dict",
    "polygon_is_simple",
    "LANE_SIDES",
    "MAX_BARREL_ID",
    "MAX_ROBOT_SPEED",
    "MAX_LASER_RANGE",
    "LASER_RESOLUTIONS_DEG",
]
