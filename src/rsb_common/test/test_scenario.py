"""Tests of rsb_common.scenario: the shipped scenarios, the round trip and every validation problem."""
from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml

from rsb_common.geometry import point_in_polygon, polygon_is_simple
from rsb_common.scenario import (
    BarrelSpec,
    LaneClosure,
    RobotParams,
    ScenarioError,
    TargetSpec,
    load_scenario,
    load_scenario_dict,
)

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
SHIPPED = ("default.yaml", "targets_small.yaml", "lane_closure_field_test.yaml")

BASE = {
    "name": "unit",
    "seed": 1,
    "world": {"work_area": [[0, 0], [10, 0], [10, 10], [0, 10]]},
    "laser": {"pose": [0, 5, 0]},
    "barrels": [
        {"id": 1, "pose": [1, 1, 0]},
        {"id": 2, "pose": [2, 1, 0]},
        {"id": 3, "pose": [3, 1, 0]},
    ],
    "goal": {
        "targets": [
            {"id": 1, "position": [5, 5]},
            {"id": 2, "position": [6, 5]},
            {"id": 3, "position": [7, 5]},
        ]
    },
}

LANE_CLOSURE = {"side": "right", "lane_width": 3.6, "speed_mph": 25, "start_x": 8.0, "edge_y": -2.1}


def base() -> dict:
    return copy.deepcopy(BASE)


def problems_of(data: dict) -> list[tuple[str, str]]:
    with pytest.raises(ScenarioError) as info:
        load_scenario_dict(data, source="unit.yaml")
    return info.value.problems


def assert_problem(data: dict, path: str, fragment: str) -> None:
    found = problems_of(data)
    assert any(p == path and fragment in m for p, m in found), found


# --------------------------------------------------------------------------- shipped files


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_loads(name):
    scenario = load_scenario(SCENARIOS / name)
    assert scenario.source == str(SCENARIOS / name)
    assert scenario.barrels
    assert (scenario.lane_closure is None) != (not scenario.targets)


def test_every_yaml_in_scenarios_loads():
    files = sorted(SCENARIOS.glob("*.yaml"))
    assert {f.name for f in files} >= set(SHIPPED)
    for path in files:
        load_scenario(path)


def test_default_scenario_contents():
    scenario = load_scenario(SCENARIOS / "default.yaml")
    assert (scenario.name, scenario.seed, scenario.duration) == ("default", 7, 20.0)
    assert scenario.barrel_ids() == [1, 2, 3, 4, 5]
    assert scenario.laser.pose == (8.0, -5.3, 1.5708)
    assert scenario.lane_closure == LaneClosure(
        side="right", lane_width=3.6, speed_mph=25.0, start_x=8.0, edge_y=-2.1, lanes=2, scale=0.1
    )
    assert scenario.targets == ()
    assert all(point_in_polygon(b.pose[0], b.pose[1], scenario.world.work_area) for b in scenario.barrels)


def test_targets_small_has_one_target_per_barrel():
    scenario = load_scenario(SCENARIOS / "targets_small.yaml")
    assert scenario.lane_closure is None
    assert sorted(t.id for t in scenario.targets) == scenario.barrel_ids() == [1, 2, 3]


# --------------------------------------------------------------------------- round trip and defaults


@pytest.mark.parametrize("name", SHIPPED)
def test_round_trip_through_yaml(name):
    scenario = load_scenario(SCENARIOS / name)
    text = yaml.safe_dump(scenario.to_dict())
    again = load_scenario_dict(yaml.safe_load(text), source="again")
    assert again == scenario
    assert again.source == "again"


def test_round_trip_of_minimal_dict_fills_defaults():
    scenario = load_scenario_dict(base())
    assert scenario.source == "<string>"
    assert scenario.robot == RobotParams(radius=0.25, max_speed=0.5, safety_distance=0.8)
    assert (scenario.laser.resolution_deg, scenario.laser.max_range) == (0.5, 32.0)
    assert scenario.duration is None
    assert scenario.world.features == ()
    assert scenario.targets[0] == TargetSpec(id=1, position=(5.0, 5.0))
    assert load_scenario_dict(scenario.to_dict()) == scenario


def test_features_parse_and_round_trip():
    data = base()
    data["world"]["features"] = [
        {"kind": "line", "points": [[0, 0], [1, 0], [2, 1]], "label": "curb"},
        {"kind": "circle", "center": [3, 3], "radius": 0.3},
        {"kind": "box", "center": [5, 5], "size": [4.5, 1.8], "yaw": 4.0, "label": "car"},
    ]
    scenario = load_scenario_dict(data)
    line, circle, box = scenario.world.features
    assert line.points == ((0.0, 0.0), (1.0, 0.0), (2.0, 1.0)) and line.label == "curb"
    assert (circle.center, circle.radius, circle.label) == ((3.0, 3.0), 0.3, "")
    assert box.size == (4.5, 1.8) and box.yaw == pytest.approx(4.0 - 2 * math.pi)
    assert load_scenario_dict(scenario.to_dict()) == scenario


def test_lane_closure_defaults():
    data = base()
    data["goal"] = {"lane_closure": dict(LANE_CLOSURE)}
    closure = load_scenario_dict(data).lane_closure
    assert closure == LaneClosure("right", 3.6, 25.0, 8.0, -2.1, lanes=2, scale=None)
    assert "scale" not in closure.to_dict()


def test_lane_closure_layout_is_parsed_and_checked():
    """goal.lane_closure.layout: the full closure's parts (full-size metres); bad values are named by their path."""
    from rsb_common.scenario import ClosureLayout, ScenarioError
    data = base()
    data["goal"] = {"lane_closure": dict(LANE_CLOSURE, layout={"shoulder_width": 2.4, "buffer": 50,
                                                               "tangent": 200, "downstream_taper": 30})}
    closure = load_scenario_dict(data).lane_closure
    assert closure.layout == ClosureLayout(shoulder_width=2.4, buffer=50.0, tangent=200.0, downstream_taper=30.0)
    assert load_scenario_dict(load_scenario_dict(data).to_dict()).lane_closure == closure      # round trip
    data["goal"]["lane_closure"]["layout"] = {"tangent": -5, "median": 3}
    with pytest.raises(ScenarioError) as err:
        load_scenario_dict(data)
    assert "goal.lane_closure.layout.tangent" in str(err.value) and "median" in str(err.value)


@pytest.mark.parametrize(
    "yaw, expected",
    [(3 * math.pi / 2, -math.pi / 2), (-math.pi, math.pi), (math.pi, math.pi), (7.0, 7.0 - 2 * math.pi)],
)
def test_yaw_is_normalised(yaw, expected):
    data = base()
    data["barrels"][0]["pose"] = [1, 1, yaw]
    assert load_scenario_dict(data).barrels[0].pose[2] == pytest.approx(expected)


def test_barrel_ids_sorted():
    data = base()
    data["barrels"] = [{"id": 9, "pose": [1, 1, 0]}, {"id": 4, "pose": [2, 1, 0]}]
    data["goal"] = {"lane_closure": dict(LANE_CLOSURE)}
    scenario = load_scenario_dict(data)
    assert scenario.barrel_ids() == [4, 9]
    assert [b.id for b in scenario.barrels] == [9, 4]  # file order is kept


# --------------------------------------------------------------------------- one problem each


def _set(path: str, value):
    """A mutation of base() that sets a dotted path (indices as [i]) to value."""

    def mutate(data):
        keys = path.replace("[", ".").replace("]", "").split(".")
        node = data
        for key in keys[:-1]:
            node = node[int(key)] if key.isdigit() else node[key]
        last = keys[-1]
        node[int(last) if last.isdigit() else last] = value

    return mutate


def _delete(path: str):
    def mutate(data):
        *parents, last = path.split(".")
        node = data
        for key in parents:
            node = node[key]
        del node[last]

    return mutate


def _with_goal(goal):
    return _set("goal", goal)


CASES = {
    # unknown keys
    "unknown top-level key": (_set("colour", "red"), "colour", "unknown key (allowed: name, seed"),
    "unknown laser key": (_set("laser.fov", 180), "laser.fov", "unknown key"),
    "unknown robot key": (_set("robot", {"speed": 1.0}), "robot.speed", "unknown key"),
    "unknown barrel key": (_set("barrels[1].colour", "orange"), "barrels[1].colour", "unknown key (allowed: id, pose)"),
    "unknown target key": (_set("goal.targets[0].yaw", 0), "goal.targets[0].yaw", "unknown key"),
    "unknown world key": (_set("world.lanes", 2), "world.lanes", "unknown key"),
    "unknown key for feature kind": (
        _set("world.features", [{"kind": "circle", "center": [1, 1], "radius": 1, "size": [1, 1]}]),
        "world.features[0].size",
        "unknown key",
    ),
    "unknown lane_closure key": (
        _with_goal({"lane_closure": {**LANE_CLOSURE, "taper": 5}}),
        "goal.lane_closure.taper",
        "unknown key",
    ),
    # missing keys and types
    "missing name": (_delete("name"), "name", "required key is missing"),
    "missing laser pose": (_set("laser", {}), "laser.pose", "required key is missing"),
    "empty name": (_set("name", " "), "name", "must not be empty"),
    "name not a string": (_set("name", 5), "name", "expected a string, got 5"),
    "bool seed": (_set("seed", True), "seed", "expected an integer, got True"),
    "float seed": (_set("seed", 7.5), "seed", "expected an integer, got 7.5"),
    "negative seed": (_set("seed", -1), "seed", "must be >= 0, got -1"),
    "world not a mapping": (_set("world", [1, 2]), "world", "expected a mapping, got [1, 2]"),
    "negative duration": (_set("duration", -1), "duration", "must be > 0, got -1"),
    # numbers in poses
    "NaN barrel pose": (_set("barrels[2].pose", [float("nan"), 1, 0]), "barrels[2].pose", "x: must be finite, got nan"),
    "inf laser pose": (_set("laser.pose", [0, float("inf"), 0]), "laser.pose", "y: must be finite, got inf"),
    "string in laser pose": (_set("laser.pose", [0, 0, "abc"]), "laser.pose", "yaw: expected a number, got 'abc'"),
    "bool in pose": (_set("barrels[0].pose", [True, 1, 0]), "barrels[0].pose", "x: expected a number, got True"),
    "short pose": (_set("barrels[0].pose", [1, 1]), "barrels[0].pose", "expected [x, y, yaw], got [1, 1]"),
    # robot and laser ranges
    "negative max_speed": (_set("robot", {"max_speed": -1}), "robot.max_speed", "must be > 0, got -1"),
    "too fast": (_set("robot", {"max_speed": 3.0}), "robot.max_speed", "must be <= 2.3, got 3.0"),
    "zero radius": (_set("robot", {"radius": 0}), "robot.radius", "must be > 0, got 0"),
    "safety_distance equals diameter": (
        _set("robot", {"safety_distance": 0.5}),
        "robot.safety_distance",
        "must be > 2 * robot.radius = 0.5 m, got 0.5",
    ),
    "safety_distance below diameter of bigger robot": (
        _set("robot", {"radius": 0.5, "safety_distance": 0.8}),
        "robot.safety_distance",
        "must be > 2 * robot.radius = 1 m",
    ),
    "bad resolution": (
        _set("laser.resolution_deg", 0.3),
        "laser.resolution_deg",
        "must be one of 1.0, 0.5, 0.25, got 0.3",
    ),
    "range too long": (_set("laser.max_range", 100), "laser.max_range", "must be <= 80, got 100"),
    # work area and features
    "self-intersecting work area": (
        _set("world.work_area", [[0, 0], [10, 10], [10, 0], [0, 10]]),
        "world.work_area",
        "is self-intersecting: edge 0-1 meets edge 2-3",
    ),
    "two-vertex work area": (
        _set("world.work_area", [[0, 0], [1, 1]]),
        "world.work_area",
        "expected at least 3 points, got 2",
    ),
    "collinear work area": (_set("world.work_area", [[0, 0], [1, 0], [2, 0]]), "world.work_area", "has zero area"),
    "work area vertex not a pair": (
        _set("world.work_area", [[0, 0], [10, 0], [10, "x"]]),
        "world.work_area[2]",
        "y: expected a number, got 'x'",
    ),
    "bad feature kind": (
        _set("world.features", [{"kind": "polygon"}]),
        "world.features[0].kind",
        "must be one of 'line', 'circle', 'box', got 'polygon'",
    ),
    "feature without kind": (
        _set("world.features", [{"center": [1, 1]}]),
        "world.features[0].kind",
        "required key is missing",
    ),
    "one-point line": (
        _set("world.features", [{"kind": "line", "points": [[0, 0]]}]),
        "world.features[0].points",
        "expected at least 2 points, got 1",
    ),
    "zero circle radius": (
        _set("world.features", [{"kind": "circle", "center": [1, 1], "radius": 0}]),
        "world.features[0].radius",
        "must be > 0, got 0",
    ),
    "negative box width": (
        _set("world.features", [{"kind": "box", "center": [1, 1], "size": [4, -1]}]),
        "world.features[0].size",
        "width: must be > 0, got -1",
    ),
    # barrels
    "no barrels": (_set("barrels", []), "barrels", "must not be empty"),
    "barrels not a list": (_set("barrels", {"id": 1}), "barrels", "expected a list"),
    "duplicate barrel id": (_set("barrels[2].id", 1), "barrels[2].id", "duplicate id 1 (also barrels[0])"),
    "barrel id zero": (_set("barrels[0].id", 0), "barrels[0].id", "must be >= 1, got 0"),
    "barrel id too large": (_set("barrels[0].id", 70000), "barrels[0].id", "must be <= 65535, got 70000"),
    "barrel outside work area": (
        _set("barrels[1].pose", [11, 1, 0]),
        "barrels[1].pose",
        "centre (11, 1) is outside world.work_area",
    ),
    "overlapping barrels": (
        _set("barrels[1].pose", [1.31, 1, 0]),
        "barrels[1]",
        "overlaps barrel 1 (centre distance 0.31 m < 0.50 m)",
    ),
    # goal
    "both goal kinds": (
        _set("goal.lane_closure", dict(LANE_CLOSURE)),
        "goal",
        "expected exactly one of 'targets' or 'lane_closure', got both",
    ),
    "neither goal kind": (_with_goal({}), "goal", "got neither"),
    "target for unknown barrel": (
        _set("goal.targets[0].id", 9),
        "goal.targets[0].id",
        "no barrel with id 9 (barrel ids: 1, 2, 3)",
    ),
    "missing target": (_set("goal.targets", BASE["goal"]["targets"][:2]), "goal.targets", "no target for barrel 3"),
    "barrel targeted twice": (
        _set("goal.targets[2].id", 1),
        "goal.targets[2].id",
        "barrel 1 already has a target (goal.targets[0])",
    ),
    "target outside work area": (
        _set("goal.targets[1].position", [6, 12]),
        "goal.targets[1].position",
        "target (6, 12) is outside world.work_area",
    ),
    "targets too close": (
        _set("goal.targets[1].position", [5.5, 5]),
        "goal.targets[1].position",
        "0.50 m from the target of barrel 1, closer than robot.safety_distance 0.80 m",
    ),
    "bad lane side": (
        _with_goal({"lane_closure": {**LANE_CLOSURE, "side": "middle"}}),
        "goal.lane_closure.side",
        "must be one of 'left', 'right', got 'middle'",
    ),
    "zero lanes": (
        _with_goal({"lane_closure": {**LANE_CLOSURE, "lanes": 0}}),
        "goal.lane_closure.lanes",
        "must be >= 1, got 0",
    ),
    "scale above one": (
        _with_goal({"lane_closure": {**LANE_CLOSURE, "scale": 1.5}}),
        "goal.lane_closure.scale",
        "must be <= 1, got 1.5",
    ),
    "negative lane width": (
        _with_goal({"lane_closure": {**LANE_CLOSURE, "lane_width": -3.6}}),
        "goal.lane_closure.lane_width",
        "must be > 0, got -3.6",
    ),
    "missing start_x": (
        _with_goal({"lane_closure": {k: v for k, v in LANE_CLOSURE.items() if k != "start_x"}}),
        "goal.lane_closure.start_x",
        "required key is missing",
    ),
}


@pytest.mark.parametrize("mutate, path, fragment", CASES.values(), ids=CASES.keys())
def test_problem_reported_with_key_path(mutate, path, fragment):
    data = base()
    mutate(data)
    assert_problem(data, path, fragment)


def test_missing_key_is_reported_once():
    data = base()
    del data["laser"]["pose"]
    assert problems_of(data) == [("laser.pose", "required key is missing")]


def test_string_of_a_single_problem():
    data = base()
    data["seed"] = True
    with pytest.raises(ScenarioError) as info:
        load_scenario_dict(data, source="unit.yaml")
    assert str(info.value) == "unit.yaml: seed: expected an integer, got True"
    assert isinstance(info.value, ValueError)


def test_several_problems_are_all_reported():
    data = base()
    data["seed"] = True
    data["colour"] = "red"
    data["robot"] = {"max_speed": -1}
    data["barrels"][1]["pose"] = [1.2, 1, 0]
    data["barrels"][2]["id"] = 1
    data["goal"]["targets"][1]["position"] = [50, 5]
    data["world"]["features"] = [{"kind": "circle", "center": [1, 1]}]
    problems = problems_of(data)
    assert sorted(path for path, _ in problems) == sorted(
        [
            "colour",
            "seed",
            "world.features[0].radius",
            "robot.max_speed",
            "barrels[2].id",
            "barrels[1]",
            "goal.targets[1].position",
            "goal.targets[2].id",
        ]
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario_dict(data, source="unit.yaml")
    text = str(info.value)
    assert text.startswith("unit.yaml: ") and "\n" not in text
    assert text.count("; ") == len(problems) - 1


def test_cross_checks_skipped_when_inputs_invalid():
    data = base()
    data["world"]["work_area"] = [[0, 0], [10, 10], [10, 0], [0, 10]]  # not simple: no inside checks
    data["barrels"][0]["id"] = "one"  # unknown barrel ids: no target/barrel id checks
    data["goal"]["targets"][0]["position"] = [99, 99]
    paths = [path for path, _ in problems_of(data)]
    assert paths == ["world.work_area", "barrels[0].id"]


# --------------------------------------------------------------------------- files


def test_missing_file_is_one_line(tmp_path):
    path = tmp_path / "nope.yaml"
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: file not found"
    assert info.value.problems == [("", "file not found")]


def test_malformed_yaml_names_the_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\nseed: 1\nworld: [1, 2\nlaser: {}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    text = str(info.value)
    assert text.startswith(f"{path}: invalid YAML at line ")
    assert "\n" not in text
    line = int(text.split("at line ")[1].split(",")[0])
    assert line in (3, 4)


@pytest.mark.parametrize("text, fragment", [("- 1\n- 2\n", "got [1, 2]"), ("", "got an empty document")])
def test_top_level_must_be_a_mapping(tmp_path, text, fragment):
    path = tmp_path / "list.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: top level must be a mapping, {fragment}"


def test_file_problems_name_the_file(tmp_path):
    path = tmp_path / "s.yaml"
    data = base()
    data["robot"] = {"max_speed": -1}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: robot.max_speed: must be > 0, got -1"


# --------------------------------------------------------------------------- with_barrel_count


def test_with_barrel_count_keeps_lowest_ids():
    scenario = load_scenario(SCENARIOS / "default.yaml")
    three = scenario.with_barrel_count(3)
    assert three.barrel_ids() == [1, 2, 3]
    assert three.barrels[0] == scenario.barrels[0]
    assert three.lane_closure == scenario.lane_closure
    assert len(scenario.barrels) == 5  # the original is untouched
    assert load_scenario_dict(three.to_dict()) == three


def test_with_barrel_count_drops_targets_of_removed_barrels():
    data = base()
    data["barrels"] = [data["barrels"][2], data["barrels"][0], data["barrels"][1]]  # ids 3, 1, 2
    scenario = load_scenario_dict(data)
    two = scenario.with_barrel_count(2)
    assert [b.id for b in two.barrels] == [1, 2]
    assert two.barrels == (BarrelSpec(1, (1.0, 1.0, 0.0)), BarrelSpec(2, (2.0, 1.0, 0.0)))
    assert [t.id for t in two.targets] == [1, 2]
    assert load_scenario_dict(two.to_dict()) == two


def test_with_barrel_count_all_is_unchanged():
    scenario = load_scenario(SCENARIOS / "targets_small.yaml")
    assert scenario.with_barrel_count(3) == scenario


@pytest.mark.parametrize(
    "n, fragment", [(6, "requested 6 barrels but only 5 exist"), (0, "must be >= 1, got 0"), (-2, "got -2")]
)
def test_with_barrel_count_out_of_range(n, fragment):
    scenario = load_scenario(SCENARIOS / "default.yaml")
    with pytest.raises(ScenarioError) as info:
        scenario.with_barrel_count(n)
    [(path, message)] = info.value.problems
    assert path == "barrels" and fragment in message


# --------------------------------------------------------------------------- geometry

SQUARE = [(0, 0), (4, 0), (4, 4), (0, 4)]
CONCAVE = [(0, 0), (4, 0), (4, 4), (2, 1), (0, 4)]  # notch from the top down to (2, 1)


@pytest.mark.parametrize(
    "x, y, polygon, inside",
    [
        (2, 2, SQUARE, True),
        (5, 2, SQUARE, False),
        (-0.001, 2, SQUARE, False),
        (4, 2, SQUARE, True),  # on an edge
        (0, 0, SQUARE, True),  # on a vertex
        (2, 3, CONCAVE, False),  # in the notch
        (1, 1, CONCAVE, True),
        (3, 2.5, CONCAVE, True),  # on the notch's edge (2, 1)-(4, 4)
        (3, 2.6, CONCAVE, False),  # just above that edge, in the notch
    ],
)
def test_point_in_polygon(x, y, polygon, inside):
    assert point_in_polygon(x, y, polygon) is inside


@pytest.mark.parametrize(
    "polygon, simple",
    [
        (SQUARE, True),
        (CONCAVE, True),
        ([(0, 0), (1, 0), (0, 1)], True),
        ([(0, 0), (2, 2), (2, 0), (0, 2)], False),  # bow tie
        ([(0, 0), (1, 1)], False),  # too few vertices
        ([(0, 0), (1, 0), (2, 0)], False),  # zero area
        ([(0, 0), (4, 0), (4, 0), (0, 4)], False),  # repeated vertex
        ([(0, 0), (4, 0), (2, 0), (2, 3)], False),  # edge folds back onto the previous one
        ([(0, 0), (4, 0), (4, 4), (2, 0), (0, 4)], False),  # vertex touching an edge
    ],
)
def test_polygon_is_simple(polygon, simple):
    assert polygon_is_simple(polygon) is simple


# --------------------------------------------------------------------------- goal.lane_closure.edge_y


@pytest.mark.parametrize(
    "name, edge_y, far_y", [("default.yaml", -2.1, 1.5), ("lane_closure_field_test.yaml", -3.0, 0.0)]
)
def test_shipped_lane_closures_have_edge_y(name, edge_y, far_y):
    scenario = load_scenario(SCENARIOS / name)
    closure = scenario.lane_closure
    assert closure.side == "right" and closure.edge_y == edge_y
    assert closure.edge_y + closure.lane_width == pytest.approx(far_y)  # the right lane's far (left) line
    ys = [y for _, y in scenario.world.work_area]
    # the work area holds the lane and the barrels standing on its far line (one radius beyond it)
    assert min(ys) < closure.edge_y < max(ys) and max(ys) == pytest.approx(far_y + scenario.robot.radius + 0.05)


def test_targets_small_has_no_lane_closure_and_no_edge_y():
    assert load_scenario(SCENARIOS / "targets_small.yaml").lane_closure is None


@pytest.mark.parametrize("edge_y", [-2.1, 0, 4, -1e3])
def test_edge_y_accepted_and_round_trips(edge_y):
    data = base()
    data["goal"] = {"lane_closure": {**LANE_CLOSURE, "edge_y": edge_y, "side": "left"}}
    scenario = load_scenario_dict(data)
    assert scenario.lane_closure.edge_y == float(edge_y)
    assert isinstance(scenario.lane_closure.edge_y, float)
    assert scenario.lane_closure.to_dict()["edge_y"] == edge_y
    assert load_scenario_dict(yaml.safe_load(yaml.safe_dump(scenario.to_dict()))) == scenario


@pytest.mark.parametrize(
    "edge_y, message",
    [
        (float("nan"), "must be finite, got nan"),
        (float("inf"), "must be finite, got inf"),
        (float("-inf"), "must be finite, got -inf"),
        ("-2.1", "expected a number, got '-2.1'"),
        (True, "expected a number, got True"),
        ([-2.1], "expected a number, got [-2.1]"),
    ],
)
def test_edge_y_rejected(edge_y, message):
    data = base()
    data["goal"] = {"lane_closure": {**LANE_CLOSURE, "edge_y": edge_y}}
    assert problems_of(data) == [("goal.lane_closure.edge_y", message)]


@pytest.mark.parametrize("absent", ["missing", "null"])
def test_edge_y_required(absent):
    data = base()
    closure = {k: v for k, v in LANE_CLOSURE.items() if k != "edge_y"}
    if absent == "null":
        closure["edge_y"] = None
    data["goal"] = {"lane_closure": closure}
    expected = "required key is missing" if absent == "missing" else "expected a number, got None"
    assert problems_of(data) == [("goal.lane_closure.edge_y", expected)]


def test_edge_y_required_in_a_shipped_file(tmp_path):
    text = (SCENARIOS / "default.yaml").read_text()
    lines = [line for line in text.splitlines() if not line.strip().startswith("edge_y:")]
    assert len(lines) == len(text.splitlines()) - 1
    path = tmp_path / "no_edge.yaml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: goal.lane_closure.edge_y: required key is missing"


def test_polygon_is_convex():
    from rsb_common.geometry import polygon_is_convex
    assert polygon_is_convex([(0, 0), (4, 0), (4, 3), (0, 3)])
    assert polygon_is_convex([(0, 0), (2, 0), (4, 0), (4, 3), (0, 3)])        # collinear vertices allowed
    assert not polygon_is_convex([(0, 0), (10, 0), (10, 3), (3, 3), (3, 10), (0, 10)])
    assert not polygon_is_convex([(0, 0), (4, 4), (4, 0), (0, 4)])            # not simple


# --------------------------------------------------------------------------- the moving lead and the moving zone


def with_lead(**lead) -> dict:
    data = base()
    del data["laser"]["pose"]
    data["lead"] = {"start_x": 2.0, "shoulder_y": 0.5, **lead}
    return data


def test_lead_block_defaults_and_the_laser_on_its_mount():
    """A `lead` block makes the laser ride on the lead: laser.pose is the mount's map pose at the start."""
    from rsb_common.scenario import LeadSpec, PoseNoiseSpec
    sc = load_scenario_dict(with_lead())
    assert sc.lead == LeadSpec(start_x=2.0, shoulder_y=0.5)
    assert sc.lead.pose_noise == PoseNoiseSpec() and sc.lead.laser_mount == pytest.approx((0, 0, math.pi / 2))
    assert sc.laser.pose == pytest.approx((2.0, 0.5, math.pi / 2))
    turned = load_scenario_dict(with_lead(heading=math.pi, laser_mount=[1.0, 0.2, -math.pi / 2]))
    # facing -x, a mount 1 m ahead and 0.2 m left sits at x - 1, y - 0.2, and looks towards +y (pi - pi/2)
    assert turned.laser.pose == pytest.approx((1.0, 0.3, math.pi / 2))
    assert turned.lead.laser_pose_at(7.0) == pytest.approx((6.0, 0.3, math.pi / 2))


def test_lead_and_moving_zone_round_trip():
    data = with_lead(max_speed=1.5, pose_noise={"gnss_sigma": 0.02, "heading_walk": 0.0})
    data["goal"] = {"lane_closure": dict(LANE_CLOSURE), "moving_zone": {"speed": 1 / 60, "length": 30}}
    sc = load_scenario_dict(data)
    assert sc.lead.max_speed == 1.5 and sc.lead.pose_noise.gnss_sigma == 0.02 and sc.lead.pose_noise.heading_walk == 0
    assert sc.moving_zone is not None and sc.moving_zone.speed == pytest.approx(1 / 60)
    doc = sc.to_dict()
    assert "pose" not in doc["laser"]
    again = load_scenario_dict(yaml.safe_load(yaml.safe_dump(doc)))
    assert again == sc
    assert load_scenario_dict(base()).lead is None and load_scenario_dict(base()).moving_zone is None


@pytest.mark.parametrize("mutate, path, fragment", [
    (lambda d: d["laser"].update(pose=[0, 5, 0]), "laser.pose", "rides on the lead"),
    (lambda d: d["lead"].pop("shoulder_y"), "lead.shoulder_y", "required"),
    (lambda d: d["lead"].update(heading=0.3), "lead.heading", "0 (towards +x) or pi"),
    (lambda d: d["lead"].update(max_speed=0), "lead.max_speed", "> 0"),
    (lambda d: d["lead"].update(max_speed=40), "lead.max_speed", "<= 10"),
    (lambda d: d["lead"].update(usable_range=120), "lead.usable_range", "<= 80"),
    (lambda d: d["lead"].update(laser_mount=[0, 0]), "lead.laser_mount", "expected [x, y, yaw]"),
    (lambda d: d["lead"].update(pose_noise={"gnss_sigma": -1}), "lead.pose_noise.gnss_sigma", ">= 0"),
    (lambda d: d["lead"].update(pose_noise={"gps": 1}), "lead.pose_noise.gps", "unknown key"),
    (lambda d: d["lead"].update(wheels=4), "lead.wheels", "unknown key"),
])
def test_lead_problems_are_named_by_their_path(mutate, path, fragment):
    data = with_lead()
    mutate(data)
    assert_problem(data, path, fragment)


def test_without_a_lead_the_laser_pose_is_required():
    data = base()
    del data["laser"]["pose"]
    assert_problem(data, "laser.pose", "required")


@pytest.mark.parametrize("zone, path, fragment", [
    ({"speed": 0, "length": 30}, "goal.moving_zone.speed", "> 0"),
    ({"speed": 3.0, "length": 30}, "goal.moving_zone.speed", "<= 0.5"),
    ({"speed": 0.1}, "goal.moving_zone.length", "required"),
    ({"speed": 0.1, "length": 30, "lanes": 2}, "goal.moving_zone.lanes", "unknown key"),
])
def test_moving_zone_problems(zone, path, fragment):
    data = base()
    data["goal"] = {"lane_closure": dict(LANE_CLOSURE), "moving_zone": zone}
    assert_problem(data, path, fragment)


def test_a_moving_zone_needs_a_lane_closure():
    data = base()
    data["goal"]["moving_zone"] = {"speed": 0.1, "length": 30}
    assert_problem(data, "goal.moving_zone", "advances a lane closure")
