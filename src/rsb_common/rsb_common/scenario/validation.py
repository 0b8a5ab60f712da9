"""Validation of a scenario document: every section parsed and checked, every problem collected with its key path."""
from __future__ import annotations

import functools
import math
import numbers
import operator
from typing import Any, Callable, Iterator, Sequence

from ..geometry import point_in_polygon, polygon_defect, wrap_angle
from .formatting import _barrel_name, _ids, _is_int, _key_path, _show
from .model import (
    _MISSING,
    LANE_SIDES,
    LASER_RESOLUTIONS_DEG,
    MAX_BARREL_ID,
    MAX_LASER_RANGE,
    MAX_LEAD_SPEED,
    MAX_ROBOT_SPEED,
    ClosureLayout,
    LaneClosure,
    LaserSpec,
    LeadSpec,
    MovingZone,
    Point,
    Pose,
    PoseNoiseSpec,
    RobotParams,
    TargetSpec,
    World,
    WorldFeature,
)

# Each parser reports problems to the checker and returns what it could parse (fields that failed
# are None); the final Scenario is only built when no problem was reported at all.


def _parse_world(c: _Checker, value: Any) -> World | None:
    m = c.mapping(value, "world", required=("work_area",), optional=("features",))
    if m is None:
        return None
    area = c.points(_field(m, "work_area"), "world.work_area", min_len=3)
    if area is not None and (defect := polygon_defect(area)):
        c.report("world.work_area", defect)
        area = None
    features = c.sequence(_field(m, "features", ()), "world.features") or ()
    return World(
        work_area=area,
        features=tuple(_parse_feature(c, item, f"world.features[{i}]") for i, item in enumerate(features)),
    )


# kind -> field -> (parser(checker, value, path), default or _MISSING when required)
_FEATURE_FIELDS: dict[str, dict[str, tuple[Callable[..., Any], Any]]] = {
    "line": {"points": (lambda c, v, p: c.points(v, p, min_len=2), _MISSING)},
    "circle": {
        "center": (lambda c, v, p: c.vector(v, p, ("x", "y")), _MISSING),
        "radius": (lambda c, v, p: c.number(v, p, gt=0), _MISSING),
    },
    "box": {
        "center": (lambda c, v, p: c.vector(v, p, ("x", "y")), _MISSING),
        "size": (lambda c, v, p: c.vector(v, p, ("length", "width"), gt=0), _MISSING),
        "yaw": (lambda c, v, p: c.angle(v, p), 0.0),
    },
}
_ANY_FEATURE_KEY = tuple(dict.fromkeys(key for fields in _FEATURE_FIELDS.values() for key in fields)) + ("label",)


def _parse_feature(c: _Checker, value: Any, path: str) -> WorldFeature | None:
    kind = value.get("kind") if isinstance(value, dict) else None
    schema = _FEATURE_FIELDS.get(kind) if isinstance(kind, str) else None
    if schema is None:  # not a mapping, no kind or a bad kind: report that and nothing kind-specific
        if c.mapping(value, path, required=("kind",), optional=_ANY_FEATURE_KEY) is not None and "kind" in value:
            c.string(value["kind"], f"{path}.kind", choices=tuple(_FEATURE_FIELDS))
        return None
    required = [key for key, (_, default) in schema.items() if default is _MISSING]
    optional = [key for key, (_, default) in schema.items() if default is not _MISSING]
    m = c.mapping(value, path, required=("kind", *required), optional=(*optional, "label"))
    fields = {
        key: parse(c, _field(m, key, default), f"{path}.{key}")
        for key, (parse, default) in schema.items()
    }
    return WorldFeature(kind=kind, label=c.string(_field(m, "label", ""), f"{path}.label"), **fields)


def _parse_laser(c: _Checker, value: Any, lead: LeadSpec | None, lead_given: bool) -> LaserSpec | None:
    """The laser; with a `lead` block it rides on the lead, and its pose (at the start) follows from the mount."""
    m = c.mapping(value, "laser", required=() if lead_given else ("pose",),
                  optional=("resolution_deg", "max_range") if lead_given else ("resolution_deg", "max_range", "pose"))
    if m is None:
        return None
    if lead_given and "pose" in m:
        c.report("laser.pose", "the laser rides on the lead: give lead.laser_mount (its pose on the vehicle), "
                               "not laser.pose")
    defaults = LaserSpec(pose=(0.0, 0.0, 0.0))
    if lead_given:
        pose = None if lead is None else lead.laser_pose_at(lead.start_x)
    else:
        pose = c.pose(_field(m, "pose"), "laser.pose")
    return LaserSpec(
        pose=pose,
        resolution_deg=c.number(
            _field(m, "resolution_deg", defaults.resolution_deg), "laser.resolution_deg", one_of=LASER_RESOLUTIONS_DEG
        ),
        max_range=c.number(_field(m, "max_range", defaults.max_range), "laser.max_range", gt=0, le=MAX_LASER_RANGE),
    )


def _parse_lead(c: _Checker, value: Any) -> LeadSpec | None:
    """The `lead` block: the lead as a vehicle on the shoulder (every number SI, every default in LeadSpec)."""
    keys = ("heading", "max_speed", "max_accel", "laser_mount", "usable_range", "pose_noise")
    m = c.mapping(value, "lead", required=("start_x", "shoulder_y"), optional=keys)
    if m is None:
        return None
    d = LeadSpec(start_x=0.0, shoulder_y=0.0)
    heading = c.number(_field(m, "heading", d.heading), "lead.heading")
    if heading is not None and min(abs(wrap_angle(heading)), abs(abs(wrap_angle(heading)) - math.pi)) > 1e-6:
        c.report("lead.heading", f"the lead drives along the shoulder line: 0 (towards +x) or pi (towards -x), "
                                 f"got {heading:g}")
        heading = None
    noise = _field(m, "pose_noise", {})
    nm = c.mapping(noise, "lead.pose_noise", optional=tuple(PoseNoiseSpec.__dataclass_fields__)) or {}
    nd = PoseNoiseSpec()
    sigmas = {k: c.number(_field(nm, k, getattr(nd, k)), f"lead.pose_noise.{k}", ge=0)
              for k in PoseNoiseSpec.__dataclass_fields__}
    mount = c.pose(_field(m, "laser_mount", d.laser_mount), "lead.laser_mount")
    parts = dict(
        start_x=c.number(_field(m, "start_x"), "lead.start_x"),
        shoulder_y=c.number(_field(m, "shoulder_y"), "lead.shoulder_y"),
        heading=None if heading is None else (0.0 if abs(wrap_angle(heading)) < 1.0 else math.pi),
        max_speed=c.number(_field(m, "max_speed", d.max_speed), "lead.max_speed", gt=0, le=MAX_LEAD_SPEED),
        max_accel=c.number(_field(m, "max_accel", d.max_accel), "lead.max_accel", gt=0),
        laser_mount=mount,
        usable_range=c.number(_field(m, "usable_range", d.usable_range), "lead.usable_range", gt=0,
                              le=MAX_LASER_RANGE),
    )
    if None in parts.values() or None in sigmas.values():
        return None
    return LeadSpec(**parts, pose_noise=PoseNoiseSpec(**sigmas))


def _parse_moving_zone(c: _Checker, value: Any, max_speed: float | None) -> MovingZone | None:
    path = "goal.moving_zone"
    m = c.mapping(value, path, required=("speed", "length"))
    if m is None:
        return None
    bound = {"gt": 0} if max_speed is None else {"gt": 0, "le": max_speed}     # the devices must outpace it
    speed = c.number(_field(m, "speed"), f"{path}.speed", **bound)
    length = c.number(_field(m, "length"), f"{path}.length", gt=0)
    return None if speed is None or length is None else MovingZone(speed=speed, length=length)


def _parse_robot(c: _Checker, value: Any) -> RobotParams | None:
    m = c.mapping(value, "robot", optional=("radius", "track_width", "max_speed", "safety_distance"))
    if m is None:
        return None
    defaults = RobotParams()
    radius = c.number(_field(m, "radius", defaults.radius), "robot.radius", gt=0)
    track_width = c.number(_field(m, "track_width", defaults.track_width), "robot.track_width", gt=0)
    max_speed = c.number(_field(m, "max_speed", defaults.max_speed), "robot.max_speed", gt=0, le=MAX_ROBOT_SPEED)
    safety = c.number(_field(m, "safety_distance", defaults.safety_distance), "robot.safety_distance", gt=0)
    if radius is not None and safety is not None and safety <= 2 * radius:
        c.report("robot.safety_distance", f"must be > 2 * robot.radius = {2 * radius:g} m, got {safety:g}")
        safety = None
    return RobotParams(radius=radius, track_width=track_width, max_speed=max_speed, safety_distance=safety)


def _parse_barrels(
    c: _Checker, value: Any, area: tuple[Point, ...] | None, radius: float | None
) -> list[tuple[int | None, Pose | None]] | None:
    """(id, pose) per entry, None where unparsable; cross-checks ids, work area and overlaps."""
    items = c.sequence(value, "barrels", min_len=1)
    if items is None:
        return None
    entries: list[tuple[int | None, Pose | None]] = []
    for i, item in enumerate(items):
        path = f"barrels[{i}]"
        m = c.mapping(item, path, required=("id", "pose"))
        if m is None:
            entries.append((None, None))
            continue
        entries.append(
            (
                c.integer(_field(m, "id"), f"{path}.id", ge=1, le=MAX_BARREL_ID),
                c.pose(_field(m, "pose"), f"{path}.pose"),
            )
        )
    ids = [barrel_id for barrel_id, _ in entries]
    for later, first, barrel_id in _duplicates(ids):
        c.report(f"barrels[{later}].id", f"duplicate id {barrel_id} (also barrels[{first}])")
    positions = [pose[:2] if pose else None for _, pose in entries]
    c.inside(positions, area, "barrels[{}].pose", "centre")
    if radius is not None:
        for first, later, distance in _close_pairs(positions, 2 * radius):
            c.report(
                f"barrels[{later}]",
                f"overlaps {_barrel_name(ids[first], first)} "
                f"(centre distance {distance:.2f} m < {2 * radius:.2f} m)",
            )
    return entries


def _parse_goal(
    c: _Checker,
    value: Any,
    barrel_ids: list[int] | None,
    area: tuple[Point, ...] | None,
    safety_distance: float | None,
    max_speed: float | None,
) -> tuple[tuple[TargetSpec, ...] | None, LaneClosure | None, MovingZone | None]:
    kinds = ("targets", "lane_closure")
    m = c.mapping(value, "goal", optional=(*kinds, "moving_zone"))
    if m is None:
        return None, None, None
    present = [kind for kind in kinds if kind in m]
    if len(present) != 1:
        c.report("goal", f"expected exactly one of 'targets' or 'lane_closure', got {'both' if present else 'neither'}")
    targets = _parse_targets(c, m["targets"], barrel_ids, area, safety_distance) if "targets" in m else ()
    lane_closure = _parse_lane_closure(c, m["lane_closure"]) if "lane_closure" in m else None
    moving_zone = None
    if "moving_zone" in m:                  # it advances a lane closure, and needs one
        if "lane_closure" not in m:
            c.report("goal.moving_zone", "a moving zone advances a lane closure: give goal.lane_closure with it")
        else:
            moving_zone = _parse_moving_zone(c, m["moving_zone"], max_speed)
    return targets, lane_closure, moving_zone


def _parse_targets(
    c: _Checker,
    value: Any,
    barrel_ids: list[int] | None,
    area: tuple[Point, ...] | None,
    safety_distance: float | None,
) -> tuple[TargetSpec, ...] | None:
    """barrel_ids is None when the barrels could not all be parsed: then the id cross-checks are skipped."""
    items = c.sequence(value, "goal.targets")
    if items is None:
        return None
    entries: list[tuple[int | None, Point | None]] = []
    for i, item in enumerate(items):
        path = f"goal.targets[{i}]"
        m = c.mapping(item, path, required=("id", "position"))
        if m is None:
            entries.append((None, None))
            continue
        entries.append(
            (
                c.integer(_field(m, "id"), f"{path}.id", ge=1, le=MAX_BARREL_ID),
                c.vector(_field(m, "position"), f"{path}.position", ("x", "y")),
            )
        )
    ids = [target_id for target_id, _ in entries]
    if barrel_ids is not None:
        known = set(barrel_ids)
        for i, target_id in enumerate(ids):
            if target_id is not None and target_id not in known:
                c.report(f"goal.targets[{i}].id", f"no barrel with id {target_id} (barrel ids: {_ids(sorted(known))})")
        if None not in ids:
            for barrel_id in sorted(known - set(ids)):
                c.report("goal.targets", f"no target for barrel {barrel_id}")
    for later, first, target_id in _duplicates(ids):
        c.report(f"goal.targets[{later}].id", f"barrel {target_id} already has a target (goal.targets[{first}])")
    positions = [position for _, position in entries]
    c.inside(positions, area, "goal.targets[{}].position", "target")
    if safety_distance is not None:
        for first, later, distance in _close_pairs(positions, safety_distance):
            c.report(
                f"goal.targets[{later}].position",
                f"{distance:.2f} m from the target of {_barrel_name(ids[first], first, 'goal.targets')}, "
                f"closer than robot.safety_distance {safety_distance:.2f} m",
            )
    return tuple(TargetSpec(target_id, position) for target_id, position in entries)


def _parse_lane_closure(c: _Checker, value: Any) -> LaneClosure | None:
    path = "goal.lane_closure"
    required = ("side", "lane_width", "speed_mph", "start_x", "edge_y")
    m = c.mapping(value, path, required=required, optional=("lanes", "scale", "layout"))
    if m is None:
        return None
    scale = _field(m, "scale", None)
    layout = None
    if _field(m, "layout", None) is not None:
        lp = f"{path}.layout"
        lm = c.mapping(m["layout"], lp, required=(),
                       optional=("shoulder_width", "buffer", "tangent", "downstream_taper")) or {}

        def opt(key, **bound):
            v = _field(lm, key, None)
            return None if v is None else c.number(v, f"{lp}.{key}", **bound)
        layout = ClosureLayout(shoulder_width=opt("shoulder_width", gt=0), buffer=opt("buffer", ge=0) or 0.0,
                               tangent=opt("tangent", gt=0), downstream_taper=opt("downstream_taper", gt=0))
    return LaneClosure(
        side=c.string(_field(m, "side"), f"{path}.side", choices=LANE_SIDES),
        lane_width=c.number(_field(m, "lane_width"), f"{path}.lane_width", gt=0),
        speed_mph=c.number(_field(m, "speed_mph"), f"{path}.speed_mph", gt=0),
        start_x=c.number(_field(m, "start_x"), f"{path}.start_x"),
        edge_y=c.number(_field(m, "edge_y"), f"{path}.edge_y"),
        lanes=c.integer(_field(m, "lanes", LaneClosure.lanes), f"{path}.lanes", ge=1),
        scale=None if scale is None else c.number(scale, f"{path}.scale", gt=0, le=1),
        layout=layout,
    )


# --------------------------------------------------------------------------- value checks


def _field(m: dict[str, Any] | None, key: str, default: Any = _MISSING) -> Any:
    """m[key]; optional keys (given a default) treat absent and null alike."""
    value = m.get(key, _MISSING) if m is not None else _MISSING
    if default is not _MISSING and (value is None or value is _MISSING):
        return default
    return value


def _skip_missing(check: Callable[..., Any]) -> Callable[..., Any]:
    """A check of an absent value returns None without a (second) report."""

    @functools.wraps(check)
    def wrapper(self: _Checker, value: Any, *args: Any, **kwargs: Any) -> Any:
        return None if value is _MISSING else check(self, value, *args, **kwargs)

    return wrapper


_BOUNDS = (("gt", ">", operator.gt), ("ge", ">=", operator.ge), ("le", "<=", operator.le))


def _bound_violated(x: float, limits: dict[str, float | None]) -> str | None:
    for key, symbol, holds in _BOUNDS:
        limit = limits.get(key)
        if limit is not None and not holds(x, limit):
            return f"{symbol} {limit:g}"
    return None


class _Checker:
    """Collects (key_path, message) problems; each check returns the parsed value or None."""

    def __init__(self) -> None:
        self.problems: list[tuple[str, str]] = []

    def report(self, path: str, message: str) -> None:
        self.problems.append((path, message))

    @_skip_missing
    def mapping(
        self, value: Any, path: str, required: Sequence[str] = (), optional: Sequence[str] = ()
    ) -> dict[str, Any] | None:
        if not isinstance(value, dict):
            self.report(path, f"expected a mapping, got {_show(value)}")
            return None
        allowed = (*required, *optional)
        for key in value:
            if key not in allowed:
                self.report(_key_path(path, key), f"unknown key (allowed: {', '.join(allowed)})")
        for key in required:
            if key not in value:
                self.report(_key_path(path, key), "required key is missing")
        return value

    @_skip_missing
    def sequence(self, value: Any, path: str, min_len: int = 0, noun: str = "entries") -> list[Any] | None:
        if not isinstance(value, (list, tuple)):
            self.report(path, f"expected a list, got {_show(value)}")
            return None
        if len(value) < min_len:
            short = f"expected at least {min_len} {noun}, got {len(value)}"
            self.report(path, "must not be empty" if min_len == 1 else short)
            return None
        return list(value)

    @_skip_missing
    def string(
        self, value: Any, path: str, choices: Sequence[str] | None = None, allow_empty: bool = True
    ) -> str | None:
        if not isinstance(value, str):
            self.report(path, f"expected a string, got {_show(value)}")
        elif choices is not None and value not in choices:
            self.report(path, f"must be one of {', '.join(map(repr, choices))}, got {_show(value)}")
        elif not allow_empty and not value.strip():
            self.report(path, "must not be empty")
        else:
            return value
        return None

    @_skip_missing
    def integer(self, value: Any, path: str, **limits: float | None) -> int | None:
        if not _is_int(value):
            self.report(path, f"expected an integer, got {_show(value)}")
        elif bound := _bound_violated(value, limits):
            self.report(path, f"must be {bound}, got {value}")
        else:
            return int(value)
        return None

    @_skip_missing
    def number(
        self, value: Any, path: str, name: str = "", one_of: Sequence[float] | None = None, **limits: float | None
    ) -> float | None:
        """A finite int/float (not bool) within limits (gt, ge, le); name prefixes the message (vector parts)."""
        prefix = f"{name}: " if name else ""
        if not (isinstance(value, numbers.Real) and not isinstance(value, bool)):
            self.report(path, f"{prefix}expected a number, got {_show(value)}")
        elif not math.isfinite(value):
            self.report(path, f"{prefix}must be finite, got {_show(value)}")
        elif bound := _bound_violated(float(value), limits):
            self.report(path, f"{prefix}must be {bound}, got {_show(value)}")
        elif one_of is not None and float(value) not in one_of:
            self.report(path, f"{prefix}must be one of {', '.join(map(repr, one_of))}, got {_show(value)}")
        else:
            return float(value)
        return None

    @_skip_missing
    def vector(self, value: Any, path: str, names: Sequence[str], **limits: float | None) -> tuple[float, ...] | None:
        if not isinstance(value, (list, tuple)) or len(value) != len(names):
            self.report(path, f"expected [{', '.join(names)}], got {_show(value)}")
            return None
        parts = [self.number(part, path, name=name, **limits) for part, name in zip(value, names, strict=False)]
        return None if None in parts else tuple(parts)

    @_skip_missing
    def angle(self, value: Any, path: str) -> float | None:
        yaw = self.number(value, path)
        return None if yaw is None else wrap_angle(yaw)

    @_skip_missing
    def pose(self, value: Any, path: str) -> Pose | None:
        pose = self.vector(value, path, ("x", "y", "yaw"))
        return None if pose is None else (pose[0], pose[1], wrap_angle(pose[2]))

    @_skip_missing
    def points(self, value: Any, path: str, min_len: int) -> tuple[Point, ...] | None:
        items = self.sequence(value, path, min_len=min_len, noun="points")
        if items is None:
            return None
        points = [self.vector(item, f"{path}[{i}]", ("x", "y")) for i, item in enumerate(items)]
        return None if None in points else tuple(points)

    def inside(self, points: Sequence[Point | None], area: Sequence[Point] | None, path_format: str, what: str) -> None:
        if area is None:
            return
        for i, point in enumerate(points):
            if point is not None and not point_in_polygon(point[0], point[1], area):
                self.report(path_format.format(i), f"{what} ({point[0]:g}, {point[1]:g}) is outside world.work_area")


def _duplicates(values: Sequence[Any]) -> Iterator[tuple[int, int, Any]]:
    """(later index, first index, value) for every repeat of a non-None value."""
    first: dict[Any, int] = {}
    for i, value in enumerate(values):
        if value is None:
            continue
        if value in first:
            yield i, first[value], value
        else:
            first[value] = i


def _close_pairs(points: Sequence[Point | None], limit: float) -> Iterator[tuple[int, int, float]]:
    """(i, j, distance) with i < j for every pair of points closer than limit."""
    for j, b in enumerate(points):
        for i, a in enumerate(points[:j]):
            if a is not None and b is not None and (distance := math.dist(a[:2], b[:2])) < limit:
                yield i, j, distance
