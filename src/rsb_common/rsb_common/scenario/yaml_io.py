"""Scenario files: read YAML into a validated Scenario (load_scenario, load_scenario_dict)."""
from __future__ import annotations

import os
from typing import Any

import yaml

from .formatting import _show
from .model import BarrelSpec, Scenario, ScenarioError
from .validation import (
    _Checker,
    _field,
    _parse_barrels,
    _parse_goal,
    _parse_laser,
    _parse_lead,
    _parse_robot,
    _parse_world,
)


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    source = os.fspath(path)
    try:
        with open(source, encoding="utf-8") as stream:
            text = stream.read()
    except FileNotFoundError:
        raise ScenarioError(source, [("", "file not found")]) from None
    except OSError as exc:
        raise ScenarioError(source, [("", f"cannot read file: {exc.strerror}")]) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(source, [("", f"cannot read file: not UTF-8 text ({exc.reason})")]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(source, [("", _yaml_message(exc))]) from None
    return load_scenario_dict(data, source)


def load_scenario_dict(data: dict[str, Any], source: str = "<string>") -> Scenario:
    if not isinstance(data, dict):
        got = "an empty document" if data is None else _show(data)
        raise ScenarioError(source, [("", f"top level must be a mapping, got {got}")])
    c = _Checker()
    c.mapping(data, "", required=("name", "seed", "world", "laser", "barrels", "goal"), optional=("duration", "robot", "lead"))
    name = c.string(_field(data, "name"), "name", allow_empty=False)
    seed = c.integer(_field(data, "seed"), "seed", ge=0)
    duration = _field(data, "duration", None)
    if duration is not None:
        duration = c.number(duration, "duration", gt=0)
    world = _parse_world(c, _field(data, "world"))
    lead = _parse_lead(c, data["lead"]) if "lead" in data else None
    laser = _parse_laser(c, _field(data, "laser"), lead, "lead" in data)
    robot = _parse_robot(c, _field(data, "robot", {}))
    area = world.work_area if world else None
    barrels = _parse_barrels(c, _field(data, "barrels"), area, robot.radius if robot else None)
    barrel_ids = [barrel_id for barrel_id, _ in barrels] if barrels is not None else None
    targets, lane_closure, moving_zone = _parse_goal(
        c,
        _field(data, "goal"),
        barrel_ids if barrel_ids is not None and None not in barrel_ids else None,
        area,
        robot.safety_distance if robot else None,
        robot.max_speed if robot else None,
    )
    if c.problems:
        raise ScenarioError(source, c.problems)
    return Scenario(
        name=name,
        seed=seed,
        world=world,
        laser=laser,
        robot=robot,
        barrels=tuple(BarrelSpec(barrel_id, pose) for barrel_id, pose in barrels),
        targets=targets,
        lane_closure=lane_closure,
        duration=duration,
        lead=lead,
        moving_zone=moving_zone,
        source=source,
    )


def _yaml_message(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    if mark is None:
        return f"invalid YAML: {problem}"
    return f"invalid YAML at line {mark.line + 1}, column {mark.column + 1}: {problem}"
