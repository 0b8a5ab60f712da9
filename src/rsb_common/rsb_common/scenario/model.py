"""The scenario model (the YAML contract shared by sim, lead and analysis): world, laser, robot, barrels and goal as frozen dataclasses."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Sequence

from .formatting import _ids, _is_int, _plain, _show

MAX_BARREL_ID = 65535
MAX_ROBOT_SPEED = 2.3  # m/s: the thesis robot's top speed of about 8 km/h, rounded up
MAX_LASER_RANGE = 80.0  # m: the SICK LMS200's maximum range
MAX_LEAD_SPEED = 10.0  # m/s: a vehicle crawling along the shoulder of a live road (36 km/h)
LASER_RESOLUTIONS_DEG = (1.0, 0.5, 0.25)  # the LMS200's angular resolutions
LANE_SIDES = ("left", "right")

# A required key that is absent: _Checker.mapping reports it, every other check then skips it.
_MISSING = object()

Point = tuple[float, float]
Pose = tuple[float, float, float]


class ScenarioError(ValueError):
    """Raised with every problem found; .problems is a list of (key_path, message)."""

    def __init__(self, source: str, problems: Sequence[tuple[str, str]]):
        self.source = source
        self.problems: list[tuple[str, str]] = list(problems)
        text = "; ".join(f"{path}: {message}" if path else message for path, message in self.problems)
        super().__init__(" ".join(f"{source}: {text}".split()))


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class BarrelSpec:
    id: int
    pose: Pose  # x m, y m, yaw rad in (-pi, pi], map frame


@dataclass(frozen=True)
class TargetSpec:
    id: int  # the barrel this target is for
    position: Point  # x m, y m, map frame


@dataclass(frozen=True)
class ClosureLayout:
    """The MUTCD closure around the merging taper (lengths full size in m, shrunk by the closure's scale)."""
    shoulder_width: float | None = None  # m: a shoulder taper (L/3 with W the shoulder width) ends where it begins
    buffer: float = 0.0  # m: the longitudinal buffer after the merging taper, delineated as the tangent
    tangent: float | None = None  # m: the activity area; None: as long as the barrels left for it make it
    downstream_taper: float | None = None  # m: from the far line back to the edge line after the tangent

    def to_dict(self) -> dict[str, Any]:
        return {key: value for key, value in asdict(self).items() if value is not None}


@dataclass(frozen=True)
class LaneClosure:
    side: str  # 'left' | 'right'
    lane_width: float  # m
    speed_mph: float  # posted speed, selects the taper length
    start_x: float  # m, where the taper begins along the road
    # m, map y of the closed lane's outer edge line (right lane: its right edge, by the shoulder; left lane: its
    # left edge); the taper runs from (start_x, edge_y) to y = edge_y + lane_width (right) or - lane_width (left)
    edge_y: float
    lanes: int = 2
    scale: float | None = None  # 0 < scale <= 1 shrinks the closure geometry
    layout: ClosureLayout | None = None  # None: the merging taper, then its tangent at the taper's spacing

    def to_dict(self) -> dict[str, Any]:
        out = {key: value for key, value in asdict(self).items() if value is not None and key != "layout"}
        if self.layout is not None:
            out["layout"] = self.layout.to_dict()
        return out


@dataclass(frozen=True)
class RobotParams:
    """The barrel robots' geometry and limits (the scenario's `robot` block)."""
    radius: float = 0.25  # m, of the 50 cm drum: what the laser sees and what keeps them apart
    track_width: float = 0.40  # m, D: wheel to wheel (thesis 4.2; not given there, chosen for the 0.5 m base)
    max_speed: float = 0.5  # m/s
    safety_distance: float = 0.8  # m, centre to centre


@dataclass(frozen=True)
class LaserSpec:
    pose: Pose  # the lead's scanner in the map frame
    resolution_deg: float = 0.5
    max_range: float = 32.0  # m


@dataclass(frozen=True)
class PoseNoiseSpec:
    """The lead's own localization error (rsb_sim.lead_vehicle.PoseSource): GNSS white noise, yaw noise, odometry drift."""
    gnss_sigma: float = 0.5  # m, 1 sigma per axis (an uncorrected receiver with SBAS; RTK: 0.02)
    yaw_sigma: float = math.radians(0.5)  # rad, 1 sigma
    scale_error_sigma: float = 0.01  # relative along-track odometry error, 1 sigma, drawn once per run
    heading_walk: float = 0.001  # rad per sqrt(m) of travel: the heading bias's random walk
    speed_sigma: float = 0.02  # m/s, 1 sigma of the base's wheel speed per fix (white)
    speed_scale_sigma: float = 0.01  # relative error of that speed, 1 sigma, drawn once per run
    yaw_rate_sigma: float = 0.001  # rad/s, 1 sigma of the base's gyro per fix (white; a MEMS gyro, bias included)


@dataclass(frozen=True)
class LeadSpec:
    """The lead as a vehicle on the shoulder (the scenario's `lead` block): its start, limits, laser mount, pose error."""
    start_x: float  # m, map x of the vehicle's origin at the start
    shoulder_y: float  # m, the map line y = shoulder_y it drives along
    heading: float = 0.0  # rad: 0 drives towards +x, pi towards -x
    max_speed: float = 2.0  # m/s
    max_accel: float = 0.5  # m/s^2, accelerating and braking
    laser_mount: Pose = (0.0, 0.0, math.pi / 2)  # (x m, y m, yaw rad) in the vehicle frame: looking left
    usable_range: float = 30.0  # m: the farthest a drum is planned to be seen from (stations)
    pose_noise: PoseNoiseSpec = PoseNoiseSpec()

    @property
    def start_pose(self) -> Pose:
        return (self.start_x, self.shoulder_y, self.heading)

    def laser_pose_at(self, x: float) -> Pose:
        """The laser's map pose with the vehicle's origin at map x on its line."""
        from ..geometry import to_map_frame
        px, py, pyaw = to_map_frame((x, self.shoulder_y, self.heading), [self.laser_mount])[0]
        return (float(px), float(py), float(pyaw))

    def to_dict(self) -> dict[str, Any]:
        return _plain(asdict(self))


@dataclass(frozen=True)
class MovingZone:
    """The activity area advancing along the road (`goal.moving_zone`): the closure is kept ahead of it."""
    speed: float  # m/s along +x (1 m/min = 0.0167)
    length: float  # m, of the activity area that advances


@dataclass(frozen=True)
class WorldFeature:
    """A static object the laser sees: a 'line' (points), 'circle' (center, radius) or 'box' (center, size, yaw)."""

    kind: str
    points: tuple[Point, ...] = ()
    center: Point | None = None
    radius: float | None = None  # m
    size: tuple[float, float] | None = None  # length m (along yaw), width m
    yaw: float = 0.0  # rad
    label: str = ""

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {"kind": self.kind}
        from .validation import _FEATURE_FIELDS  # the schema of each kind (validation imports this module)

        data.update({key: _plain(getattr(self, key)) for key in _FEATURE_FIELDS[self.kind]})
        if self.label:
            data["label"] = self.label
        return data


@dataclass(frozen=True)
class World:
    work_area: tuple[Point, ...]  # simple polygon, map frame
    features: tuple[WorldFeature, ...] = ()


@dataclass(frozen=True)
class Scenario:
    name: str
    seed: int
    world: World
    laser: LaserSpec
    robot: RobotParams
    barrels: tuple[BarrelSpec, ...]
    targets: tuple[TargetSpec, ...]  # empty when the goal is a lane closure
    lane_closure: LaneClosure | None
    duration: float | None = None  # s, default run length
    lead: LeadSpec | None = None  # None: the laser stands still at laser.pose
    moving_zone: MovingZone | None = None  # only with a lane closure
    source: str = field(default="<string>", compare=False)

    def barrel_ids(self) -> list[int]:
        return sorted(barrel.id for barrel in self.barrels)

    def with_barrel_count(self, n: int) -> Scenario:
        """A copy with the first n barrels in ascending id order (and only their targets)."""
        if not _is_int(n):
            raise ScenarioError(self.source, [("barrels", f"barrel count must be an integer, got {_show(n)}")])
        if n < 1:
            raise ScenarioError(self.source, [("barrels", f"barrel count must be >= 1, got {n}")])
        if n > len(self.barrels):
            message = f"requested {n} barrels but only {len(self.barrels)} exist (ids {_ids(self.barrel_ids())})"
            raise ScenarioError(self.source, [("barrels", message)])
        kept = tuple(sorted(self.barrels, key=lambda barrel: barrel.id)[:n])
        kept_ids = {barrel.id for barrel in kept}
        return replace(self, barrels=kept, targets=tuple(t for t in self.targets if t.id in kept_ids))

    def to_dict(self) -> dict[str, Any]:
        """Plain lists and dicts (YAML-safe) that load_scenario_dict turns back into an equal Scenario."""
        data: dict[str, Any] = {"name": self.name, "seed": self.seed}
        if self.duration is not None:
            data["duration"] = self.duration
        data["world"] = {
            "work_area": _plain(self.world.work_area),
            "features": [feature.to_dict() for feature in self.world.features],
        }
        data["laser"] = _plain(asdict(self.laser))
        if self.lead is not None:  # the laser rides on the lead: its pose follows from lead.laser_mount
            del data["laser"]["pose"]
            data["lead"] = self.lead.to_dict()
        data["robot"] = asdict(self.robot)
        data["barrels"] = [_plain(asdict(barrel)) for barrel in self.barrels]
        if self.lane_closure is not None:
            data["goal"] = {"lane_closure": self.lane_closure.to_dict()}
            if self.moving_zone is not None:
                data["goal"]["moving_zone"] = asdict(self.moving_zone)
        else:
            data["goal"] = {"targets": [_plain(asdict(target)) for target in self.targets]}
        return data
